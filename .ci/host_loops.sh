#!/usr/bin/env bash
# The host loops in C, C++, C# and Rust against `reflex run`, at full resolution: each host
# runs its own robot, Reflex's controller and Reflex's virtual cameras, and must write
# `reflex run`'s events.jsonl byte for byte, with no contact. Then the C host under valgrind
# (a short, small run). Needs the release library and the release `reflex` binary.
set -euo pipefail
cd "$(dirname "$0")/.."
lib="$PWD/target/release"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

test -f "$lib/libreflex.so.0" || ln -sf libreflex.so "$lib/libreflex.so.0"
cc -std=c11 -Wall -Wextra -Wpedantic -Werror -O2 -I bindings/c/include -o "$out/host_loop_c" \
  bindings/c/examples/host_loop.c -L"$lib" -Wl,-rpath,"$lib" -lreflex -lm
make -s -C bindings/cpp LIBDIR="$lib" BUILD="$out/cpp" "$out/cpp/host_loop" >/dev/null
make -s -C bindings/csharp LIBDIR="$lib" BUILD="$out/cs" "$out/cs/HostLoop.exe" >/dev/null
cargo build --release --example host_loop -p reflex-app 2>/dev/null
rust_host="$PWD/target/release/examples/host_loop"

for scenario in bin_picking two_cameras; do
  file="scenarios/$scenario.ron"
  target/release/reflex run "$file" --renderer cpu --out "$out/run-$scenario" >/dev/null
  expected="$out/run-$scenario/events.jsonl"
  for host in c cpp cs rust; do
    case $host in
      c) cmd=("$out/host_loop_c") ;;
      cpp) cmd=("$out/cpp/host_loop") ;;
      cs) cmd=(env LD_LIBRARY_PATH="$lib" mono "$out/cs/HostLoop.exe") ;;
      rust) cmd=("$rust_host") ;;
    esac
    start=$(date +%s%N)
    "${cmd[@]}" "$file" "$out/$host-$scenario.jsonl" 2>/dev/null | tail -n 1
    end=$(date +%s%N)
    if ! cmp -s "$expected" "$out/$host-$scenario.jsonl"; then
      echo "$scenario: the $host host's events.jsonl differs from reflex run's:" >&2
      diff "$expected" "$out/$host-$scenario.jsonl" | head -5 >&2
      exit 1
    fi
    printf '%s %-4s host: events.jsonl equals reflex run'"'"'s (%s lines, %d ms)\n' \
      "$scenario" "$host" "$(wc -l < "$expected")" "$(( (end - start) / 1000000 ))"
  done
done

echo "== the C host loop under valgrind (bin_picking, 64 x 53, 1.5 s)"
valgrind --quiet --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite,indirect,possible \
  --suppressions=bindings/c/valgrind.supp "$out/host_loop_c" scenarios/bin_picking.ron "$out/vg.jsonl" \
  --size 64x53 --duration 1.5
echo "host loops: all equal reflex run's"
