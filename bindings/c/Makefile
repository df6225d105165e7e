# Reflex C bindings: build the library, run the C/C++ tests, install for pkg-config.
#
#   make -C bindings/c test                 # C and C++ tests, static and shared library
#   make -C bindings/c valgrind             # the C tests under valgrind (no errors, no leaks)
#   make -C bindings/c install PREFIX=DIR   # DIR/lib/libreflex.{so,a}, DIR/include/reflex.h,
#                                           # DIR/lib/pkgconfig/reflex.pc
#
# LIBDIR picks the cargo output folder (default: the release build in $CARGO_TARGET_DIR or the
# workspace's target folder).

ROOT      := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/../..)
PROFILE   ?= release
TARGET    ?= $(or $(CARGO_TARGET_DIR),$(ROOT)/target)
LIBDIR    ?= $(TARGET)/$(PROFILE)
BUILD     ?= $(TARGET)/c-tests
# The C tests link a library built with reflex-ffi's `testing` feature (test-only symbols,
# tests/test_hooks.h), kept here so that it never replaces the production one in $(LIBDIR).
TESTLIB   ?= $(BUILD)/lib
PREFIX    ?= /usr/local
VERSION   := $(shell sed -n 's/^version = "\(.*\)"/\1/p' $(ROOT)/Cargo.toml | head -n 1)
CARGO     ?= cargo
NM        ?= nm
CC        ?= gcc
CXX       ?= g++
CFLAGS    := -std=c11 -Wall -Wextra -Wpedantic -Werror -g -I$(ROOT)/bindings/c/include
CXXFLAGS  := -std=c++17 -Wall -Wextra -Wpedantic -Werror -g -I$(ROOT)/bindings/c/include
NATIVE    := -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc
CARGOFLAGS := $(if $(filter release,$(PROFILE)),--release,)
MANIFEST  := --manifest-path $(ROOT)/Cargo.toml

TESTS := test_engine test_threads test_controller

.PHONY: all lib testlib test valgrind install clean FORCE

all: test

# The production library in $(LIBDIR). SKIP_CARGO=1 when it is already built (the Rust tests
# that drive this Makefile).
lib:
ifeq ($(SKIP_CARGO),1)
	@test -f $(LIBDIR)/libreflex.a && test -f $(LIBDIR)/libreflex.so
else
	$(CARGO) build $(CARGOFLAGS) -p reflex-ffi $(MANIFEST)
endif

$(BUILD):
	mkdir -p $(BUILD)

# The testing library: build it, copy it to $(TESTLIB) (only when it changed, so the tests are
# relinked only then), and build the production library again. Only reflex-ffi recompiles
# each way (a few seconds); its dependencies are the same for both.
$(TESTLIB)/stamp: FORCE | $(BUILD)
	$(CARGO) build $(CARGOFLAGS) -p reflex-ffi --features testing $(MANIFEST)
	@mkdir -p $(TESTLIB); changed=; \
	for f in libreflex.a libreflex.so; do \
	  cmp -s $(LIBDIR)/$$f $(TESTLIB)/$$f || { cp $(LIBDIR)/$$f $(TESTLIB)/$$f && changed=1; } || exit 1; \
	done; \
	if [ -n "$$changed" ] || [ ! -f $@ ]; then touch $@; fi
	$(CARGO) build $(CARGOFLAGS) -p reflex-ffi $(MANIFEST)

# The testing library alone (the C# binding's tests use it too: LIBDIR=$(TESTLIB) there).
testlib: $(TESTLIB)/stamp

HEADERS := tests/common.h tests/test_hooks.h include/reflex.h
# The shared tests must load the testing copy even where LD_LIBRARY_PATH names a folder with
# the production library (`cargo test` puts target/<profile> there): DT_RPATH, which the
# loader searches before LD_LIBRARY_PATH, rather than DT_RUNPATH, which it searches after.
TEST_RPATH := -Wl,--disable-new-dtags,-rpath,$(TESTLIB)

# Each C test is linked twice: against the static and against the shared library.
$(BUILD)/%_static: tests/%.c $(HEADERS) $(TESTLIB)/stamp | $(BUILD)
	$(CC) $(CFLAGS) -pthread -o $@ $< $(TESTLIB)/libreflex.a $(NATIVE)

$(BUILD)/%_shared: tests/%.c $(HEADERS) $(TESTLIB)/stamp | $(BUILD)
	$(CC) $(CFLAGS) -pthread -o $@ $< -L$(TESTLIB) $(TEST_RPATH) -lreflex

$(BUILD)/test_cpp: tests/test_cpp.cpp include/reflex.h $(TESTLIB)/stamp | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ $< -L$(TESTLIB) $(TEST_RPATH) -lreflex

BINARIES := $(foreach t,$(TESTS),$(BUILD)/$(t)_static $(BUILD)/$(t)_shared) $(BUILD)/test_cpp

test: $(BINARIES)
	@for t in $(BINARIES); do echo "== $$t"; REFLEX_ROOT=$(ROOT) $$t || exit 1; done

valgrind: $(BINARIES)
	@for t in $(foreach t,$(TESTS),$(BUILD)/$(t)_static $(BUILD)/$(t)_shared); do \
	  echo "== valgrind $$t"; \
	  REFLEX_ROOT=$(ROOT) valgrind --quiet --error-exitcode=1 --leak-check=full --suppressions=$(ROOT)/bindings/c/valgrind.supp \
	    --errors-for-leak-kinds=definite,indirect,possible $$t || exit 1; done

# Installs the production library only: it must lack the test-only symbols.
install: lib
	@if $(NM) -D $(LIBDIR)/libreflex.so | grep -q reflex_engine_debug_panic; then \
	  echo "$(LIBDIR)/libreflex.so was built with the testing feature: rebuild it without" >&2; exit 1; fi
	install -d $(PREFIX)/lib $(PREFIX)/include $(PREFIX)/lib/pkgconfig
	install -m 644 $(LIBDIR)/libreflex.a $(PREFIX)/lib/
	install -m 755 $(LIBDIR)/libreflex.so $(PREFIX)/lib/
	install -m 644 include/reflex.h $(PREFIX)/include/
	sed -e 's|@PREFIX@|$(PREFIX)|' -e 's|@VERSION@|$(VERSION)|' reflex.pc.in > $(PREFIX)/lib/pkgconfig/reflex.pc

clean:
	rm -rf $(BUILD)
