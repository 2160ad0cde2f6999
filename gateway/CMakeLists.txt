# The gateway participant: serial protocol <-> heli topics.
add_library(heli_gateway src/gateway.cpp src/serial.cpp src/fault_text.cpp)
target_include_directories(heli_gateway PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(heli_gateway PUBLIC heli_protocol heli_config PRIVATE heli_node heli_mpc)
