# Reference firmware of the gyrocal dev-board bridge (portable C99).
#   make test     host unit tests against ../vectors/vectors.json (run by pytest: tests/test_firmware*.py)
#   make virtual_board   the host port used by drivers/emul/serial_virtual_board.py (emu:bridge)
#   make cross    the core for a Cortex-M0+ (arm-none-eabi-gcc), prints flash/RAM use
#   port/pico/    Raspberry Pi Pico port (builds only with the pico-sdk, see port/pico/CMakeLists.txt)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -g -Wall -Wextra -Wpedantic -Wconversion -Werror
BUILD ?= build
CORE := src/bridge_framing.c src/bridge_frame.c src/bridge_command.c src/bridge_mpu6050.c src/bridge_app.c
HOST := host/mpu6050_sim.c
HEADERS := $(wildcard src/*.h host/*.h)

ARM_CC ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
CROSS_FLAGS := -std=c99 -mcpu=cortex-m0plus -mthumb -Os -ffunction-sections -fdata-sections \
	-Wall -Wextra -Werror

.PHONY: all test virtual_board cross clean

all: $(BUILD)/virtual_board $(BUILD)/test_bridge

virtual_board: $(BUILD)/virtual_board

$(BUILD):
	mkdir -p $(BUILD)

# -o to a temporary name then mv: a concurrent user never runs a half-written binary
$(BUILD)/virtual_board: host/virtual_board.c $(CORE) $(HOST) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS) -o $@.tmp.$$$$ host/virtual_board.c $(CORE) $(HOST) -lm && mv -f $@.tmp.$$$$ $@

$(BUILD)/test_bridge: tests/test_bridge.c $(CORE) $(HOST) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS) -o $@.tmp.$$$$ tests/test_bridge.c $(CORE) $(HOST) -lm && mv -f $@.tmp.$$$$ $@

test: $(BUILD)/test_bridge
	./$(BUILD)/test_bridge ../vectors/vectors.json

cross:
	@command -v $(ARM_CC) >/dev/null 2>&1 || { \
		echo "make cross: $(ARM_CC) not found. Install Debian's gcc-arm-none-eabi (about 440 MB:" \
		     "apt-get install gcc-arm-none-eabi binutils-arm-none-eabi) or pass ARM_CC=/path/to/arm-none-eabi-gcc" >&2; \
		exit 1; }
	mkdir -p $(BUILD)/cross
	for f in $(CORE); do \
		$(ARM_CC) $(CROSS_FLAGS) -c $$f -o $(BUILD)/cross/$$(basename $$f .c).o || exit 1; \
	done
	@echo "Cortex-M0+ core (-Os): text = flash, data + bss = RAM (bss includes BridgeApp if static)"
	$(ARM_SIZE) -t $(BUILD)/cross/*.o

clean:
	rm -rf $(BUILD)
