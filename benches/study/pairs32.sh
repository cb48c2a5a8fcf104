#!/usr/bin/env bash
# Issue 22: the study's 18 pairs (Ca 0.15, 0.35 × Re 50, 25, 0.01 × d0 1, 0.5, 0.25) at 32 cells
# per diameter, 2562-node membranes, study weighting, half grid, like benches/study/study32.sh (whose
# single capsules at the same Re and Ca give the pairs' Veq normalisation in `report`).
# Resumable: rerun after an interruption; results in docs/results/pairs32/ (commit them).
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${CAPSULE_VIEW:-target/release/capsule-view}
cases=()
for re in 50 25 0.01; do
  for ca in 0.15 0.35; do
    for d0 in 1 0.5 0.25; do
      cases+=("cases/corner_pair_ca${ca}_re${re}_d${d0}.toml")
    done
  done
done
exec "$BIN" sweep "${cases[@]}" --mirror-z --checkpoint-every 2 --out recordings/pairs32 --results docs/results/pairs32 "$@"
