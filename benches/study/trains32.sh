#!/usr/bin/env bash
# Issue 22: the study's 6 trains of ten (Ca 0.15, 0.25, 0.35 × d0 1, 0.125 at Re 50) at 32 cells
# per diameter, 2562-node membranes, study weighting, half grid, like benches/study/study32.sh.
# Resumable: rerun after an interruption; results in docs/results/trains32/ (commit them).
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${CAPSULE_VIEW:-target/release/capsule-view}
cases=()
for d0 in 1 0.125; do
  for ca in 0.15 0.25 0.35; do
    cases+=("cases/corner_train_ca${ca}_re50_d${d0}.toml")
  done
done
exec "$BIN" sweep "${cases[@]}" --mirror-z --checkpoint-every 2 --out recordings/trains32 --results docs/results/trains32 "$@"
