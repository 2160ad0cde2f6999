# The embedded firmware: a standalone cross build (not part of the host project).
#   cmake -S firmware -B build-fw -DCMAKE_TOOLCHAIN_FILE=$PWD/firmware/cmake/arm-none-eabi.cmake
#   cmake --build build-fw -j2 && ctest --test-dir build-fw --output-on-failure
# Images:
#   heli_k64f.elf/.bin      NXP FRDM-K64F (MK64FN1M0VLL12), the paper's board
#   heli_qemu.elf           QEMU mps2-an386: the firmware flying a simulated rig (RK4 plant)
#   heli_qemu_bench.elf     QEMU mps2-an386: instruction counts of IncrementalMpc<float>::step
#   heli_qemu_horizons_m<M>.elf  QEMU mps2-an386: the step's cost over p for control horizon M
cmake_minimum_required(VERSION 3.22)
project(heli_firmware VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_CROSSCOMPILING)
  message(FATAL_ERROR "Configure with -DCMAKE_TOOLCHAIN_FILE=${CMAKE_CURRENT_SOURCE_DIR}/cmake/arm-none-eabi.cmake")
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

# Budgets of the K64F image (the part has 1 MB flash and 256 KB RAM; we allow a quarter each):
set(HELI_FLASH_BUDGET 262144 CACHE STRING "K64F flash budget in bytes (256 KiB)")
set(HELI_RAM_BUDGET 65536 CACHE STRING "K64F RAM budget in bytes: data + bss + stack (64 KiB)")
# UART0's rate: one of the rates OpenSDA passes (115200, 230400, 250000, 500000, 1000000; checked at
# compile time); the gateway's --baud must match. See README.md for the rate each tick needs.
set(HELI_BAUD 115200 CACHE STRING "K64F UART0 baud rate")
# Goal of the bench (informational; the bench fails only on a non-optimal step).
set(HELI_STEP_INSTRUCTION_GOAL 20000)

