# The board's firmware with Debian's toolchain (gcc-avr, avr-libc, arduino-core-avr): nothing is downloaded.
#   make            the Mega image (driver role) and the Uno image (sensor role), with their flash and RAM use
#   make flash PORT=/dev/ttyACM0 [BOARD=mega]   onto a board with avrdude (docs/firmware.md)
ARDUINO ?= /usr/share/arduino/hardware/arduino/avr
CORE := $(ARDUINO)/cores/arduino
WIRE := $(ARDUINO)/libraries/Wire/src
BUILD ?= build
SKETCH := smasense_board
SOURCES := $(SKETCH)/board.cpp $(SKETCH)/drivers.cpp $(SKETCH)/hal_avr.cpp
CORE_C := $(wildcard $(CORE)/*.c) $(WIRE)/utility/twi.c
# the core's parts the board uses (its String class, USB and networking are not)
CORE_CXX := $(addprefix $(CORE)/,main.cpp HardwareSerial.cpp HardwareSerial0.cpp Print.cpp abi.cpp new.cpp) $(WIRE)/Wire.cpp
FLAGS := -Os -ffunction-sections -fdata-sections -DF_CPU=16000000L -DARDUINO=10807 -DARDUINO_ARCH_AVR \
         -I$(CORE) -I$(WIRE) -I$(WIRE)/utility -Wall
CXXFLAGS := $(FLAGS) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics -fpermissive
LDFLAGS := -Wl,--gc-sections -Os

# board: mcu, variant, role, the flash its bootloader leaves and its RAM (size.py holds the budgets: 75 %, 60 %)
mega_MCU := atmega2560
mega_VARIANT := mega
mega_ROLE := ROLE_DRIVER
mega_FLASH := 253952
mega_RAM := 8192
mega_PROG := wiring
uno_MCU := atmega328p
uno_VARIANT := standard
uno_ROLE := ROLE_SENSOR
uno_FLASH := 32256
uno_RAM := 2048
uno_PROG := arduino

BOARDS := mega uno
.PHONY: all flash clean
all: $(foreach b,$(BOARDS),$(BUILD)/$(b)/$(SKETCH).hex) $(BUILD)/uart_drive

# the image in simavr with its UART driven from a test (tests/firmware/test_avr_image.py)
$(BUILD)/uart_drive: simavr/uart_drive.c
	@mkdir -p $(BUILD)
	@gcc -O2 -Wall -Werror -o $@ $< -lsimavr

define board_rules
$(BUILD)/$(1)/$(SKETCH).elf: $(SOURCES) $(SKETCH)/main_avr.cpp $(wildcard $(SKETCH)/*.h)
	@mkdir -p $(BUILD)/$(1)
	@for f in $(CORE_C); do avr-gcc -mmcu=$($(1)_MCU) $(FLAGS) -w -std=gnu11 -I$(ARDUINO)/variants/$($(1)_VARIANT) \
	  -c $$$$f -o $(BUILD)/$(1)/$$$$(basename $$$$f).o || exit 1; done
	@for f in $(CORE_CXX); do avr-g++ -mmcu=$($(1)_MCU) $(CXXFLAGS) -w -I$(ARDUINO)/variants/$($(1)_VARIANT) \
	  -c $$$$f -o $(BUILD)/$(1)/$$$$(basename $$$$f).o || exit 1; done
	@for f in $(SOURCES) $(SKETCH)/main_avr.cpp; do avr-g++ -mmcu=$($(1)_MCU) $(CXXFLAGS) -Wextra -Werror -Wno-type-limits \
	  -DSMASENSE_ROLE=$($(1)_ROLE) -I$(ARDUINO)/variants/$($(1)_VARIANT) -c $$$$f -o $(BUILD)/$(1)/$$$$(basename $$$$f).o \
	  || exit 1; done
	@avr-gcc -mmcu=$($(1)_MCU) $(LDFLAGS) -o $$@ $(BUILD)/$(1)/*.o -lm
$(BUILD)/$(1)/$(SKETCH).hex: $(BUILD)/$(1)/$(SKETCH).elf
	@avr-objcopy -O ihex -R .eeprom $$< $$@
	@python3 size.py $$< $($(1)_FLASH) $($(1)_RAM) $(1)
endef
$(foreach b,$(BOARDS),$(eval $(call board_rules,$(b))))

BOARD ?= mega
flash: $(BUILD)/$(BOARD)/$(SKETCH).hex
	@test -n "$(PORT)" || { echo "name the board's port: make flash PORT=/dev/ttyACM0"; exit 2; }
	avrdude -p $($(BOARD)_MCU) -c $($(BOARD)_PROG) -P $(PORT) -b 115200 -D \
	  -U flash:w:$<:i

clean:
	rm -rf $(BUILD)
