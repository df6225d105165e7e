# Reflex C bindings: build the library, run the C/C++ tests, install for pkg-config.
#
#   make -C bindings/c test                 # C and C++ tests, static and shared library
#   make -C bindings/c valgrind             # the C tests under valgrind (no errors, no leaks)
#   make -C bindings/c install PREFIX=DIR   # DIR/lib/libreflex.{so,a}, DIR/include/reflex.h,
#                                           # DIR/lib/pkgconfig/reflex.pc
#
# LIBDIR picks the cargo output folder (default: release build of the workspace).

ROOT      := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/../..)
PROFILE   ?= release
LIBDIR    ?= $(ROOT)/target/$(PROFILE)
BUILD     ?= $(ROOT)/target/c-tests
PREFIX    ?= /usr/local
VERSION   := $(shell sed -n 's/^version = "\(.*\)"/\1/p' $(ROOT)/Cargo.toml | head -n 1)
CC        ?= gcc
CXX       ?= g++
CFLAGS    := -std=c11 -Wall -Wextra -Wpedantic -Werror -g -I$(ROOT)/bindings/c/include
CXXFLAGS  := -std=c++17 -Wall -Wextra -Wpedantic -Werror -g -I$(ROOT)/bindings/c/include
NATIVE    := -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc
CARGOFLAGS := $(if $(filter release,$(PROFILE)),--release,)

TESTS := test_engine test_threads test_controller

.PHONY: all lib test valgrind install clean

all: test

# SKIP_CARGO=1 when the library is already built (the Rust test that drives this Makefile).
lib:
ifeq ($(SKIP_CARGO),1)
	@test -f $(LIBDIR)/libreflex.a && test -f $(LIBDIR)/libreflex.so
else
	cargo build $(CARGOFLAGS) -p reflex-ffi --manifest-path $(ROOT)/Cargo.toml
endif

$(BUILD):
	mkdir -p $(BUILD)

# Each C test is linked twice: against the static and against the shared library.
$(BUILD)/%_static: tests/%.c tests/common.h include/reflex.h | $(BUILD)
	$(CC) $(CFLAGS) -pthread -o $@ $< $(LIBDIR)/libreflex.a $(NATIVE)

$(BUILD)/%_shared: tests/%.c tests/common.h include/reflex.h | $(BUILD)
	$(CC) $(CFLAGS) -pthread -o $@ $< -L$(LIBDIR) -Wl,-rpath,$(LIBDIR) -lreflex

$(BUILD)/test_cpp: tests/test_cpp.cpp include/reflex.h | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ $< -L$(LIBDIR) -Wl,-rpath,$(LIBDIR) -lreflex

BINARIES := $(foreach t,$(TESTS),$(BUILD)/$(t)_static $(BUILD)/$(t)_shared) $(BUILD)/test_cpp

test: lib $(BINARIES)
	@for t in $(BINARIES); do echo "== $$t"; REFLEX_ROOT=$(ROOT) $$t || exit 1; done

valgrind: lib $(BINARIES)
	@for t in $(foreach t,$(TESTS),$(BUILD)/$(t)_static $(BUILD)/$(t)_shared); do \
	  echo "== valgrind $$t"; \
	  REFLEX_ROOT=$(ROOT) valgrind --quiet --error-exitcode=1 --leak-check=full --suppressions=$(ROOT)/bindings/c/valgrind.supp \
	    --errors-for-leak-kinds=definite,indirect,possible $$t || exit 1; done

install: lib
	install -d $(PREFIX)/lib $(PREFIX)/include $(PREFIX)/lib/pkgconfig
	install -m 644 $(LIBDIR)/libreflex.a $(PREFIX)/lib/
	install -m 755 $(LIBDIR)/libreflex.so $(PREFIX)/lib/
	install -m 644 include/reflex.h $(PREFIX)/include/
	sed -e 's|@PREFIX@|$(PREFIX)|' -e 's|@VERSION@|$(VERSION)|' reflex.pc.in > $(PREFIX)/lib/pkgconfig/reflex.pc

clean:
	rm -rf $(BUILD)