get_filename_component(HELI_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
set(HELI_FIRMWARE_CORE_SOURCE "${CMAKE_CURRENT_SOURCE_DIR}/core/src/firmware.cpp" CACHE FILEPATH "")
set(HELI_PROTOCOL_SOURCE "${HELI_ROOT}/protocol/src/protocol.cpp" CACHE FILEPATH "")
set(HELI_QP_FILE "${HELI_ROOT}/tests/data/mpc_qps.txt.gz" CACHE FILEPATH "QP file (.txt or .txt.gz) for the bench")
if(NOT HELI_EIGEN_INCLUDE_DIR)
  set(HELI_EIGEN_INCLUDE_DIR /usr/include/eigen3)
endif()

enable_testing()
find_program(HELI_QEMU qemu-system-arm)

add_compile_options(-Wall -Wextra)

# The portable core: firmware + protocol + the header-only math (model, estimator, controller).
add_library(heli_fw_core STATIC "${HELI_FIRMWARE_CORE_SOURCE}" "${HELI_PROTOCOL_SOURCE}" common/runtime.cpp common/fault.cpp)
target_include_directories(heli_fw_core PUBLIC
  core/include "${HELI_ROOT}/protocol/include" "${HELI_ROOT}/controller/include"
  "${HELI_ROOT}/estimator/include" "${HELI_ROOT}/model/include" "${HELI_ROOT}/common/include")
target_include_directories(heli_fw_core SYSTEM PUBLIC "${HELI_EIGEN_INCLUDE_DIR}")

# image(<name> <linker script> sources...): an ELF with a map file, its size report and checks.
function(heli_image name script)
  add_executable(${name} ${ARGN})
  set_target_properties(${name} PROPERTIES SUFFIX ".elf" LINK_DEPENDS "${script}")
  target_link_libraries(${name} PRIVATE heli_fw_core)
  target_link_options(${name} PRIVATE "-T${script}" "-Wl,-Map=$<TARGET_FILE_DIR:${name}>/${name}.map"
                      "-Wl,--print-memory-usage")
  add_custom_command(TARGET ${name} POST_BUILD
    COMMAND ${CMAKE_SIZE} -A -d $<TARGET_FILE:${name}> > $<TARGET_FILE_DIR:${name}>/${name}.size.txt
    COMMAND ${CMAKE_SIZE} -B -d $<TARGET_FILE:${name}>
    COMMAND ${CMAKE_COMMAND} -DELF=$<TARGET_FILE:${name}> -DNM=${CMAKE_NM} -DSIZE=${CMAKE_SIZE}
            -DFLASH_BUDGET=${HELI_FLASH_BUDGET} -DRAM_BUDGET=${HELI_RAM_BUDGET}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_image.cmake
    VERBATIM)
  add_test(NAME ${name}_image_check
    COMMAND ${CMAKE_COMMAND} -DELF=$<TARGET_FILE:${name}> -DNM=${CMAKE_NM} -DSIZE=${CMAKE_SIZE}
            -DFLASH_BUDGET=${HELI_FLASH_BUDGET} -DRAM_BUDGET=${HELI_RAM_BUDGET}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_image.cmake)
endfunction()

# vector_check(<image> <entries> <default handler> <reserved entries> <entry=handler,...>): the
# vector table's layout after linking (cmake/check_vectors.cmake), as a post-build step and a test.
function(vector_check name entries default reserved expect)
  set(args -DNM=${CMAKE_NM} -DOBJCOPY=${CMAKE_OBJCOPY} -DENTRIES=${entries} -DDEFAULT=${default}
           -DRESERVED=${reserved} -DEXPECT=${expect})
  set(${name}_vector_args ${args} PARENT_SCOPE)
  add_custom_command(TARGET ${name} POST_BUILD
    COMMAND ${CMAKE_COMMAND} -DELF=$<TARGET_FILE:${name}> ${args} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_vectors.cmake
    VERBATIM)
  add_test(NAME ${name}_vector_check
    COMMAND ${CMAKE_COMMAND} -DELF=$<TARGET_FILE:${name}> ${args} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_vectors.cmake)
endfunction()
# Cortex-M4 exceptions: entries 7-10 and 13 are reserved; IRQ n is entry 16 + n.
set(HELI_RESERVED_VECTORS "7,8,9,10,13")
set(HELI_EXCEPTION_VECTORS "0=__handler_stack_top,1=Reset_Handler,2=NMI_Handler,3=HardFault_Handler,4=MemManage_Handler,5=BusFault_Handler,6=UsageFault_Handler,11=SVC_Handler,12=DebugMon_Handler,14=PendSV_Handler,15=SysTick_Handler")

# --- NXP FRDM-K64F ------------------------------------------------------------------------------
heli_image(heli_k64f "${CMAKE_CURRENT_SOURCE_DIR}/k64f/k64f.ld"
  k64f/startup.cpp k64f/board_k64f.cpp k64f/main.cpp)
target_compile_definitions(heli_k64f PRIVATE HELI_BAUD=${HELI_BAUD})
# IRQs: UART0 RX/TX 31, UART0 error 32, PIT0 48, PORTC (pitch encoder) 61.
vector_check(heli_k64f 102 Default_Handler ${HELI_RESERVED_VECTORS}
  "${HELI_EXCEPTION_VECTORS},47=UART0_RX_TX_IRQHandler,48=UART0_ERR_IRQHandler,64=PIT0_IRQHandler,77=PORTC_IRQHandler")
# The check fails on an image whose DebugMon handler sits at entry 13 (reserved) instead of 12.
add_test(NAME vector_check_rejects_a_misplaced_handler
  COMMAND ${CMAKE_COMMAND} -DELF=$<TARGET_FILE:heli_k64f> -DOBJCOPY=${CMAKE_OBJCOPY} "-DCHECK_ARGS=${heli_k64f_vector_args}"
          -DCHECK=${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_vectors.cmake -DFROM=12 -DTO=13
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/test_vector_check.cmake)
set_tests_properties(vector_check_rejects_a_misplaced_handler PROPERTIES PASS_REGULAR_EXPRESSION "RESULT: the misplaced handler")
add_custom_command(TARGET heli_k64f POST_BUILD
  COMMAND ${CMAKE_OBJCOPY} -O binary $<TARGET_FILE:heli_k64f> $<TARGET_FILE_DIR:heli_k64f>/heli_k64f.bin
  VERBATIM)

# --- QEMU mps2-an386 ---------------------------------------------------------------------------
heli_image(heli_qemu "${CMAKE_CURRENT_SOURCE_DIR}/qemu/mps2.ld" qemu/startup.cpp qemu/sim_main.cpp)
# IRQs: UART0 TX 0, RX 1, overflow 12; the pitch encoder's pin-interrupt stand-in 20.
set(HELI_QEMU_VECTORS "${HELI_EXCEPTION_VECTORS},16=UART0_IRQHandler,17=UART0_IRQHandler,28=UART0_IRQHandler,36=PinEdge_IRQHandler")
vector_check(heli_qemu 48 Default_Handler ${HELI_RESERVED_VECTORS} "${HELI_QEMU_VECTORS}")

set(HELI_QP_HEADER "${CMAKE_CURRENT_BINARY_DIR}/generated/mpc_qp_cases.hpp")
add_custom_command(OUTPUT "${HELI_QP_HEADER}"
  COMMAND ${CMAKE_COMMAND} -E make_directory "${CMAKE_CURRENT_BINARY_DIR}/generated"
  COMMAND ${CMAKE_COMMAND} -DINPUT=${HELI_QP_FILE} -DOUTPUT=${HELI_QP_HEADER}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/qp_cases_header.cmake
  DEPENDS "${HELI_QP_FILE}" "${CMAKE_CURRENT_SOURCE_DIR}/cmake/qp_cases_header.cmake"
  COMMENT "Generating the bench's QP table from ${HELI_QP_FILE}")
heli_image(heli_qemu_bench "${CMAKE_CURRENT_SOURCE_DIR}/qemu/mps2.ld"
  qemu/startup.cpp qemu/bench_main.cpp "${HELI_QP_HEADER}")
target_include_directories(heli_qemu_bench PRIVATE "${CMAKE_CURRENT_BINARY_DIR}/generated")
vector_check(heli_qemu_bench 48 Default_Handler ${HELI_RESERVED_VECTORS} "${HELI_QEMU_VECTORS}")
# The QEMU images get the same checks and budgets (the bench carries ~50 KB of QP data).

# The horizon bench (scripts/bench_horizons_m4.sh builds the whole grid): one image per control
# horizon m, its MPC sized for exactly that m, running every p and sample time of the lists. The
# default is a smoke grid for ctest: the default tuning's m at three p.
set(HELI_HORIZON_BENCH_M "5" CACHE STRING "control horizons (1..10) of the horizon bench images")
set(HELI_HORIZON_BENCH_P "10,50,200" CACHE STRING "prediction horizons (m..1000) each horizon image runs")
set(HELI_HORIZON_BENCH_TS_US "50000" CACHE STRING "sample times (us) each horizon image runs")
foreach(m ${HELI_HORIZON_BENCH_M})
  heli_image(heli_qemu_horizons_m${m} "${CMAKE_CURRENT_SOURCE_DIR}/qemu/mps2.ld" qemu/startup.cpp qemu/horizons_main.cpp)
  target_compile_definitions(heli_qemu_horizons_m${m} PRIVATE HELI_HORIZON_M=${m}
    "HELI_HORIZON_P=${HELI_HORIZON_BENCH_P}" "HELI_HORIZON_TS_US=${HELI_HORIZON_BENCH_TS_US}")
endforeach()

if(HELI_QEMU)
  set(bench_cmd ${CMAKE_COMMAND} -DQEMU=${HELI_QEMU} -DELF=$<TARGET_FILE:heli_qemu_bench>
                -DICOUNT=shift=0 -DTIMEOUT=300 -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/run_qemu.cmake)
  add_custom_target(qemu_bench COMMAND ${bench_cmd} DEPENDS heli_qemu_bench USES_TERMINAL
                    COMMENT "IncrementalMpc<float>::step instruction counts under QEMU -icount shift=0")
  add_test(NAME qemu_bench COMMAND ${bench_cmd})
  set_tests_properties(qemu_bench PROPERTIES TIMEOUT 320 PASS_REGULAR_EXPRESSION "RESULT: PASS")
  # The smoke run of the horizon bench: every solve optimal, and configure() and the previewed
  # step cost more at every larger p (the image's RESULT).
  foreach(m ${HELI_HORIZON_BENCH_M})
    add_test(NAME qemu_horizons_m${m}
             COMMAND ${CMAKE_COMMAND} -DQEMU=${HELI_QEMU} -DELF=$<TARGET_FILE:heli_qemu_horizons_m${m}>
                     -DICOUNT=shift=0 -DTIMEOUT=600 -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/run_qemu.cmake)
    set_tests_properties(qemu_horizons_m${m} PROPERTIES TIMEOUT 620 PASS_REGULAR_EXPRESSION "not_optimal=0.*RESULT: PASS")
  endforeach()
  set(sim_cmd ${CMAKE_COMMAND} -DQEMU=${HELI_QEMU} -DELF=$<TARGET_FILE:heli_qemu>
              -DICOUNT=shift=0,sleep=off -DAPPEND=selftest -DTIMEOUT=300
              -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/run_qemu.cmake)
  add_custom_target(qemu_selftest COMMAND ${sim_cmd} DEPENDS heli_qemu USES_TERMINAL
                    COMMENT "The firmware flying the simulated rig in QEMU (scripted host)")
  add_test(NAME qemu_selftest COMMAND ${sim_cmd})
  set_tests_properties(qemu_selftest PROPERTIES TIMEOUT 320 PASS_REGULAR_EXPRESSION "RESULT: PASS")
  # The pitch decoder behind the pin-interrupt stand-in at the fastest pitch swing.
  add_test(NAME qemu_decoder
           COMMAND ${CMAKE_COMMAND} -DQEMU=${HELI_QEMU} -DELF=$<TARGET_FILE:heli_qemu> -DICOUNT=shift=0,sleep=off
                   -DAPPEND=decoder -DTIMEOUT=60 -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/run_qemu.cmake)
  set_tests_properties(qemu_decoder PROPERTIES TIMEOUT 90 PASS_REGULAR_EXPRESSION "illegal transitions 0.*RESULT: PASS")
  # A deliberate HardFault, NMI and main-stack overflow (BusFault): motors off and a reset, then
  # the next boot finds the ESC outputs off and reports the fault record over the protocol
  # (qemu/sim_main.cpp).
  foreach(kind hardfault nmi stack)
    set(exception 3)
    if(kind STREQUAL "nmi")
      set(exception 2)
    elseif(kind STREQUAL "stack")
      set(exception 5)
    endif()
    add_test(NAME qemu_fault_${kind}
             COMMAND ${CMAKE_COMMAND} -DQEMU=${HELI_QEMU} -DELF=$<TARGET_FILE:heli_qemu> -DICOUNT=shift=0,sleep=off
                     "-DAPPEND=fault ${kind}" -DREBOOT=ON -DTIMEOUT=60 -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/run_qemu.cmake)
    set_tests_properties(qemu_fault_${kind} PROPERTIES TIMEOUT 90 PASS_REGULAR_EXPRESSION
      "ESC outputs before the fault 1400 us / 1400 us.*FAULT: exception ${exception}, ESC outputs 1000 us / 1000 us; resetting.*boot 2: ESC outputs at boot 1000 us / 1000 us, fault record: exception ${exception}, faults 1, CFSR.*FaultReport frame on the UART: yes.*RESULT: PASS")
  endforeach()
else()
  message(WARNING "qemu-system-arm not found: the QEMU tests are not registered")
endif()
