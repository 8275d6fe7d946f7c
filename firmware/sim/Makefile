# robotsim: simavr harness for the firmware ELF.  make [BUILD=build]
BUILD  ?= build
CC     ?= gcc
PKGS   := simavr simavrparts
CFLAGS := -O2 -g -std=gnu11 -Wall -Wextra -Werror $(shell pkg-config --cflags $(PKGS))
LDLIBS := $(shell pkg-config --libs $(PKGS)) -lelf -lpthread -lutil

$(BUILD)/robotsim: robotsim.c Makefile
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS) -o $@ $< $(LDLIBS)

.PHONY: clean
clean:
	rm -rf $(BUILD)
