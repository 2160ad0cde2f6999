# cmake -DQEMU=<qemu-system-arm> -DELF=<image> [-DTIMEOUT=s] [-DICOUNT=shift=0] [-DAPPEND=text] [-DREBOOT=ON]
#       -P run_qemu.cmake
# Runs a semihosting image on mps2-an386, prints its console, fails on a non-zero exit status. A
# guest reset ends QEMU (-no-reboot) unless REBOOT is on: then the machine restarts, RAM kept.
if(NOT TIMEOUT)
  set(TIMEOUT 120)
endif()
set(args -M mps2-an386 -display none -monitor none -serial stdio
         -semihosting-config enable=on,target=native -kernel "${ELF}")
if(NOT REBOOT)
  list(APPEND args -no-reboot)
endif()
if(ICOUNT)
  list(APPEND args -icount "${ICOUNT}")
endif()
if(APPEND)
  list(APPEND args -append "${APPEND}")
endif()
execute_process(COMMAND "${QEMU}" ${args} TIMEOUT ${TIMEOUT} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${ELF} under QEMU: exit status '${rc}'")
endif()
