# Reflex C bindings: build the library, run the C/C++ tests, install for pkg-config and CMake.
#
#   make -C bindings/c test                 # C and C++ tests, static and shared library
#   make -C bindings/c valgrind             # the C tests under valgrind (no errors, no leaks)
#   make -C bindings/c install PREFIX=DIR   # DIR/lib/libreflex.so.X.Y.Z (+ .so.X, .so links),
#                                           # DIR/lib/libreflex.a, DIR/include/reflex.h,
#                                           # DIR/lib/pkgconfig/reflex.pc,
#                                           # DIR/lib/cmake/reflex/reflex{Config,ConfigVersion}.cmake
#   make -C bindings/c uninstall PREFIX=DIR # removes exactly those files
#   make -C bindings/c cmake-test PREFIX=DIR  # builds and runs examples/host.c through
#                                           # find_package(reflex) against that install
#
# Install variables: DESTDIR (staging root, prepended to every installed path but never written
# into the files), PREFIX (default /usr/local), INSTALL_LIBDIR (relative to PREFIX, default lib;
# lib/x86_64-linux-gnu for Debian multiarch), NOSTRIP=1 (install the libraries as cargo built
# them). By default the installed .so is stripped with --strip-unneeded, and the installed .a
# with --strip-debug and without the LLVM bitcode that rustc embeds for its own LTO (no C or
# C++ linker reads it); the libraries in target/ are never touched.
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
DESTDIR   ?=
INSTALL_LIBDIR ?= lib
VERSION   := $(shell sed -n 's/^version = "\(.*\)"/\1/p' $(ROOT)/Cargo.toml | head -n 1)
MAJOR     := $(firstword $(subst ., ,$(VERSION)))
CARGO     ?= cargo
CC        ?= gcc
CXX       ?= g++
CMAKE     ?= cmake
INSTALL   ?= install
STRIP     ?= strip
READELF   ?= readelf
NM        ?= nm
CFLAGS    := -std=c11 -Wall -Wextra -Wpedantic -Werror -g -I$(ROOT)/bindings/c/include
CXXFLAGS  := -std=c++17 -Wall -Wextra -Wpedantic -Werror -g -I$(ROOT)/bindings/c/include
# What the static library needs besides itself (rustc --print native-static-libs).
NATIVE    := -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc
CARGOFLAGS := $(if $(filter release,$(PROFILE)),--release,)
MANIFEST  := --manifest-path $(ROOT)/Cargo.toml

ifneq ($(filter /%,$(INSTALL_LIBDIR)),)
$(error INSTALL_LIBDIR is relative to PREFIX (lib, lib/x86_64-linux-gnu), not $(INSTALL_LIBDIR))
endif
empty :=
space := $(empty) $(empty)
libdir     := $(PREFIX)/$(INSTALL_LIBDIR)
includedir := $(PREFIX)/include
DEST_LIB   := $(DESTDIR)$(libdir)
DEST_INC   := $(DESTDIR)$(includedir)
DEST_PC    := $(DEST_LIB)/pkgconfig
DEST_CMAKE := $(DEST_LIB)/cmake/reflex
# From the lib folder up to PREFIX ("..", or "../.." for lib/x86_64-linux-gnu): the CMake
# package finds the prefix from its own location, so it also works from a DESTDIR tree.
LIBDIR_UP  := $(subst $(space),/,$(foreach d,$(subst /, ,$(INSTALL_LIBDIR)),..))
SUBST      := -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@INSTALL_LIBDIR@|$(INSTALL_LIBDIR)|g' \
              -e 's|@LIBDIR_UP@|$(LIBDIR_UP)|g' -e 's|@VERSION@|$(VERSION)|g' \
              -e 's|@MAJOR@|$(MAJOR)|g' -e 's|@NATIVE@|$(NATIVE)|g' \
              -e 's|@NATIVE_CMAKE@|$(subst $(space),;,$(patsubst -l%,%,$(NATIVE)))|g'
# Every file install writes (uninstall removes these, then the reflex CMake folder).
INSTALLED  := $(DEST_LIB)/libreflex.so.$(VERSION) $(DEST_LIB)/libreflex.so.$(MAJOR) \
              $(DEST_LIB)/libreflex.so $(DEST_LIB)/libreflex.a $(DEST_INC)/reflex.h \
              $(DEST_PC)/reflex.pc $(DEST_CMAKE)/reflexConfig.cmake \
              $(DEST_CMAKE)/reflexConfigVersion.cmake

TESTS := test_engine test_threads test_controller

.PHONY: all lib testlib test valgrind install uninstall cmake-test clean FORCE

all: test

# The production library in $(LIBDIR). SKIP_CARGO=1 when it is already built (the Rust tests
# that drive this Makefile). The libreflex.so.$(MAJOR) link beside it (cargo makes none) lets
# programs linked against $(LIBDIR) load it by its SONAME.
lib:
ifeq ($(SKIP_CARGO),1)
	@test -f $(LIBDIR)/libreflex.a && test -f $(LIBDIR)/libreflex.so
