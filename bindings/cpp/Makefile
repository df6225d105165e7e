# Reflex C++ API (include/reflex.hpp, header-only over bindings/c/include/reflex.h):
# build and run its tests and the C++ host loop against a built libreflex.
#
#   make -C bindings/cpp test       # test_api, host_loop on bin_picking, and the events of
#                                   # host_loop.cpp compared byte for byte with host_loop.c's
#   make -C bindings/cpp asan       # the same programs with -fsanitize=address,undefined
#                                   # (LeakSanitizer on)
#   make -C bindings/cpp valgrind   # test_api and a short host_loop under valgrind
#   make -C bindings/cpp libcxx     # host_loop.cpp with clang++ and libc++, same library, same events
#   make -C bindings/cpp install PREFIX=DIR   # DIR/include/reflex.hpp (beside bindings/c's install)
#
# LIBDIR is the folder holding libreflex.so (default: the workspace's release build, made by
# `cargo build --release -p reflex-ffi`); BUILD is where binaries and event logs go.

ROOT      := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/../..)
LIBDIR    ?= $(ROOT)/target/release
BUILD     ?= $(ROOT)/target/cpp
PREFIX    ?= /usr/local
CC        ?= gcc
CXX       ?= g++
CLANGXX   ?= clang++
VALGRIND  ?= valgrind

CPP       := $(ROOT)/bindings/cpp
INCLUDES  := -I$(ROOT)/bindings/c/include -I$(CPP)/include
OPT       ?= -O2 -g
CXXFLAGS  := -std=c++20 -Wall -Wextra -Wpedantic -Werror $(OPT) $(INCLUDES)
CFLAGS    := -std=c11 -Wall -Wextra -Wpedantic -Werror $(OPT) $(INCLUDES)
LDLIBS    := -L$(LIBDIR) -Wl,-rpath,$(LIBDIR) -lreflex
# test_api checks panic catching through reflex_engine_debug_panic (bindings/c/tests/test_hooks.h),
# which only reflex-ffi's testing build has: bindings/c's testlib builds it into TESTLIBDIR and
# leaves the production library in LIBDIR without it. DT_RPATH: the copy wins over LD_LIBRARY_PATH.
TESTLIBDIR ?= $(or $(CARGO_TARGET_DIR),$(ROOT)/target)/c-tests/lib
TEST_LDLIBS := -L$(TESTLIBDIR) -Wl,--disable-new-dtags,-rpath,$(TESTLIBDIR) -lreflex
TEST_INCLUDES := -I$(ROOT)/bindings/c/tests
SANITIZE  := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
HEADERS   := $(CPP)/include/reflex.hpp $(ROOT)/bindings/c/include/reflex.h
LIB       := $(LIBDIR)/libreflex.so

# The host loop's run in `test` and `asan`, and the shorter one under valgrind (~30x slower).
SCENARIO      ?= $(ROOT)/scenarios/bin_picking.ron
HOST_ARGS     ?= --size 128x106 --duration 4
VG_HOST_ARGS  ?= --size 64x53 --duration 1.5

export REFLEX_ROOT := $(ROOT)
# LeakSanitizer on, no suppressions: a forgotten handle (Rust allocations included) fails.
ASAN_ENV := ASAN_OPTIONS=detect_leaks=1:halt_on_error=1 \
            UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
VG := $(VALGRIND) --quiet --error-exitcode=1 --leak-check=full \
      --errors-for-leak-kinds=definite,indirect,possible \
      --suppressions=$(ROOT)/bindings/c/valgrind.supp

.PHONY: all lib test compare asan valgrind libcxx install clean FORCE

all: test

# The SONAME link libreflex.so.0 beside LIBDIR's library (bindings/c's lib target makes it).
lib:
	@test -f $(LIB) || { echo "no $(LIB): build it with 'cargo build --release -p reflex-ffi' or set LIBDIR" >&2; exit 1; }
	@$(MAKE) -s -C $(ROOT)/bindings/c lib SKIP_CARGO=1 LIBDIR=$(LIBDIR)

$(TESTLIBDIR)/stamp: FORCE
	$(MAKE) -C $(ROOT)/bindings/c testlib LIBDIR=$(LIBDIR) PROFILE=$(notdir $(LIBDIR)) TESTLIB=$(TESTLIBDIR)

