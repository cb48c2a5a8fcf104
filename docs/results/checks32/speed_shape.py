#!/usr/bin/env python3
"""The grid check's speed deviation, raw and normalised by each run's own Veq.

`capsule-view report` (comparison.md) gives max / mean |V - Vref| / Vref over the run's samples
in [t0 - 5, t0 + 10], the reference read at t + (t0,ref - t0) by linear interpolation. This
script repeats that computation and adds the same deviation of V/Veq (each run over its own
Veq), which separates the shape of the passage from the run's overall speed. Not part of the
report (yet); results.md § "The study's checks" quotes its output.

Usage: speed_shape.py CAPSULE_VIEW SUMMARY_CSV RUN_MCAP REFERENCE_MCAP
(SUMMARY_CSV: the report's summary.csv over both logs; needs numpy.)
"""
import csv
import subprocess
import sys

import numpy as np


def series(binary, log):
    out = subprocess.run([binary, "series", log, "capsule/0/speed"], capture_output=True,
                         text=True, check=True).stdout.splitlines()[1:]
    rows = [l.split("\t") for l in out if l.strip()]
    a = np.array([[float(t), float(v)] for t, v in rows if v != "-"])
    return a[:, 0], a[:, 1]


def main():
    binary, summary, run, ref = sys.argv[1:5]
    with open(summary) as f:
        rows = {r["run"]: r for r in csv.DictReader(f)}
    t, v = series(binary, run)
    tr, vr = series(binary, ref)
    t0, t0r = float(rows[run]["t0"]), float(rows[ref]["t0"])
    for label, ve, ver in (("V", 1.0, 1.0),
                           ("V/Veq", float(rows[run]["v_eq"]), float(rows[ref]["v_eq"]))):
        # as report's value_at: only where the reference log has the shifted time (no clamping)
        ts = t + t0r - t0
        m = (t >= t0 - 5) & (t <= t0 + 10) & (ts >= tr[0]) & (ts <= tr[-1])
        y = np.interp(ts[m], tr, vr) / ver
        d = np.abs(v[m] / ve - y) / y
        print(f"{label}: max {100 * d.max():.2f} %, mean {100 * d.mean():.2f} % over "
              f"[t0 - 5, t0 {t[m][-1] - t0:+.2f}] ({m.sum()} samples)")


if __name__ == "__main__":
    main()
