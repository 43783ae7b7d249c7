# Raspberry Pi Pico port of the gyrocal bridge firmware.
#   export PICO_SDK_PATH=/path/to/pico-sdk
#   cmake -S firmware_bridge/c/port/pico -B build-pico && cmake --build build-pico
# then copy build-pico/gyrocal_bridge.uf2 to the Pico in BOOTSEL mode.
# Wiring: MPU-6050 SDA -> GP4, SCL -> GP5, VCC -> 3V3, GND -> GND (AD0 low: address 0x68).
cmake_minimum_required(VERSION 3.13)
if(NOT DEFINED ENV{PICO_SDK_PATH})
    message(FATAL_ERROR "PICO_SDK_PATH is not set: this port builds only with the Raspberry Pi pico-sdk")
endif()
include($ENV{PICO_SDK_PATH}/external/pico_sdk_import.cmake)
project(gyrocal_bridge C CXX ASM)
set(CMAKE_C_STANDARD 99)
pico_sdk_init()

set(CORE ../../src)
execute_process(COMMAND git rev-parse --short=8 HEAD WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                OUTPUT_VARIABLE GIT_HASH OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT GIT_HASH)
    set(GIT_HASH "unknown")
endif()

add_executable(gyrocal_bridge
    main.c
    ${CORE}/bridge_framing.c ${CORE}/bridge_frame.c ${CORE}/bridge_command.c
    ${CORE}/bridge_mpu6050.c ${CORE}/bridge_app.c)
target_compile_definitions(gyrocal_bridge PRIVATE GYROCAL_BRIDGE_GIT="${GIT_HASH}")
target_compile_options(gyrocal_bridge PRIVATE -Wall -Wextra)
target_link_libraries(gyrocal_bridge pico_stdlib hardware_i2c)
pico_enable_stdio_usb(gyrocal_bridge 1)
pico_enable_stdio_uart(gyrocal_bridge 0)
pico_add_extra_outputs(gyrocal_bridge)
