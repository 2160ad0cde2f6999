# cmake -DELF=<good image> -DOBJCOPY=<objcopy> -DCHECK_ARGS=<-D...;...> -DCHECK=<check_vectors.cmake>
#       -DFROM=<entry> -DTO=<entry> -P test_vector_check.cmake
# Shows that the vector-table check fails on an image with a misplaced handler: copies the good
# image, moves entry FROM to entry TO in its .isr_vector (the old DebugMon bug: 12 -> 13), and
# requires the check to pass on the original and to fail on the copy naming both entries.
cmake_minimum_required(VERSION 3.22)
set(bin "${ELF}.misplaced.bin")
set(bad "${ELF}.misplaced.elf")
execute_process(COMMAND "${OBJCOPY}" -O binary --only-section=.isr_vector "${ELF}" "${bin}.good" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cannot extract .isr_vector")
endif()
file(COPY_FILE "${bin}.good" "${bin}")
# Entry TO gets FROM's word, entry FROM becomes 0.
execute_process(COMMAND dd if=${bin}.good of=${bin} bs=4 skip=${FROM} seek=${TO} count=1 conv=notrunc status=none)
execute_process(COMMAND dd if=/dev/zero of=${bin} bs=4 seek=${FROM} count=1 conv=notrunc status=none)
execute_process(COMMAND "${OBJCOPY}" --update-section .isr_vector=${bin} "${ELF}" "${bad}" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cannot write ${bad}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -DELF=${ELF} ${CHECK_ARGS} -P ${CHECK} RESULT_VARIABLE good_rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
if(NOT good_rc EQUAL 0)
  message(FATAL_ERROR "the check fails on the good image:\n${out}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -DELF=${bad} ${CHECK_ARGS} -P ${CHECK} RESULT_VARIABLE bad_rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
message("${out}")
if(bad_rc EQUAL 0)
  message(FATAL_ERROR "the check passed an image whose entry ${FROM} was moved to ${TO}")
endif()
if(NOT out MATCHES "entry ${FROM}:" OR NOT out MATCHES "entry ${TO}:")
  message(FATAL_ERROR "the check failed without naming entries ${FROM} and ${TO}")
endif()
file(REMOVE "${bin}" "${bin}.good" "${bad}")
message("RESULT: the misplaced handler (entry ${FROM} -> ${TO}) fails the check")
