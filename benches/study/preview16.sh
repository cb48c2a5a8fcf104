#!/usr/bin/env bash
# Issue 22, item 4: the 24 single cases of benches/study/study32.sh at the default preview resolution
# (16 cells per diameter, 642-node membranes), everything else as there, so that
# `report` over both folders compares each case's metrics between the two resolutions
# (comparison.md). Results in docs/results/preview16/ (commit them).
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${CAPSULE_VIEW:-target/release/capsule-view}
cases=()
for re in 50 37.5 25 12.5 1 0.01; do
  for ca in 0.075 0.15 0.25 0.35; do
    cases+=("cases/corner_single_ca${ca}_re${re}.toml")
  done
done
exec "$BIN" sweep "${cases[@]}" --cells-per-diameter 16 --mesh-level 3 \
  --mirror-z --checkpoint-every 5 --out recordings/preview16 --results docs/results/preview16 "$@"
