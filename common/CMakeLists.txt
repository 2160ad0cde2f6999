# Step-response figures (header-only, no dependencies).
add_library(heli_step_metrics INTERFACE)
target_include_directories(heli_step_metrics INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)

# Text from a file, quoted safely in an error message (header-only, no dependencies).
add_library(heli_message_quote INTERFACE)
target_include_directories(heli_message_quote INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)

# How a node joins DDS (the dds.* keys; header-only, no dependencies: the config fills it).
add_library(heli_dds_settings INTERFACE)
target_include_directories(heli_dds_settings INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)

# Which samples a node acts on (header-only, no dependencies: the firmware uses it too).
add_library(heli_freshness INTERFACE)
target_include_directories(heli_freshness INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)

# Real-time scheduling of a node process (SCHED_FIFO, locked memory, CPU affinity).
add_library(heli_realtime src/realtime.cpp)
target_include_directories(heli_realtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)

# DDS plumbing shared by every node: entities with the topics' QoS, lifecycle, logging, signals.
add_library(heli_node src/bounded_deletion.cpp src/dds.cpp src/dds_security.cpp src/node.cpp src/stale_segments.cpp)
target_include_directories(heli_node PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(heli_node PUBLIC heli_dds_settings heli_msgs spdlog::spdlog Threads::Threads PRIVATE OpenSSL::Crypto)

# Thread ids without a system call each (src/thread_id_cache.cpp says why). An object library,
# so that every executable that links it takes its syscall() in place of the C library's.
add_library(heli_thread_id_cache OBJECT src/thread_id_cache.cpp)
target_link_libraries(heli_thread_id_cache PUBLIC ${CMAKE_DL_LIBS})

# Fast DDS's refused send timeouts without a system call each (src/refused_send_timeout.cpp says
# why), an object library for the same reason: it takes the place of the C library's setsockopt().
add_library(heli_refused_send_timeout OBJECT src/refused_send_timeout.cpp)
target_link_libraries(heli_refused_send_timeout PUBLIC ${CMAKE_DL_LIBS})
