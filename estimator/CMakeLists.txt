# The estimators: header-only math core (the firmware builds it too).
add_library(heli_estimator INTERFACE)
target_include_directories(heli_estimator INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(heli_estimator INTERFACE heli_model)

# The estimator participant.
add_library(heli_estimator_node src/estimator_node.cpp)
target_link_libraries(heli_estimator_node PUBLIC heli_config PRIVATE heli_node)
