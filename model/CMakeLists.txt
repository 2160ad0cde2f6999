add_library(heli_model INTERFACE)
target_include_directories(heli_model INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(heli_model INTERFACE Eigen3::Eigen)
