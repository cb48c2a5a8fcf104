#!/usr/bin/env bash
# Issue 22, item 2: the study's checks at 32 cells per diameter (study weighting, half grid).
# Release distance: Dc = 15 and 60 at Ca 0.35, Re 50 (Dc = 30 is corner_single_ca0.35_re50 of
# benches/study32.sh); grid: 64 cells per diameter with a 10242-node membrane (its case file says
# why level 5), 2.9 GB measured, ~9600 steps of 1.3-3.0 s on 2 cores (3.5-8 h). Resumable like
# study32.sh: rerun after an interruption; each case that ends leaves its compact log and marker
# in docs/results/checks32/ (commit them). The grid check runs first at Dc = 15
# (corner_grid64_dc15: 8.0 M cells, ~7000 steps of 2.4 s measured, ~4.6 h), against
# corner_release_dc15 at 32. Neither grid case fits one working session here, and a checkpoint
# does not outlive the session's checkout: run this where recordings/ persists, or on a cluster
# (docs/results.md §5, "What the grid check needs").
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${CAPSULE_VIEW:-target/release/capsule-view}
exec "$BIN" sweep cases/corner_release_dc15_ca0.35_re50.toml cases/corner_release_dc60_ca0.35_re50.toml \
  cases/corner_grid64_dc15_ca0.35_re50.toml cases/corner_grid64_ca0.35_re50.toml \
  --mirror-z --checkpoint-every 2 --out recordings/checks32 --results docs/results/checks32 "$@"
