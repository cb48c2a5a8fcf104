#!/usr/bin/env bash
# Issue 40, item 2: the bias budget in the periodic duct. One numerical choice at a time, around
# the study's numerics at 32/L4 (half grid, forces × J, one-ring curvature fit, per-step volume
# correction, β = 0.3, the CFL step), for capsule/0 of cases/duct_capsule_ca{CA}_re{RE}.toml.
#
#   benches/bias/bias_budget.sh GROUP...        # groups below, run in the order given
#
# Each run is `capsule-view run` with `--set` overrides, one thread (RAYON_NUM_THREADS=1 unless
# set), into recordings/bias/<tag>.{mcap,rrd,log} (OUT=DIR elsewhere); a run whose .mcap and
# .done exist is skipped, so the script resumes after an interruption, and a run that another
# instance has under way (its .lock folder; delete a stale one) is skipped, so two instances may
# run different groups side by side. A run that stops on a
# numerical limit (a fold) is an outcome: its .done says so. Tables: benches/bias/bias_table.py.
#
# Groups:
#   beta     β ∈ {0, 0.03, 0.1, 0.3, 1} at Ca {0.35, 0.25} × Re {50, 1}, to t = 30
#   volume   the volume correction off (β = 0.3), the same four points, to t = 30
#   dt       CFL/4 (cfl and spectral_cfl ÷ 4) at Ca 0.35, Re {50, 1}, to t = 30
#   dtstudy  the study's Δt = 5e-4 at Ca 0.35, Re 50, β = 0 and 0.3, to t = 8 (the plain mesh holds)
#   grid     48 and 64 cells per diameter at level 4, Ca 0.35, Re 50, β = 0.3, to t = 30
#   mesh     level 5 at 48 cells per diameter (node spacing / Δ 0.9, against 1.2 at 32/L4), Ca 0.35,
#            Re 50, β = 0.3 to t = 30 and β = 0 to t = 8 (the healthy window); Δt 4.4e-3 (spectral)
#   mesh64   the same at 64 cells per diameter (node spacing / Δ as at 32/L4; ≈ 100 min a run here)
#   long     β = 0.3 at Ca 0.35, Re {50, 1}, to t = 60 (the mesh held that long)
#   tworing  the two-ring fit (the old study cases) at Ca 0.35, Re {50, 1}, β = 0.3, to t = 30
#   mesh_b   β = 0.03 at 48/L5 to t = 30 (β's neutrality past the plain mesh's short healthy window
#            there), and the two-ring fit at 48/L5 to t = 30
#   angle    the mesh's health with the unstretched smallest angle (a series newer than the runs
#            above): β = 0.3 to t = 60 and β = 0 to t = 30 (or its stop), Ca 0.35, Re {50, 1}
set -uo pipefail
cd "$(dirname "$0")/../.."
bin=${CAPSULE_VIEW:-target/release/capsule-view}
out=${OUT:-recordings/bias}
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}
mkdir -p "$out"

# [CPD=N LEVEL=L] run TAG CA RE T_END [--set K=V | other overrides]...  (later --set wins)
run() {
  local tag=$1 ca=$2 re=$3 tend=$4 cpd=${CPD:-32} level=${LEVEL:-4}
  shift 4
  local log=$out/$tag
  if [ -e "$log.mcap" ] && [ -e "$log.done" ]; then
    return
  fi
  # another instance of this script runs it (two groups side by side on two cores)
  if ! mkdir "$log.lock" 2>/dev/null; then
    echo "$tag: running elsewhere ($log.lock), skipped"
    return
  fi
  local start
  start=$(date +%s)
  "$bin" run "cases/duct_capsule_ca${ca}_re${re}.toml" --mirror-z --force-area current \
    --cells-per-diameter "$cpd" --mesh-level "$level" \
    --set numerics.volume_correction=true --set capsule.bending_stencil=one-ring \
    --set numerics.mesh_mobility=0.3 \
    --t-end "$tend" --mesh-interval 1 --slice-interval 0 --scalars-every 5 \
    "$@" --save "$log.rrd" --mcap "$log.mcap" --force --plain > "$log.log" 2>&1
  local rc=$?
  local wall=$(( $(date +%s) - start ))
  local why
  why=$(grep -E 'unstable|stopped|error' "$log.log" | head -1)
  echo "exit $rc, $wall s, threads $RAYON_NUM_THREADS, $(date -u +%FT%TZ); ${why:-t_end}" > "$log.done"
  echo "$tag: exit $rc, $wall s; ${why:-t_end}"
  rmdir "$log.lock"
}

for group in "$@"; do
  case $group in
    beta)
      for point in "0.35 50" "0.35 1" "0.25 50" "0.25 1"; do
        set -- $point
        for b in 0.3 0 0.03 0.1 1; do
          run "duct_ca$1_re$2_b$b" "$1" "$2" 30 --set "numerics.mesh_mobility=$b"
        done
      done
      ;;
    volume)
      for point in "0.35 50" "0.35 1" "0.25 50" "0.25 1"; do
        set -- $point
        run "duct_ca$1_re$2_b0.3_novc" "$1" "$2" 30 --set numerics.volume_correction=false
      done
      ;;
    dt)
      for re in 50 1; do
        run "duct_ca0.35_re${re}_b0.3_cfl4" 0.35 "$re" 30 --set numerics.cfl=0.1 --set numerics.spectral_cfl=0.125
      done
      ;;
    dtstudy)
      for b in 0.3 0; do
        run "duct_ca0.35_re50_b${b}_dt5e-4" 0.35 50 8 --set "numerics.mesh_mobility=$b" --set numerics.dt_max=5e-4
      done
      ;;
    grid)
      for cpd in 48 64; do
        CPD=$cpd run "duct_ca0.35_re50_b0.3_g${cpd}" 0.35 50 30
      done
      ;;
    mesh)
      CPD=48 LEVEL=5 run duct_ca0.35_re50_b0.3_g48L5 0.35 50 30
      # the plain mesh over its healthy window only (β's neutrality at this resolution)
      CPD=48 LEVEL=5 run duct_ca0.35_re50_b0_g48L5_t8 0.35 50 8 --set numerics.mesh_mobility=0
      ;;
    mesh_b)
      CPD=48 LEVEL=5 run duct_ca0.35_re50_b0.03_g48L5 0.35 50 30 --set numerics.mesh_mobility=0.03
      CPD=48 LEVEL=5 run duct_ca0.35_re50_b0.3_g48L5_tworing 0.35 50 30 --set capsule.bending_stencil=two-ring
      ;;
    mesh64)
      for b in 0.3 0; do
        CPD=64 LEVEL=5 run "duct_ca0.35_re50_b${b}_g64L5" 0.35 50 30 --set "numerics.mesh_mobility=$b"
      done
      ;;
    long)
      for re in 50 1; do
        run "duct_ca0.35_re${re}_b0.3_t60" 0.35 "$re" 60
      done
      ;;
    tworing)
      for re in 50 1; do
        run "duct_ca0.35_re${re}_b0.3_tworing" 0.35 "$re" 30 --set capsule.bending_stencil=two-ring
      done
      ;;
    angle)
      for re in 50 1; do
        run "duct_ca0.35_re${re}_b0.3_t60_angle" 0.35 "$re" 60
        run "duct_ca0.35_re${re}_b0_angle" 0.35 "$re" 30 --set numerics.mesh_mobility=0
      done
      ;;
    *)
      echo "unknown group $group (beta, volume, dt, dtstudy, grid, mesh, mesh_b, mesh64, long, tworing, angle)"
      exit 2
      ;;
  esac
done
