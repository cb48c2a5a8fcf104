#!/usr/bin/env bash
# Straight-duct steady states under both force weightings (docs/validation.md §10).
#
#   benches/validation/duct_steady.sh CPD LEVEL T_END "CA..." "RE..." "FORCE_AREA..." [VARIANT]
#
# runs cases/duct_capsule_ca{CA}_re{RE}.toml on the half grid (--mirror-z; the capsule is
# centred on z = 0) at CPD cells per diameter and membrane level LEVEL to T_END, one run after
# another, into recordings/steady/, skipping runs whose .mcap exists; then prints the table of
# `capsule-view steady` and writes it as CSV. VARIANT (a copy of each case file under
# recordings/steady/cases/; OUT=DIR writes elsewhere):
#   nobend  capsule.bending = 0 (the boundary-integral literature's membrane)
#   study   the study's own numerics: one-ring curvature stencil, per-step volume correction,
#           Δt ≤ DT_MAX (default 1e-3)
# Example: benches/validation/duct_steady.sh 16 4 30 "0.075 0.15 0.25 0.35" "1 50" "reference current"
set -uo pipefail
cd "$(dirname "$0")/../.."
cpd=$1 level=$2 tend=$3 cas=$4 res=$5 areas=$6 bend=${7:-}
bin=${CAPSULE_VIEW:-target/release/capsule-view}
out=${OUT:-recordings/steady}
mkdir -p "$out/cases"
logs=()
for area in $areas; do
  for re in $res; do
    for ca in $cas; do
      case_file=cases/duct_capsule_ca${ca}_re${re}.toml
      tag=duct_ca${ca}_re${re}_${cpd}L${level}_${area}
      if [ "$bend" = nobend ]; then
        tag=${tag}_nobend
        sed -e 's/^bending = .*/bending = 0.0/' -e 's/^kappa0 = .*/kappa0 = 0.0/' \
          -e "s/^name = \"\(.*\)\"/name = \"\1_nobend\"/" "$case_file" > "$out/cases/$tag.toml"
        case_file=$out/cases/$tag.toml
      elif [ "$bend" = study ]; then
        tag=${tag}_study
        sed -e "s/^cells_per_diameter = .*/&\nvolume_correction = true\ndt_max = ${DT_MAX:-1e-3}/" \
          -e 's/^mesh_level = .*/&\nbending_stencil = "one-ring"/' \
          -e "s/^name = \"\(.*\)\"/name = \"\1_study\"/" "$case_file" > "$out/cases/$tag.toml"
        case_file=$out/cases/$tag.toml
      elif [ -n "$bend" ]; then
        echo "unknown variant $bend (nobend, study)"; exit 2
      fi
      logs+=("$out/$tag.mcap")
      [ -e "$out/$tag.mcap" ] && continue
      start=$(date +%s)
      "$bin" run "$case_file" --cells-per-diameter "$cpd" --mesh-level "$level" --mirror-z \
        --force-area "$area" --t-end "$tend" --mesh-interval 0.5 --slice-interval 2 \
        --save "$out/$tag.rrd" --mcap "$out/$tag.mcap" --plain > "$out/$tag.log" 2>&1
      rc=$?
      echo "$tag: exit $rc, $(( $(date +%s) - start )) s; $(grep -E 'unstable|stopped|error' "$out/$tag.log" | head -1)"
    done
  done
done
"$bin" steady "${logs[@]}" --csv "$out/steady_${cpd}L${level}${bend:+_$bend}.csv"