else
	$(CARGO) build $(CARGOFLAGS) -p reflex-ffi $(MANIFEST)
endif
	@ln -sfn libreflex.so $(LIBDIR)/libreflex.so.$(MAJOR)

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
	ln -sf libreflex.so $(TESTLIB)/libreflex.so.$(MAJOR); \
	if [ -n "$$changed" ] || [ ! -f $@ ]; then touch $@; fi
	$(CARGO) build $(CARGOFLAGS) -p reflex-ffi $(MANIFEST)
	@ln -sfn libreflex.so $(LIBDIR)/libreflex.so.$(MAJOR)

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

# Installs the production library only: its SONAME must be libreflex.so.$(MAJOR)
# (crates/bridge-ffi/build.rs) and it must lack the test-only symbols.
install: lib
	@soname=$$($(READELF) -d $(LIBDIR)/libreflex.so | sed -n 's/.*Library soname: \[\(.*\)\].*/\1/p'); \
	if [ "$$soname" != libreflex.so.$(MAJOR) ]; then \
	  echo "$(LIBDIR)/libreflex.so has SONAME '$$soname', expected libreflex.so.$(MAJOR)" >&2; exit 1; fi
	@if $(NM) -D $(LIBDIR)/libreflex.so | grep -q _debug_panic; then \
	  echo "$(LIBDIR)/libreflex.so was built with the testing feature: rebuild it without" >&2; exit 1; fi
	$(INSTALL) -d $(DEST_LIB) $(DEST_INC) $(DEST_PC) $(DEST_CMAKE)
	$(INSTALL) -m 755 $(LIBDIR)/libreflex.so $(DEST_LIB)/libreflex.so.$(VERSION)
	$(INSTALL) -m 644 $(LIBDIR)/libreflex.a $(DEST_LIB)/libreflex.a
ifneq ($(NOSTRIP),1)
	$(STRIP) --strip-unneeded $(DEST_LIB)/libreflex.so.$(VERSION)
	$(STRIP) --strip-debug --enable-deterministic-archives -R .llvmbc -R .llvmcmd $(DEST_LIB)/libreflex.a
endif
	ln -sf libreflex.so.$(VERSION) $(DEST_LIB)/libreflex.so.$(MAJOR)
	ln -sf libreflex.so.$(MAJOR) $(DEST_LIB)/libreflex.so
	$(INSTALL) -m 644 include/reflex.h $(DEST_INC)/reflex.h
	sed $(SUBST) reflex.pc.in > $(DEST_PC)/reflex.pc && chmod 644 $(DEST_PC)/reflex.pc
	sed $(SUBST) cmake/reflexConfig.cmake.in > $(DEST_CMAKE)/reflexConfig.cmake && chmod 644 $(DEST_CMAKE)/reflexConfig.cmake
	sed $(SUBST) cmake/reflexConfigVersion.cmake.in > $(DEST_CMAKE)/reflexConfigVersion.cmake && chmod 644 $(DEST_CMAKE)/reflexConfigVersion.cmake

# Same PREFIX, DESTDIR and INSTALL_LIBDIR as the install. Leaves the shared folders (lib,
# include, pkgconfig, cmake) in place, empty or not.
uninstall:
	rm -f $(INSTALLED)
	if [ -d $(DEST_CMAKE) ]; then rmdir --ignore-fail-on-non-empty $(DEST_CMAKE); fi

# Builds examples/host.c with CMake, find_package(reflex) from $(DESTDIR)$(PREFIX), against
# reflex::reflex (shared; CMake's build RPATH points at the installed lib folder) and
# reflex::reflex_static, and runs both self-tests.
CMAKE_BUILD := $(BUILD)/cmake
cmake-test: | $(BUILD)
	@test -f $(DEST_CMAKE)/reflexConfig.cmake || { \
	  echo "no reflex CMake package in $(DEST_CMAKE): make install PREFIX=$(PREFIX) first" >&2; exit 1; }
	rm -rf $(CMAKE_BUILD)
	$(CMAKE) -S examples/cmake -B $(CMAKE_BUILD) -DCMAKE_PREFIX_PATH=$(DESTDIR)$(PREFIX) \
	  -DCMAKE_BUILD_TYPE=Release "-DCMAKE_C_FLAGS=-Wall -Wextra -Wpedantic -Werror"
	$(CMAKE) --build $(CMAKE_BUILD)
	cd $(ROOT) && $(CMAKE_BUILD)/host --self-test assets/robots/reflex_arm6.urdf scenarios/quiet_cell.ron
	cd $(ROOT) && $(CMAKE_BUILD)/host_static --self-test assets/robots/reflex_arm6.urdf scenarios/quiet_cell.ron

clean:
	rm -rf $(BUILD)
