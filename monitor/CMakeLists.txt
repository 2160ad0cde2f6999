# Recording and reading back the topics, and the live monitor participant.
# idl/heli.idl as a string: the omgidl schema of MCAP channels and Foxglove channels.
set(HELI_IDL_TEXT_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/heli_idl_text.hpp)
add_custom_command(
  OUTPUT ${HELI_IDL_TEXT_HEADER}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${PROJECT_SOURCE_DIR}/idl/heli.idl -DOUTPUT=${HELI_IDL_TEXT_HEADER}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake
  DEPENDS ${PROJECT_SOURCE_DIR}/idl/heli.idl ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake)

add_library(heli_monitor src/csv_format.cpp src/csv_table.cpp src/monitor_node.cpp src/cdr.cpp src/mcap_writer.cpp src/discovery.cpp src/live_view.cpp src/topic_tools.cpp ${HELI_IDL_TEXT_HEADER})
target_include_directories(heli_monitor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(heli_monitor PUBLIC heli_config heli_node PRIVATE heli_protocol heli_message_quote)

# `heli bridge`: the Foxglove WebSocket server (websocketpp on standalone asio, header-only).
find_package(nlohmann_json 3 REQUIRED)
find_path(WEBSOCKETPP_INCLUDE_DIR websocketpp/server.hpp REQUIRED)
find_path(ASIO_INCLUDE_DIR asio.hpp REQUIRED)
add_library(heli_foxglove_bridge src/foxglove_bridge.cpp)
target_include_directories(heli_foxglove_bridge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                           PRIVATE ${WEBSOCKETPP_INCLUDE_DIR} ${ASIO_INCLUDE_DIR})
target_compile_definitions(heli_foxglove_bridge PRIVATE ASIO_STANDALONE)
target_link_libraries(heli_foxglove_bridge PUBLIC heli_monitor heli_node PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
