# The example, for the host and for a Cortex-M4F. Outputs go to ../../build/embedded (ignored by git).
#
#   make host        host, double build: build and run (prints the attitude, exit code 0 = converged)
#   make host-float  host, float build (the precision of the microcontroller build): build and run
#   make m4f         Cortex-M4F firmware ELF (float build, -Os, no heap, no stdio), and its size
#   make clean
#
# One-line equivalents:
#   cc -std=c99 -O2 -DCOAHRS_EXAMPLE_PRINT -I../../core/include main.c ../../core/src/*.c -lm -o example
#   arm-none-eabi-gcc -std=c99 -DCOAHRS_USE_FLOAT -Os -mcpu=cortex-m4 -mthumb -mfloat-abi=hard \
#       -mfpu=fpv4-sp-d16 -ffunction-sections -fdata-sections -I../../core/include \
#       -nostartfiles --specs=nano.specs -Wl,--gc-sections -T cortex_m4.ld \
#       main.c startup_cm4.c ../../core/src/*.c -lm -o firmware.elf

CORE ?= ../../core
BUILD ?= ../../build/embedded
CROSS ?= arm-none-eabi-

CORE_SRC := $(wildcard $(CORE)/src/*.c)
CORE_INC := $(wildcard $(CORE)/include/coahrs/*.h)
WARN := -Wall -Wextra -Wpedantic -Wdouble-promotion -Wconversion

HOST_CFLAGS := -std=c99 -O2 $(WARN) -DCOAHRS_EXAMPLE_PRINT -I$(CORE)/include
M4F_CFLAGS := -std=c99 -DCOAHRS_USE_FLOAT -Os -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 \
              -ffunction-sections -fdata-sections $(WARN) -I$(CORE)/include
# No crt0 (startup_cm4.c starts the part), newlib-nano, and no syscall stubs: a malloc (_sbrk) or
# printf (_write) anywhere makes the link fail.
M4F_LDFLAGS := -nostartfiles --specs=nano.specs -Wl,--gc-sections -T cortex_m4.ld -Wl,-Map=$(BUILD)/firmware.map

.PHONY: all host host-float m4f clean
all: host m4f

host: $(BUILD)/example
	$(BUILD)/example

host-float: $(BUILD)/example_float
	$(BUILD)/example_float

m4f: $(BUILD)/firmware.elf
	$(CROSS)size -A $<

$(BUILD):
	mkdir -p $@

$(BUILD)/example: main.c $(CORE_SRC) $(CORE_INC) | $(BUILD)
	$(CC) $(HOST_CFLAGS) main.c $(CORE_SRC) -lm -o $@

$(BUILD)/example_float: main.c $(CORE_SRC) $(CORE_INC) | $(BUILD)
	$(CC) $(HOST_CFLAGS) -DCOAHRS_USE_FLOAT main.c $(CORE_SRC) -lm -o $@

$(BUILD)/firmware.elf: main.c startup_cm4.c cortex_m4.ld $(CORE_SRC) $(CORE_INC) | $(BUILD)
	$(CROSS)gcc $(M4F_CFLAGS) $(M4F_LDFLAGS) main.c startup_cm4.c $(CORE_SRC) -lm -o $@

clean:
	rm -f $(BUILD)/example $(BUILD)/example_float $(BUILD)/firmware.elf $(BUILD)/firmware.map
