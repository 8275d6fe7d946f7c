# P-2 robot firmware.  make [BAUD=38400] [ROBOT_ID=0] [BUILD=build]
#   make flash [PORT=/dev/ttyUSB0] [PROGRAMMER=usbasp]    make fuses    make host
MCU        ?= atmega88p
F_CPU      ?= 20000000
BAUD       ?= 38400
ROBOT_ID   ?= 0
BUILD      ?= build
PROGRAMMER ?= usbasp
PORT       ?= usb
HOST_CC    ?= gcc

# Fuses: external full-swing crystal 20 MHz, slowest start-up (CKSEL=0111, SUT=11),
# no CKDIV8; BOD 2.7 V; SPIEN on; EESAVE keeps the EEPROM across flashing.
LFUSE := 0xF7
HFUSE := 0xD5
EFUSE := 0xF9

CC      := avr-gcc
OBJCOPY := avr-objcopy
SIZE    := avr-size
SRCS    := main.c robot.c xbee.c
CORE    := robot.c xbee.c
HDRS    := protocol.h robot.h xbee.h
WARN    := -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes
CFLAGS  := -mmcu=$(MCU) -DF_CPU=$(F_CPU)UL -DBAUD=$(BAUD) -DROBOT_ID=$(ROBOT_ID) \
           -Os -std=gnu11 $(WARN) -ffunction-sections -fdata-sections
# simavr's .mmcu section (core name and clock in the ELF) if its header is installed.
MMCU_H  := $(wildcard /usr/include/simavr/avr/avr_mcu_section.h)
ifneq ($(MMCU_H),)
CFLAGS  += -DHAVE_MMCU -I$(dir $(MMCU_H))
endif
# --gc-sections would drop .mmcu (nothing references it): anchor it with --undefined.
LDFLAGS := -Wl,--gc-sections -Wl,--undefined=_mmcu

ELF := $(BUILD)/robot.elf
HEX := $(BUILD)/robot.hex

.PHONY: all size host flash fuses clean
all: $(HEX) size

$(ELF): $(SRCS) $(HDRS) Makefile | $(BUILD)
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $(SRCS)

# Only the sections that go to flash: .mmcu is simulator metadata.
$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -j .text -j .data $< $@

# avr-size would count .mmcu as text; sum the real sections instead.
size: $(ELF)
	@$(SIZE) -A $(ELF) | awk '$$1==".text"||$$1==".data"{f+=$$2} $$1==".data"||$$1==".bss"||$$1==".noinit"{r+=$$2} \
		END{printf "flash: %d bytes (%.1f%% of 8192)  RAM: %d bytes (%.1f%% of 1024)\n", f, f*100/8192, r, r*100/1024}'

# The portable core as a shared library, for the ctypes host tests.
host: $(BUILD)/libcore.so
$(BUILD)/libcore.so: $(CORE) host/shim.c $(HDRS) Makefile | $(BUILD)
	$(HOST_CC) -shared -fPIC -O2 -g -std=c11 $(WARN) -I. -o $@ $(CORE) host/shim.c

$(BUILD):
	mkdir -p $@

flash: $(HEX)
	avrdude -p m88p -c $(PROGRAMMER) -P $(PORT) -U flash:w:$(HEX):i

fuses:
	avrdude -p m88p -c $(PROGRAMMER) -P $(PORT) -U lfuse:w:$(LFUSE):m -U hfuse:w:$(HFUSE):m -U efuse:w:$(EFUSE):m

clean:
	rm -rf $(BUILD)
