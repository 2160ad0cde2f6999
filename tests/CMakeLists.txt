include(GoogleTest)

# The certified QPs of the shared file, unpacked into the build tree.
set(HELI_TEST_DATA_DIR ${CMAKE_CURRENT_BINARY_DIR}/data)
file(MAKE_DIRECTORY ${HELI_TEST_DATA_DIR})
add_custom_command(
  OUTPUT ${HELI_TEST_DATA_DIR}/mpc_qps.txt
  COMMAND gzip -dc ${CMAKE_CURRENT_SOURCE_DIR}/data/mpc_qps.txt.gz > ${HELI_TEST_DATA_DIR}/mpc_qps.txt
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/data/mpc_qps.txt.gz)
add_custom_target(heli_test_data ALL DEPENDS ${HELI_TEST_DATA_DIR}/mpc_qps.txt)

# Tests over real DDS processes run each in a network namespace of its own (isolated.sh), so
# parallel tests (or checkouts) cannot cross-talk: heli_test(name ISOLATED libs...).
set(HELI_ISOLATED ${CMAKE_CURRENT_SOURCE_DIR}/isolated.sh)
function(heli_test name)
  cmake_parse_arguments(PARSE_ARGV 1 opt "ISOLATED" "" "")
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${opt_UNPARSED_ARGUMENTS} GTest::gtest_main)
  if(opt_ISOLATED)
    set_target_properties(${name} PROPERTIES CROSSCOMPILING_EMULATOR ${HELI_ISOLATED})
  endif()
  target_compile_definitions(${name} PRIVATE HELI_TEST_DATA_DIR="${HELI_TEST_DATA_DIR}"
                                             HELI_EXECUTABLE="$<TARGET_FILE:heli>"
                                             HELI_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  add_dependencies(${name} heli_test_data)
  # A bound on every test: a hang fails in minutes, not in ctest's default 25.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 300)
endfunction()

heli_test(test_qp_solver heli_qp_file)
heli_test(test_bullet_rig heli_bullet_rig)
heli_test(test_model heli_model)
heli_test(test_mpc heli_qp_file heli_step_metrics)
heli_test(test_config heli_config)
heli_test(test_estimators heli_estimator)
heli_test(test_end_to_end ISOLATED heli_monitor heli_qp_file)
add_dependencies(test_end_to_end heli)
heli_test(test_realtime ISOLATED heli_realtime heli_monitor)
heli_test(test_thread_id_cache heli_thread_id_cache)
heli_test(test_refused_send_timeout heli_refused_send_timeout)
heli_test(test_spawn heli_spawn)
heli_test(test_stale_segments heli_node)
heli_test(test_participant_teardown ISOLATED heli_node)
heli_test(test_participant_listener ISOLATED heli_monitor)
add_dependencies(test_realtime heli)
heli_test(test_recovery ISOLATED heli_node heli_monitor)
add_dependencies(test_recovery heli)
heli_test(test_bad_input ISOLATED heli_node)
add_dependencies(test_bad_input heli)
heli_test(test_check heli_monitor heli_qp_file heli_config)
add_dependencies(test_check heli)
heli_test(test_no_allocation heli_qp_file heli_estimator)
heli_test(test_protocol heli_protocol)
heli_test(test_board_end_to_end ISOLATED heli_monitor)
add_dependencies(test_board_end_to_end heli)
heli_test(test_firmware_core heli_firmware_core)
heli_test(test_quadrature heli_firmware_core heli_model)
heli_test(test_link_rate heli_firmware_core)
heli_test(test_board_bringup heli_gateway)
add_dependencies(test_board_bringup heli)
heli_test(test_board_check heli_protocol)
add_dependencies(test_board_check heli)
heli_test(test_supervision ISOLATED heli_monitor)
add_dependencies(test_supervision heli)
add_library(launcher_faults SHARED launcher_faults.cpp)
target_link_libraries(launcher_faults PRIVATE ${CMAKE_DL_LIBS})
add_dependencies(test_supervision launcher_faults)
target_compile_definitions(test_supervision PRIVATE HELI_LAUNCHER_FAULTS="$<TARGET_FILE:launcher_faults>")

# The firmware cross build (K64F + QEMU images, their checks, the QEMU bench) as one test.
add_test(NAME firmware_cross_build
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/firmware_cross_build.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/firmware)
set_tests_properties(firmware_cross_build PROPERTIES TIMEOUT 1200 RESOURCE_LOCK firmware_build_dir)

# scripts/bench_horizons_m4.sh (the README's M4 horizon table) on a 2 x 2 grid at both rates: every
# image passes (all solves optimal, configure and the previewed step cost more at the larger p),
# the table names the largest tuning per rate, the CSV and the plot are written; a bad grid exits 2.
add_test(NAME bench_horizons_m4
         COMMAND bash -c "set -e; s=$0; d=$1; \"$s\" --build-dir \"$d\" --m 1,5 --p 10,200 && test -s \"$d/horizons_m4.png\" && test $(wc -l < \"$d/horizons_m4.csv\") -eq 9; rc=0; \"$s\" --m 1,11 --build-dir \"$d\" || rc=$?; test $rc -eq 2"
                 ${PROJECT_SOURCE_DIR}/scripts/bench_horizons_m4.sh ${CMAKE_BINARY_DIR}/firmware-horizons-test)
set_tests_properties(bench_horizons_m4 PROPERTIES TIMEOUT 900 PASS_REGULAR_EXPRESSION
  "Ts = 50 ms.*  10   1 .*  10   5 .* 200   5 .*Ts = 2 ms.*largest tuning at 20 Hz \\(Ts 50 ms\\): p = 200, m = 5.*largest tuning at 500 Hz.*--m 11: must be in \\[1, 10\\]")

add_test(NAME discovery_server COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/discovery_server_test.sh $<TARGET_FILE:heli>
         ${CMAKE_CURRENT_BINARY_DIR}/discovery_server)
set_tests_properties(discovery_server PROPERTIES TIMEOUT 300)
# scripts/bench.sh (the README's table of speed figures) on this build tree: every row is printed;
# no time is asserted (benchmarks measure, tests do not).
add_test(NAME bench_script COMMAND ${HELI_ISOLATED} ${PROJECT_SOURCE_DIR}/scripts/bench.sh --build-dir ${CMAKE_BINARY_DIR})
set_tests_properties(bench_script PROPERTIES TIMEOUT 1200 RESOURCE_LOCK firmware_build_dir
  PASS_REGULAR_EXPRESSION "QP solve, closed-loop set.*QP solve, random set.*Cortex-M4 \\(float\\), closed-loop set.*Cortex-M4 \\(float\\), random set.*stack used by the bench.*real time, unsecured.*DDS Security.*real time, bare 3-hop Fast DDS chain at 20 Hz[^|]*\\| [1-9].*chain at 20 Hz, recorded by heli monitor[^|]*\\| [1-9].*lockstep, heli sim with its recorder \\| [1-9].*lockstep round trip, heli sim.*lockstep, bare 3-hop Fast DDS chain \\| [1-9].*lockstep round trip, bare chain.*lockstep, bare 3-hop Fast DDS chain, recorded by heli monitor \\| [1-9].*Bullet step clear of the pitch stops[^|]*\\| [0-9].*Bullet step on a pitch stop[^|]*\\| [0-9].*heap allocations per lockstep sample, plant \\| [0-9].*sample, estimator \\| [0-9].*sample, controller \\| [0-9].*sample, recorder \\| [0-9].*samples, plant \\|[^|]*\\|[^|]*\\| [1-9].*samples, estimator \\|[^|]*\\|[^|]*\\| [1-9].*samples, controller \\|[^|]*\\|[^|]*\\| [1-9].*samples, recorder \\|[^|]*\\|[^|]*\\| [1-9]")

# The live terminal view under tmux (send-keys / capture-pane).
add_test(NAME monitor_live_view_under_tmux COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/monitor_tmux_test.sh $<TARGET_FILE:heli>)
set_tests_properties(monitor_live_view_under_tmux PROPERTIES TIMEOUT 120)

# `heli bridge` against the real Foxglove client: npm installs @foxglove/ws-protocol and the
# omgidl CDR reader into a build-tree copy of tests/js_bridge (fixture), then a real-time sim on
# dds domain 71 is served on port 18765 and checked from Node.
set(HELI_JS_BRIDGE_DIR ${CMAKE_CURRENT_BINARY_DIR}/js_bridge)
add_test(NAME bridge_js_npm_install
         COMMAND bash -c "mkdir -p '${HELI_JS_BRIDGE_DIR}' && cp '${CMAKE_CURRENT_SOURCE_DIR}/js_bridge/package.json' '${CMAKE_CURRENT_SOURCE_DIR}/js_bridge/check_bridge.mjs' '${CMAKE_CURRENT_SOURCE_DIR}/js_bridge/check_origin.mjs' '${HELI_JS_BRIDGE_DIR}/' && cd '${HELI_JS_BRIDGE_DIR}' && npm install --no-audit --no-fund --no-package-lock --loglevel=error")
set_tests_properties(bridge_js_npm_install PROPERTIES FIXTURES_SETUP heli_js_bridge TIMEOUT 300)
add_test(NAME bridge_js_foxglove_client
         COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/js_bridge/run_bridge_check.sh $<TARGET_FILE:heli> ${HELI_JS_BRIDGE_DIR} 18765 71)
set_tests_properties(bridge_js_foxglove_client PROPERTIES FIXTURES_REQUIRED heli_js_bridge TIMEOUT 120)

# MCAP recording and replay, read back with third-party readers from npm (tests/js): the npm
# install is a fixture; the sim's run.mcap against its CSVs; a replay recorded again; a recorder
# killed (SIGKILL: every complete chunk readable) or interrupted (SIGINT: a complete, indexed file).
set(HELI_MCAP_JS ${CMAKE_CURRENT_BINARY_DIR}/mcap_js)
set(HELI_MCAP_WORK ${CMAKE_CURRENT_BINARY_DIR}/mcap_work)
add_test(NAME mcap_npm_install COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mcap_tests.sh setup ${CMAKE_CURRENT_SOURCE_DIR}/js ${HELI_MCAP_JS})
set_tests_properties(mcap_npm_install PROPERTIES FIXTURES_SETUP heli_mcap_js TIMEOUT 300)
add_test(NAME mcap_sim_record COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/mcap_tests.sh sim $<TARGET_FILE:heli> ${HELI_MCAP_JS} ${HELI_MCAP_WORK}/sim 61)
add_test(NAME mcap_replay COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/mcap_tests.sh replay $<TARGET_FILE:heli> ${HELI_MCAP_JS} ${HELI_MCAP_WORK}/replay 64)
add_test(NAME mcap_recorder_killed COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/mcap_tests.sh live $<TARGET_FILE:heli> ${HELI_MCAP_JS} ${HELI_MCAP_WORK}/killed 62 KILL)
add_test(NAME mcap_recorder_interrupted COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/mcap_tests.sh live $<TARGET_FILE:heli> ${HELI_MCAP_JS} ${HELI_MCAP_WORK}/interrupted 63 INT)
add_test(NAME mcap_sim_recorder_killed COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/mcap_tests.sh killed-recorder $<TARGET_FILE:heli> ${HELI_MCAP_JS} ${HELI_MCAP_WORK}/sim_killed 110)
set_tests_properties(mcap_sim_record mcap_replay mcap_recorder_killed mcap_recorder_interrupted mcap_sim_recorder_killed
                     PROPERTIES FIXTURES_REQUIRED heli_mcap_js TIMEOUT 120)

# heli topics / echo / hz against a real-time run; nodes started by hand end with their run.
heli_test(test_topic_tools ISOLATED heli_monitor)
add_dependencies(test_topic_tools heli)

# Tuning (issue 12): preview, pre-filter and heli tune over real runs.
heli_test(test_tuning ISOLATED heli_monitor heli_step_metrics)
add_dependencies(test_tuning heli)

# DDS Security: `heli keys init`, a secured run against outsiders, permissions, bad files.
heli_test(test_security ISOLATED heli_monitor OpenSSL::Crypto)
add_dependencies(test_security heli)

# Other vendors: a Cyclone DDS peer (C types from idl/heli.idl by Cyclone's idlc, default QoS)
# reads plant_truth and sends a set-point that heli tracks, with heli's names and with ROS 2's.
enable_language(C)
find_package(CycloneDDS REQUIRED)
set(HELI_CYCLONE_GEN ${CMAKE_CURRENT_BINARY_DIR}/cyclone)
add_custom_command(OUTPUT ${HELI_CYCLONE_GEN}/heli.c ${HELI_CYCLONE_GEN}/heli.h
                   COMMAND ${CMAKE_COMMAND} -E make_directory ${HELI_CYCLONE_GEN}
                   COMMAND idlc -t -o ${HELI_CYCLONE_GEN} ${PROJECT_SOURCE_DIR}/idl/heli.idl
                   DEPENDS ${PROJECT_SOURCE_DIR}/idl/heli.idl)
add_executable(cyclone_peer cyclone/cyclone_peer.c ${HELI_CYCLONE_GEN}/heli.c)
target_include_directories(cyclone_peer PRIVATE ${HELI_CYCLONE_GEN})
target_link_libraries(cyclone_peer PRIVATE CycloneDDS::ddsc)
add_test(NAME cyclone_interop
         COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/cyclone/run_cyclone_check.sh $<TARGET_FILE:heli>
                 $<TARGET_FILE:cyclone_peer> ${CMAKE_CURRENT_BINARY_DIR}/cyclone_work/heli 90)
add_test(NAME cyclone_interop_ros2_names
         COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/cyclone/run_cyclone_check.sh $<TARGET_FILE:heli>
                 $<TARGET_FILE:cyclone_peer> ${CMAKE_CURRENT_BINARY_DIR}/cyclone_work/ros2 91 ros2)
set_tests_properties(cyclone_interop cyclone_interop_ros2_names PROPERTIES TIMEOUT 120)

# heli report on sim and monitor folders: panels, hand-sent set-points, plain titles.
heli_test(test_report ISOLATED heli_monitor)
add_dependencies(test_report heli)

# Every command block of README.md and firmware/README.md runs as written (or is listed as left
# out, with the test that runs it): tests/readme_commands.sh.
add_test(NAME readme_commands COMMAND ${HELI_ISOLATED} ${CMAKE_CURRENT_SOURCE_DIR}/readme_commands.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
set_tests_properties(readme_commands PROPERTIES TIMEOUT 900)

# Two hosts (network namespaces joined by a veth pair), the plant alone on one: multicast
# discovery, a discovery server without multicast, and a lossy link (10 % loss, 5 ms delay).
foreach(mode multicast server lossy)
  add_test(NAME two_hosts_${mode} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/two_hosts.sh $<TARGET_FILE:heli>
                                          ${CMAKE_CURRENT_BINARY_DIR}/two_hosts/${mode} ${mode})
  set_tests_properties(two_hosts_${mode} PROPERTIES TIMEOUT 240 PASS_REGULAR_EXPRESSION "PASS")
endforeach()
