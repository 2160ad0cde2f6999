# Recording and reading back the topics, and the live monitor participant.
# idl/heli.idl as a string: the omgidl schema of MCAP channels and Foxglove channels.
set(HELI_IDL_TEXT_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/heli_idl_text.hpp)
add_custom_command(
  OUTPUT ${HELI_IDL_TEXT_HEADER}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${PROJECT_SOURCE_DIR}/idl/heli.idl -DOUTPUT=${HELI_IDL_TEXT_HEADER}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake
  DEPENDS ${PROJECT_SOURCE_DIR}/idl/heli.idl ${CMAKE_CURRENT_SOURCE_DIR}/embed_text.cmake)

add_library(heli_monitor src/csv_format.cpp src/csv_table.cpp src/monitor_node.cpp src/cdr.cpp ${HELI_IDL_TEXT_HEADER})
target_include_directories(heli_monitor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(heli_monitor PUBLIC heli_config heli_node)
