#!/usr/bin/env bash
# Issue 22: the study's 24 single cases at 32 cells per diameter, 2562-node membranes, study
# weighting (the case files), half grid. Resumable: rerun the same command after an
# interruption; each case that ends leaves its compact log and marker in docs/results/study32/
# (commit them). Order: the cheap Re 50 cases first, Re 0.01 last.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${CAPSULE_VIEW:-target/release/capsule-view}
exec "$BIN" sweep cases/corner_single_ca0.075_re50.toml cases/corner_single_ca0.15_re50.toml cases/corner_single_ca0.25_re50.toml cases/corner_single_ca0.35_re50.toml cases/corner_single_ca0.075_re37.5.toml cases/corner_single_ca0.15_re37.5.toml cases/corner_single_ca0.25_re37.5.toml cases/corner_single_ca0.35_re37.5.toml cases/corner_single_ca0.075_re25.toml cases/corner_single_ca0.15_re25.toml cases/corner_single_ca0.25_re25.toml cases/corner_single_ca0.35_re25.toml cases/corner_single_ca0.075_re12.5.toml cases/corner_single_ca0.15_re12.5.toml cases/corner_single_ca0.25_re12.5.toml cases/corner_single_ca0.35_re12.5.toml cases/corner_single_ca0.075_re1.toml cases/corner_single_ca0.15_re1.toml cases/corner_single_ca0.25_re1.toml cases/corner_single_ca0.35_re1.toml cases/corner_single_ca0.075_re0.01.toml cases/corner_single_ca0.15_re0.01.toml cases/corner_single_ca0.25_re0.01.toml cases/corner_single_ca0.35_re0.01.toml \
  --mirror-z --checkpoint-every 2 --out recordings/study32 --results docs/results/study32 "$@"
