# The run configuration (config schema and validation, scenarios): above the components' math
# libraries, whose tuning structs it fills, and below the node libraries, which it configures.
add_library(heli_config src/config.cpp)
target_include_directories(heli_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(heli_config PUBLIC heli_dds_settings heli_realtime heli_mpc heli_estimator heli_bullet_rig PRIVATE yaml-cpp heli_message_quote)
