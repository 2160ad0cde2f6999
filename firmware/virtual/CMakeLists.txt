# The virtual board: the firmware core wired to the nonlinear plant, its UART a pseudo-terminal.
add_library(heli_virtual_board src/virtual_board.cpp)
target_include_directories(heli_virtual_board PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(heli_virtual_board PUBLIC heli_firmware_core heli_config PRIVATE heli_node heli_bullet_rig)
