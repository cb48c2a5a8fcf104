#!/usr/bin/env python3
"""Issue 41, item 4: one passage run with two solver settings, metric by metric. Every passage
metric of each capsule of log A and log B (`capsule-view report`, each into a temporary folder),
A → B and the relative change, at full precision; plus the mean solver iterations per step and
the wall time from the run logs beside them (`<name>.log`, the `run --plain` output), when present.

    benches/solver/compare_logs.py A.mcap B.mcap [more pairs: A2.mcap B2.mcap ...]

CAPSULE_VIEW names the binary (default target/release/capsule-view).
"""
import csv, os, re, subprocess, sys, tempfile

BIN = os.environ.get("CAPSULE_VIEW", "target/release/capsule-view")
COLS = [("v_eq", "Veq"), ("a_eq", "Aeq"), ("v_min_ratio", "Vmin/Veq"), ("v_max_ratio", "Vmax/Veq"),
        ("a_max", "Amax"), ("sigma2_max_peak", "σ2 max peak"), ("sigma2_mean_peak", "σ2 mean peak")]


def report(log):
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([BIN, "report", log, "--out", tmp], check=True, capture_output=True)
        return list(csv.DictReader(open(os.path.join(tmp, "summary.csv"))))


def series_mean(log, name):
    run = subprocess.run([BIN, "series", log, name], capture_output=True, text=True)
    if run.returncode != 0:  # a compact log (docs/results) keeps no solver series
        return float("nan")
    out = run.stdout
    vals = [float(l.split("\t")[1]) for l in out.splitlines()[1:] if l.strip()]
    return sum(vals) / len(vals) if vals else float("nan")


def run_log(log):
    """Wall time, steps and the projection / viscous stage seconds of the `run --plain` log."""
    path = log[: -len(".mcap")] + ".log"
    if not os.path.exists(path):
        return None
    text = open(path).read()
    wall = re.search(r"wall time\s+([\d.]+) s", text)
    steps = re.search(r"done: \S+ after (\d+) steps", text)
    proj = re.search(r"fluid projection ([\d.]+) s", text)
    visc = re.search(r"fluid viscous ([\d.]+) s", text)
    if not (wall and steps and proj and visc):
        return None
    return float(wall[1]), int(steps[1]), float(proj[1]), float(visc[1])


def main():
    logs = sys.argv[1:]
    if len(logs) < 2 or len(logs) % 2:
        sys.exit(__doc__)
    print("| A → B | capsule | " + " | ".join(c[1] for c in COLS) + " |")
    print("|---|---|" + "---|" * len(COLS))
    for a, b in zip(logs[::2], logs[1::2]):
        ra, rb = report(a), report(b)
        for x, y in zip(ra, rb):
            cells = []
            for key, _ in COLS:
                va, vb = float(x[key]), float(y[key])
                cells.append(f"{va:.5f} → {vb:.5f} ({100 * (vb - va) / va:+.3f} %)")
            print(f"| {os.path.basename(a)} → {os.path.basename(b)} | {x['capsule']} | " + " | ".join(cells) + " |")
    print()
    print("| log | steps | wall [s] | projection [s] | viscous [s] | pressure iterations/step | viscous iterations/step (3 solves) |")
    print("|---|---|---|---|---|---|---|")
    for log in logs:
        r = run_log(log)
        p = series_mean(log, "solver/pressure_cycles")
        v = series_mean(log, "solver/viscous_cycles")
        w = f"{r[1]} | {r[0]:.0f} | {r[2]:.0f} | {r[3]:.0f}" if r else "— | — | — | —"
        print(f"| {os.path.basename(log)} | {w} | {p:.2f} | {v:.2f} |")


if __name__ == "__main__":
    main()