$(BUILD) $(BUILD)/asan:
	mkdir -p $@

$(BUILD)/test_api: $(CPP)/tests/test_api.cpp $(HEADERS) $(TESTLIBDIR)/stamp | $(BUILD)
	$(CXX) $(CXXFLAGS) $(TEST_INCLUDES) -o $@ $< $(TEST_LDLIBS)

$(BUILD)/host_loop: $(CPP)/examples/host_loop.cpp $(HEADERS) $(LIB) | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ $< $(LDLIBS)

$(BUILD)/asan/test_api: $(CPP)/tests/test_api.cpp $(HEADERS) $(TESTLIBDIR)/stamp | $(BUILD)/asan
	$(CXX) $(CXXFLAGS) $(TEST_INCLUDES) $(SANITIZE) -o $@ $< $(TEST_LDLIBS)

$(BUILD)/asan/host_loop: $(CPP)/examples/host_loop.cpp $(HEADERS) $(LIB) | $(BUILD)/asan
	$(CXX) $(CXXFLAGS) $(SANITIZE) -o $@ $< $(LDLIBS)

# The C host the C++ one must agree with, byte for byte.
$(BUILD)/host_loop_c: $(ROOT)/bindings/c/examples/host_loop.c $(ROOT)/bindings/c/include/reflex.h $(LIB) | $(BUILD)
	$(CC) $(CFLAGS) -o $@ $< $(LDLIBS) -lm

test: lib $(BUILD)/test_api compare
	$(BUILD)/test_api

# host_loop.cpp and host_loop.c with the same arguments; the event logs must be byte-identical.
compare: lib $(BUILD)/host_loop $(BUILD)/host_loop_c
	$(BUILD)/host_loop $(SCENARIO) $(BUILD)/events_cpp.jsonl $(HOST_ARGS)
	$(BUILD)/host_loop_c $(SCENARIO) $(BUILD)/events_c.jsonl $(HOST_ARGS)
	cmp $(BUILD)/events_c.jsonl $(BUILD)/events_cpp.jsonl
	@echo "compare: host_loop.cpp and host_loop.c wrote byte-identical events ($$(wc -l < $(BUILD)/events_c.jsonl) lines)"

asan: lib $(BUILD)/asan/test_api $(BUILD)/asan/host_loop
	$(ASAN_ENV) $(BUILD)/asan/test_api
	$(ASAN_ENV) $(BUILD)/asan/host_loop $(SCENARIO) $(BUILD)/asan/events.jsonl $(HOST_ARGS)

valgrind: lib $(BUILD)/test_api $(BUILD)/host_loop
	$(VG) $(BUILD)/test_api
	$(VG) $(BUILD)/host_loop $(SCENARIO) $(BUILD)/events_valgrind.jsonl $(VG_HOST_ARGS)

# The same host built with clang++ and libc++ (Debian: clang libc++-dev libc++abi-dev) against
# the same libreflex.so: only C types cross the boundary, so any C++ compiler and standard
# library will do, and the events are those of host_loop.c.
libcxx: lib $(BUILD)/host_loop_c | $(BUILD)
	$(CLANGXX) -std=c++20 -stdlib=libc++ -Wall -Wextra -Wpedantic -Werror $(OPT) $(INCLUDES) \
	  -o $(BUILD)/host_loop_libcxx $(CPP)/examples/host_loop.cpp $(LDLIBS)
	$(BUILD)/host_loop_libcxx $(SCENARIO) $(BUILD)/events_libcxx.jsonl $(HOST_ARGS)
	$(BUILD)/host_loop_c $(SCENARIO) $(BUILD)/events_c.jsonl $(HOST_ARGS)
	cmp $(BUILD)/events_c.jsonl $(BUILD)/events_libcxx.jsonl
	@echo "libcxx: host_loop.cpp (clang++, libc++) and host_loop.c wrote byte-identical events"

install:
	install -d $(PREFIX)/include
	install -m 644 $(CPP)/include/reflex.hpp $(PREFIX)/include/

clean:
	rm -rf $(BUILD)
