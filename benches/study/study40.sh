#!/usr/bin/env bash
# Issue 40, item 4: the Ca ≥ 0.25 half of the study rerun with the study's numerics as the case
# files now carry them (forces × J, the one-ring curvature fit, per-step volume correction,
# β = 0.3, half grid, 32/L4): the 12 singles at Ca 0.25 and 0.35, the 9 pairs at Ca 0.35, the 4
# trains at Ca 0.25 and 0.35, and two Ca 0.15 singles (Re 1 and 50) to see whether the rest of
# the study moves. Resumable like benches/study/study32.sh: rerun the same command after an
# interruption; each case that ends leaves its compact log and marker in docs/results/study40/
# (commit them). Order: the Re 50 singles first (≈ 30 min each here), the trains last
# (≈ 40 min each). `--jobs 2` runs two cases side by side, one thread each.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${CAPSULE_VIEW:-target/release/capsule-view}
cases=()
for re in 50 37.5 25 12.5 1 0.01; do
  for ca in 0.35 0.25; do
    cases+=("cases/corner_single_ca${ca}_re${re}.toml")
  done
done
cases+=(cases/corner_single_ca0.15_re50.toml cases/corner_single_ca0.15_re1.toml)
for re in 50 25 0.01; do
  for d0 in 1 0.5 0.25; do
    cases+=("cases/corner_pair_ca0.35_re${re}_d${d0}.toml")
  done
done
for ca in 0.25 0.35; do
  for d0 in 1 0.125; do
    cases+=("cases/corner_train_ca${ca}_re50_d${d0}.toml")
  done
done
# the case files as they were when this rerun started (commit 33d0bf8: uniform grid, the
# developed start), so that one set of numerics stands behind all 27 even though the study's
# cases now use the fine window
FROZEN=recordings/study40/cases
mkdir -p "$FROZEN"
frozen=()
for c in "${cases[@]}"; do
  git show "33d0bf8:$c" > "$FROZEN/$(basename "$c")"
  frozen+=("$FROZEN/$(basename "$c")")
done
cases=("${frozen[@]}")
exec "$BIN" sweep "${cases[@]}" --mirror-z --checkpoint-every 2 --out recordings/study40 --results docs/results/study40 "$@"
