#!/usr/bin/env bash
# What a distribution would package: `make install DESTDIR=STAGE PREFIX=/usr` into a staging
# tree, then checks the tree (exact file list, versioned links, SONAME, no RPATH, stripped
# libraries without test-only symbols, pkg-config and CMake files that name neither the stage
# nor an rpath), then `make uninstall` with the same variables and checks that no file or link
# is left (the shared folders lib, include, pkgconfig, cmake stay, as with automake).
#
#   bindings/c/tests/check_install.sh [PROFILE]    # default release; builds the library first
set -euo pipefail
cdir=$(cd "$(dirname "$0")/.." && pwd)
profile=${1:-release}
version=$(sed -n 's/^version = "\(.*\)"/\1/p' "$cdir/../../Cargo.toml" | head -n 1)
major=${version%%.*}
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
lib=$stage/usr/lib

fail() {
  echo "check_install: $*" >&2
  exit 1
}

make -s -C "$cdir" install PROFILE="$profile" DESTDIR="$stage" PREFIX=/usr >/dev/null

expected="usr/include/reflex.h
usr/lib/cmake/reflex/reflexConfig.cmake
usr/lib/cmake/reflex/reflexConfigVersion.cmake
usr/lib/libreflex.a
usr/lib/libreflex.so
usr/lib/libreflex.so.$major
usr/lib/libreflex.so.$version
usr/lib/pkgconfig/reflex.pc"
installed=$(cd "$stage" && find . ! -type d | sed 's|^\./||' | LC_ALL=C sort)
[ "$installed" = "$expected" ] || fail "installed files differ:
$(diff <(echo "$expected") <(echo "$installed") || true)"

so=$lib/libreflex.so.$version
[ -f "$so" ] && [ ! -L "$so" ] || fail "$so is not a plain file"
[ "$(readlink "$lib/libreflex.so.$major")" = "libreflex.so.$version" ] || fail "bad libreflex.so.$major link"
[ "$(readlink "$lib/libreflex.so")" = "libreflex.so.$major" ] || fail "bad libreflex.so link"

dynamic=$(readelf -d "$so")
grep -q "Library soname: \[libreflex.so.$major\]" <<<"$dynamic" || fail "SONAME is not libreflex.so.$major"
if grep -qE 'RPATH|RUNPATH' <<<"$dynamic"; then fail "$so carries an RPATH"; fi

so_sections=$(readelf -S --wide "$so")
if grep -qE '\.debug_|\.symtab' <<<"$so_sections"; then fail "$so is not stripped"; fi
a_sections=$(readelf -S --wide "$lib/libreflex.a")
if grep -qE '\.debug_|\.llvmbc' <<<"$a_sections"; then fail "libreflex.a keeps debug info or bitcode"; fi

so_symbols=$(nm -D --defined-only "$so")
a_symbols=$(nm --defined-only "$lib/libreflex.a" 2>/dev/null)
for symbols in "$so_symbols" "$a_symbols"; do
  if grep -q _debug_panic <<<"$symbols"; then fail "a test-only symbol was installed"; fi
  grep -q ' T reflex_engine_new$' <<<"$symbols" || fail "reflex_engine_new is not exported"
done

cmp -s "$cdir/include/reflex.h" "$stage/usr/include/reflex.h" || fail "installed reflex.h differs"
pc=$lib/pkgconfig/reflex.pc
grep -qx 'prefix=/usr' "$pc" || fail "reflex.pc: prefix is not /usr"
grep -qx 'Libs: -L${libdir} -lreflex' "$pc" || fail "reflex.pc: Libs is not '-L\${libdir} -lreflex'"
grep -q '^Libs.private: .*-lpthread' "$pc" || fail "reflex.pc: Libs.private lacks the native libraries"
if grep -rq -e rpath -e "$stage" "$pc" "$lib/cmake/reflex"; then
  fail "reflex.pc or the CMake package names an rpath or the staging folder"
fi

built=${CARGO_TARGET_DIR:-$cdir/../../target}/$profile
echo "check_install: installed libreflex.so.$version $(stat -c %s "$so") bytes," \
  "libreflex.a $(stat -c %s "$lib/libreflex.a") bytes (as built: $(stat -c %s "$built/libreflex.so")" \
  "and $(stat -c %s "$built/libreflex.a") bytes)"

make -s -C "$cdir" uninstall DESTDIR="$stage" PREFIX=/usr >/dev/null
left=$(find "$stage" ! -type d)
[ -z "$left" ] || fail "uninstall left:
$left"
echo "check_install: install and uninstall passed"
