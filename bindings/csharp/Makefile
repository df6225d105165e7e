# Reflex for C#: the binding (Reflex.dll), its tests and the C# host loop, under mono.
#
#   make -C bindings/csharp test        # Tests.exe: the binding against libreflex.so
#   make -C bindings/csharp host-loop   # HostLoop.exe on bin_picking.ron into $(BUILD)/events.jsonl
#   make -C bindings/csharp compare     # host_loop.c and HostLoop.exe: equal events.jsonl
#
# LIBDIR is the folder of libreflex.so (default: the workspace's release build); BUILD the
# output folder. Needs Debian's mono-mcs and mono-runtime (and cc for the layout check).

ROOT     := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/../..)
LIBDIR   ?= $(ROOT)/target/release
BUILD    ?= $(ROOT)/target/csharp
CC       ?= cc
MCS      ?= mcs
MONO     ?= mono
MCSFLAGS := -warn:4 -warnaserror -debug
CFLAGS   := -std=c11 -Wall -Wextra -Wpedantic -Werror -I$(ROOT)/bindings/c/include
RUN      := LD_LIBRARY_PATH=$(LIBDIR)$${LD_LIBRARY_PATH:+:$$LD_LIBRARY_PATH} $(MONO) --debug

SCENARIO  ?= $(ROOT)/scenarios/bin_picking.ron
HOST_ARGS ?= --size 128x106 --duration 4

HEADER := $(ROOT)/bindings/c/include/reflex.h

.PHONY: all lib test host-loop compare clean

all: test

lib:
	@test -f $(LIBDIR)/libreflex.so || { echo "no $(LIBDIR)/libreflex.so: build it (cargo build --release -p reflex-ffi) or set LIBDIR"; exit 1; }
	@$(MAKE) -s -C $(ROOT)/bindings/c lib SKIP_CARGO=1 LIBDIR=$(LIBDIR)

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/Reflex.dll: Reflex.cs | $(BUILD)
	$(MCS) $(MCSFLAGS) -target:library -out:$@ Reflex.cs

$(BUILD)/HostLoop.exe: HostLoop.cs $(BUILD)/Reflex.dll
	$(MCS) $(MCSFLAGS) -r:$(BUILD)/Reflex.dll -out:$@ HostLoop.cs

# The tests include HostLoop.cs to run its loop on the quiet cell.
$(BUILD)/Tests.exe: Tests.cs HostLoop.cs $(BUILD)/Reflex.dll
	$(MCS) $(MCSFLAGS) -r:$(BUILD)/Reflex.dll -main:ReflexTests.Program -out:$@ Tests.cs HostLoop.cs

# The C compiler's sizes and offsets of reflex.h's structs, for the layout check.
$(BUILD)/layout.txt: tests/layout.c $(HEADER) | $(BUILD)
	$(CC) $(CFLAGS) -o $(BUILD)/layout tests/layout.c
	$(BUILD)/layout > $@

test: lib $(BUILD)/Tests.exe $(BUILD)/layout.txt
	$(RUN) $(BUILD)/Tests.exe $(ROOT) $(BUILD)/layout.txt

host-loop: lib $(BUILD)/HostLoop.exe
	$(RUN) $(BUILD)/HostLoop.exe $(SCENARIO) $(BUILD)/events.jsonl $(HOST_ARGS); \
	  code=$$?; echo "HostLoop.exe exited $$code"; test $$code -eq 0 -o $$code -eq 3

$(BUILD)/host_loop: $(ROOT)/bindings/c/examples/host_loop.c $(HEADER) | $(BUILD)
	$(CC) $(CFLAGS) -o $@ $< -L$(LIBDIR) -Wl,-rpath,$(LIBDIR) -lreflex -lm

# Both hosts on the same scenario and options: their event logs are equal byte for byte.
compare: host-loop $(BUILD)/host_loop
	$(BUILD)/host_loop $(SCENARIO) $(BUILD)/events-c.jsonl $(HOST_ARGS); \
	  code=$$?; echo "host_loop exited $$code"; test $$code -eq 0 -o $$code -eq 3
	cmp $(BUILD)/events-c.jsonl $(BUILD)/events.jsonl
	@echo "events.jsonl of host_loop.c and HostLoop.exe are identical ($$(wc -l < $(BUILD)/events.jsonl) lines)"

clean:
	rm -rf $(BUILD)
