# The MPC math core: header-only, Eigen only (the firmware compiles it).
add_library(heli_mpc INTERFACE)
target_include_directories(heli_mpc INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(heli_mpc INTERFACE heli_model)

# Host-side tools around it.
add_library(heli_qp_file src/qp_file.cpp)
target_link_libraries(heli_qp_file PUBLIC heli_mpc)

# The controller participant.
add_library(heli_controller_node src/controller_node.cpp)
target_link_libraries(heli_controller_node PUBLIC heli_config PRIVATE heli_node)
