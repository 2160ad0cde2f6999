# CMake toolchain file: bare-metal Cortex-M4F (NXP K64F, QEMU mps2-an386) with Debian's
# gcc-arm-none-eabi 12.2 + newlib-nano. Flags as verified in /work/shared/TOOLCHAIN.md.
#   cmake -S firmware -B build-fw -DCMAKE_TOOLCHAIN_FILE=$PWD/firmware/cmake/arm-none-eabi.cmake
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_OBJCOPY arm-none-eabi-objcopy CACHE FILEPATH "objcopy")
set(CMAKE_SIZE arm-none-eabi-size CACHE FILEPATH "size")
set(CMAKE_NM arm-none-eabi-nm CACHE FILEPATH "nm")
# No host executable can be linked without a linker script: test the compiler with a library.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(HELI_MCU_FLAGS "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard")
set(HELI_COMMON_FLAGS "${HELI_MCU_FLAGS} -O2 -ffunction-sections -fdata-sections -fno-math-errno -DNDEBUG -DEIGEN_NO_MALLOC -DEIGEN_NO_IO -DEIGEN_DONT_VECTORIZE")
set(CMAKE_C_FLAGS_INIT "${HELI_COMMON_FLAGS}")
set(CMAKE_ASM_FLAGS_INIT "${HELI_MCU_FLAGS}")
set(CMAKE_CXX_FLAGS_INIT "${HELI_COMMON_FLAGS} -fno-exceptions -fno-rtti -fno-threadsafe-statics -fno-use-cxa-atexit")
# Release/Debug must not change the flags above (-O2 and NDEBUG are part of the budget).
foreach(cfg RELEASE DEBUG RELWITHDEBINFO MINSIZEREL)
  set(CMAKE_C_FLAGS_${cfg}_INIT "")
  set(CMAKE_CXX_FLAGS_${cfg}_INIT "")
endforeach()
set(CMAKE_EXE_LINKER_FLAGS_INIT "${HELI_MCU_FLAGS} -nostartfiles -Wl,--gc-sections --specs=nano.specs --specs=nosys.specs")

# Header-only Eigen from the host (Debian libeigen3-dev).
set(HELI_EIGEN_INCLUDE_DIR /usr/include/eigen3 CACHE PATH "Eigen 3.4 headers")

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
