#!/usr/bin/env bash
# Screenshots of every tab of the default layout in the stock Rerun viewer (0.36.3), on the
# README's quick-start recording stopped just after the passage (`--t-end 12`), one recording per
# pair of tabs shown (`--open-tab`; docs/recording.md "Default layout"):
#
#   docs/images/shoot.sh           # writes docs/images/{default_layout,layout_*}.png (≈ 3 min a shot here)
#   REUSE=1 docs/images/shoot.sh   # shoot again the recordings already in recordings/shots/
#
# Each shot: a headless viewer (`rerun --headless`, software Vulkan: apt-get install
# mesa-vulkan-drivers libvulkan1), the recording streamed into it, WAIT seconds (default 30) for
# it to load, then the SDK's `ViewerClient.save_screenshot`. Not `rerun --screenshot-to`: that
# shoots after a fixed delay, whatever has loaded by then, which here can be before the passage
# metrics and the looping layout at the end of the file (docs/recording.md, "When the passage
# metrics appear"). The viewer and its Python come from RERUN=PATH (default .venv/bin/rerun, from
# `pip install rerun-sdk==0.36.3`).
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${CAPSULE_VIEW:-target/release/capsule-view}
rerun=${RERUN:-.venv/bin/rerun}
python=$(dirname "$rerun")/python
out=${OUT:-recordings/shots}
port=${SHOT_PORT:-9911}
mkdir -p "$out/xdg"
export XDG_CONFIG_HOME=$out/xdg XDG_DATA_HOME=$out/xdg RERUN_ANALYTICS=off WGPU_BACKEND=vulkan
# the viewer: the pip wrapper starts the viewer binary with the same arguments
stop_viewer() {
  pkill -f -- "--headless --port $port" || true
  while (exec 3<> "/dev/tcp/127.0.0.1/$port") 2> /dev/null; do sleep 1; done
}
trap stop_viewer EXIT

# shot NAME [--open-tab TAB]...: run the quick start with those tabs open, then shoot it
shot() {
  local name=$1
  shift
  if [ -z "${REUSE:-}" ] || [ ! -s "$out/$name.rrd" ]; then
    "$bin" run cases/quickstart.toml --t-end 12 "$@" --save "$out/$name.rrd" --mcap "$out/$name.mcap" \
      --force --plain > "$out/$name.log" 2>&1
  fi
  rm -f "docs/images/$name.png"
  # a fresh viewer per shot: the four recordings share their application and recording ids
  stop_viewer
  "$rerun" --headless --port "$port" --window-size 1600x1080 > "$out/$name.viewer.log" 2>&1 &
  for _ in $(seq 120); do # until it listens (a sender finding no viewer would open a window)
    (exec 3<> "/dev/tcp/127.0.0.1/$port") 2> /dev/null && break
    sleep 1
  done
  sleep 2
  "$rerun" --port "$port" "$out/$name.rrd" >> "$out/$name.viewer.log" 2>&1 # streams it to the viewer
  sleep "${WAIT:-30}"
  "$python" -c "import sys; from rerun.experimental import ViewerClient as V; \
V.connect(f'rerun+http://127.0.0.1:{sys.argv[1]}/proxy').save_screenshot(sys.argv[2])" \
    "$port" "$PWD/docs/images/$name.png"
  sleep 3
  stop_viewer
  if [ -s "docs/images/$name.png" ]; then echo "docs/images/$name.png"; else echo "$name: no screenshot (see $out/$name.viewer.log)"; exit 1; fi
}

shot default_layout
shot layout_membrane_health --open-tab "Membrane health" --open-tab "Membrane colours"
shot layout_fluid_and_solver --open-tab "Fluid and solver" --open-tab "Slice colours"
shot layout_case --open-tab "Case"
