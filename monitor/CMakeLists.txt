# Recording and reading back the topics, and the live monitor participant.
add_library(heli_monitor src/csv_format.cpp src/csv_table.cpp src/monitor_node.cpp)
target_include_directories(heli_monitor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(heli_monitor PUBLIC heli_config heli_node)
