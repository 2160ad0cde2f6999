# The portable firmware core, built for the host (the virtual board); firmware/CMakeLists.txt
# builds the same sources for the K64F and QEMU.
add_library(heli_firmware_core src/firmware.cpp)
target_include_directories(heli_firmware_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(heli_firmware_core PUBLIC heli_mpc heli_estimator heli_protocol heli_freshness)
