#!/usr/bin/env bash
# Issue 22, item 2: the study's checks at 32 cells per diameter (study weighting, half grid).
# Release distance: Dc = 15 and 60 at Ca 0.35, Re 50 (Dc = 30 is corner_single_ca0.35_re50 of
# benches/study/study32.sh); grid: 64 cells per diameter with a 10242-node membrane (its case file says
# why level 5), 2.9 GB measured, ~9600 steps of 1.3-3.0 s on 2 cores (3.5-8 h). Resumable like
# study32.sh: rerun after an interruption; each case that ends leaves its compact log and marker
# in docs/results/checks32/ (commit them). The grid check runs first at Dc = 15
# (corner_grid64_dc15: 8.0 M cells; to t0 + 10, the end of the comparison window, 5255 steps of
# 1.42 s measured alone, 2.1 h: `run ... --t-end 20.8`, docs/results.md §5), against
# corner_release_dc15 at 32. The sweep runs it on to the outlet (~7000 steps); the Dc = 30 grid
# case needs 3.5-8 h. A checkpoint does not always outlive the session's checkout: run the long
# ones where recordings/ persists, or on a cluster (docs/results.md §5, "What the study's Dc = 30
# grid case needs").
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${CAPSULE_VIEW:-target/release/capsule-view}
exec "$BIN" sweep cases/corner_release_dc15_ca0.35_re50.toml cases/corner_release_dc60_ca0.35_re50.toml \
  cases/corner_grid64_dc15_ca0.35_re50.toml cases/corner_grid64_ca0.35_re50.toml \
  --mirror-z --checkpoint-every 2 --out recordings/checks32 --results docs/results/checks32 "$@"
