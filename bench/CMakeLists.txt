# Benchmarks (numbers for the closing notes, not tests): build/bench/bench_mpc
add_executable(bench_mpc bench_mpc.cpp)
target_link_libraries(bench_mpc PRIVATE heli_qp_file benchmark::benchmark)
target_compile_definitions(bench_mpc PRIVATE HELI_BENCH_QP_FILE="${CMAKE_BINARY_DIR}/tests/data/mpc_qps.txt")
add_dependencies(bench_mpc heli_test_data)

# How the MPC step's cost grows with p and m (held set-point and preview): build/bench/bench_horizons
add_executable(bench_horizons bench_horizons.cpp)
target_link_libraries(bench_horizons PRIVATE heli_mpc)

# The baseline of the loop: heli's 3 hops over Fast DDS with nothing done at each: build/bench/bare_chain
add_executable(bare_chain bare_chain.cpp)
target_link_libraries(bare_chain PRIVATE heli_node heli_thread_id_cache heli_refused_send_timeout)

# One Bullet physics step, clear of the pitch stops and on a stop: build/bench/bench_plant
add_executable(bench_plant bench_plant.cpp)
target_link_libraries(bench_plant PRIVATE heli_bullet_rig benchmark::benchmark)

# Heap allocations per process, loaded with LD_PRELOAD (scripts/bench.sh, section allocations)
add_library(alloc_count SHARED alloc_count.cpp)
set_target_properties(alloc_count PROPERTIES PREFIX "")
