# Child processes of this executable (heli sim's nodes, heli tune's runs); tests/test_spawn.cpp.
add_library(heli_spawn src/spawn.cpp)
target_include_directories(heli_spawn PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(heli_spawn PRIVATE heli_realtime)

# The one `heli` executable: a subcommand per node, the launcher and the tools.
add_executable(heli
  src/main.cpp
  src/sim_launcher.cpp
  src/run_report.cpp
  src/setpoint_source.cpp
  src/qp_tool.cpp
  src/report.cpp
  src/replay.cpp
  src/board_check.cpp
  src/check.cpp
  src/export.cpp
  src/cli_checks.cpp
  src/arm.cpp
  src/keys.cpp
  src/tune.cpp
)
target_link_libraries(heli PRIVATE heli_plant_node heli_estimator_node heli_controller_node heli_monitor heli_foxglove_bridge
                                   heli_qp_file heli_step_metrics heli_node heli_virtual_board heli_gateway heli_thread_id_cache heli_refused_send_timeout heli_spawn
                                   CLI11::CLI11)
