#!/usr/bin/env bash
# Records the README's main run (`reflex run scenarios/bin_picking.ron`) as MCAP and reads it
# back with Foxglove's own MCAP library and JSON schemas (check_mcap.mjs): the evidence that
# Foxglove opens a Reflex recording without configuration. Also checks that the Foxglove schemas
# the recorder embeds are the pinned package's, byte for byte. Needs node and npm (the npm
# registry for `npm ci`) and a release build of reflex (built here if missing).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
cd "$here"
npm ci --no-audit --no-fund --silent
schemas="$root/crates/presentation/src/report/foxglove"
node update_schemas.mjs
if ! git -C "$root" diff --quiet -- "$schemas"; then
  git -C "$root" diff --stat -- "$schemas"
  echo "crates/presentation/src/report/foxglove differs from @foxglove/schemas as pinned in tests/foxglove/package.json" >&2
  exit 1
fi
cd "$root"
cargo build --release -p reflex --quiet
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
RUST_LOG=error target/release/reflex run scenarios/bin_picking.ron --renderer cpu --record "$out/run.mcap" >/dev/null
node "$here/check_mcap.mjs" "$out/run.mcap" --min-messages 1000
