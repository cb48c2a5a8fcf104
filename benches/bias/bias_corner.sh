#!/usr/bin/env bash
# Issue 40, item 2: the bias budget of the corner passage. One numerical choice at a time around
# the study's numerics as the study cases carry them (forces × J, one-ring fit, per-step volume
# correction, β = 0.3, the CFL step, 32/L4, --mirror-z), for the single capsule at Ca 0.35:
#
#   benches/bias/bias_corner.sh TAG...
#
# Tags (each one `capsule-view sweep` of one case, one thread unless RAYON_NUM_THREADS is set):
#   b0.3     the study's numerics (the baseline again, with every series of this build)
#   b1       β = 1                     b0.1   β = 0.1
#   novc     the volume correction off
#   cfl4     CFL/4 (cfl 0.1, spectral_cfl 0.125; ≈ 4× the steps)
#   re1      the baseline at Re 1 (Ca 0.35)
#   re1_b1   β = 1 at Re 1             re1_novc  the volume correction off at Re 1
# Each leaves its compact log and marker in docs/results/bias/corner_<tag>/ (commit them) and its
# recording and checkpoints in recordings/bias_corner/<tag>/; rerunning a tag resumes it from its
# checkpoint or skips it when done (the sweep's own bookkeeping).
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${CAPSULE_VIEW:-target/release/capsule-view}
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}
for tag in "$@"; do
  re=50
  case $tag in
    re1*) re=1 ;;
  esac
  case $tag in
    b0.3 | re1) sets=() ;;
    b1 | re1_b1) sets=(--set numerics.mesh_mobility=1) ;;
    b0.1) sets=(--set numerics.mesh_mobility=0.1) ;;
    novc | re1_novc) sets=(--set numerics.volume_correction=false) ;;
    cfl4) sets=(--set numerics.cfl=0.1 --set numerics.spectral_cfl=0.125) ;;
    *)
      echo "unknown tag $tag (b0.3, b1, b0.1, novc, cfl4, re1, re1_b1, re1_novc)"
      exit 2
      ;;
  esac
  "$bin" sweep "cases/corner_single_ca0.35_re${re}.toml" --mirror-z --checkpoint-every 2 \
    --out "recordings/bias_corner/$tag" --results "docs/results/bias/corner_$tag" "${sets[@]}"
done
