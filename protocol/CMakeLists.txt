# The serial protocol shared by host and board: no heap, no exceptions, no I/O (PROTOCOL.md).
add_library(heli_protocol src/protocol.cpp)
target_include_directories(heli_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)

# The decoder fuzzer (fuzz/fuzz_decoder.cpp). libFuzzer needs clang, which is not the project
# compiler: it is built by a custom command with clang++-14, and skipped when clang++-14 or its
# fuzzer/sanitizer runtimes (libclang-rt-14-dev) are missing.
# Host builds only: a cross build (the firmware image) could not run the corpus generator.
if(NOT CMAKE_CROSSCOMPILING)
  find_program(HELI_CLANGXX_14 clang++-14)
endif()
set(HELI_FUZZ_FLAGS -std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
set(heli_fuzz_ok FALSE)
if(HELI_CLANGXX_14)
  set(probe ${CMAKE_CURRENT_BINARY_DIR}/fuzz_probe.cpp)
  file(WRITE ${probe} "#include <cstddef>\n#include <cstdint>\nextern \"C\" int LLVMFuzzerTestOneInput(const std::uint8_t*, std::size_t) { return 0; }\n")
  execute_process(COMMAND ${HELI_CLANGXX_14} ${HELI_FUZZ_FLAGS} ${probe} -o ${CMAKE_CURRENT_BINARY_DIR}/fuzz_probe
                  RESULT_VARIABLE probe_result OUTPUT_QUIET ERROR_QUIET)
  if(probe_result EQUAL 0)
    set(heli_fuzz_ok TRUE)
  else()
    message(STATUS "heli_protocol: clang++-14 cannot link -fsanitize=fuzzer (libclang-rt-14-dev missing?); protocol_fuzz skipped")
  endif()
elseif(NOT CMAKE_CROSSCOMPILING)
  message(STATUS "heli_protocol: clang++-14 not found; protocol_fuzz skipped")
endif()

if(heli_fuzz_ok)
  # Seed corpus: valid frames of every message type, written by the project's own encoder.
  add_executable(heli_protocol_make_corpus fuzz/make_corpus.cpp)
  target_link_libraries(heli_protocol_make_corpus PRIVATE heli_protocol)
  set(HELI_FUZZ_CORPUS ${CMAKE_CURRENT_BINARY_DIR}/fuzz_corpus)
  set(HELI_FUZZ_ARTIFACTS ${CMAKE_CURRENT_BINARY_DIR}/fuzz_artifacts)
  add_custom_command(
    OUTPUT ${HELI_FUZZ_CORPUS}/.seeded
    COMMAND ${CMAKE_COMMAND} -E make_directory ${HELI_FUZZ_CORPUS} ${HELI_FUZZ_ARTIFACTS}
    COMMAND $<TARGET_FILE:heli_protocol_make_corpus> ${HELI_FUZZ_CORPUS}
    COMMAND ${CMAKE_COMMAND} -E touch ${HELI_FUZZ_CORPUS}/.seeded
    DEPENDS heli_protocol_make_corpus
    COMMENT "Writing the protocol fuzzer's seed corpus"
    VERBATIM)
  add_custom_command(
    OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/fuzz_decoder
    COMMAND ${HELI_CLANGXX_14} ${HELI_FUZZ_FLAGS} -I${CMAKE_CURRENT_SOURCE_DIR}/include
            ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz_decoder.cpp ${CMAKE_CURRENT_SOURCE_DIR}/src/protocol.cpp
            -o ${CMAKE_CURRENT_BINARY_DIR}/fuzz_decoder
    DEPENDS fuzz/fuzz_decoder.cpp src/protocol.cpp include/heli/protocol/protocol.hpp
    COMMENT "Building the protocol fuzzer with clang++-14"
    VERBATIM)
  add_custom_target(heli_protocol_fuzz ALL
                    DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/fuzz_decoder ${HELI_FUZZ_CORPUS}/.seeded)
  # Bounded run; libFuzzer exits non-zero on a crash, a trap or a sanitizer report (UBSan made
  # fatal by -fno-sanitize-recover=all), and the regex catches any report that would not.
  add_test(NAME protocol_fuzz
           COMMAND ${CMAKE_CURRENT_BINARY_DIR}/fuzz_decoder -max_total_time=20 -seed=1
                   -artifact_prefix=${HELI_FUZZ_ARTIFACTS}/ ${HELI_FUZZ_CORPUS})
  set_tests_properties(protocol_fuzz PROPERTIES
                       TIMEOUT 120
                       FAIL_REGULAR_EXPRESSION "ERROR: AddressSanitizer;ERROR: libFuzzer;runtime error:;deadly signal")
endif()
