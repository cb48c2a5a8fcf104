#!/usr/bin/env python3
"""Issue 40, item 2: the corner budget table. Every passage metric of each variant in
docs/results/bias/corner_<tag>/ against the baseline of its Re (corner_b0.3 at Re 50, corner_re1
at Re 1), in per cent; each baseline row gives its values alone (Re is physics, not a choice).

    benches/bias/corner_budget.py [--out docs/results/bias/corner_budget.md]

Runs `capsule-view report` (CAPSULE_VIEW, default target/release/capsule-view) on the logs into a
temporary folder and reads its summary.csv.
"""
import csv, glob, os, subprocess, sys, tempfile

BIN = os.environ.get("CAPSULE_VIEW", "target/release/capsule-view")
BASE = "b0.3"
WHAT = {
    "b0.3": "the study's numerics (β 0.3, CFL step, volume correction, one-ring, 32/L4)",
    "b0.1": "β = 0.1",
    "b1": "β = 1",
    "novc": "volume correction off",
    "cfl4": "CFL/4",
    "re1": "Re 1: the study's numerics",
    "re1_b1": "Re 1: β = 1",
    "re1_novc": "Re 1: volume correction off",
}
COLS = [("v_eq", "Veq"), ("a_eq", "Aeq"), ("v_min_ratio", "Vmin/Veq"), ("v_max_ratio", "Vmax/Veq"),
        ("a_max", "Amax"), ("sigma2_max_peak", "σ2 max peak"), ("sigma2_mean_peak", "σ2 mean peak"),
        ("sigma2_mean_tri_peak", "σ2 mean peak (triangles)")]


def main():
    out = sys.argv[sys.argv.index("--out") + 1] if "--out" in sys.argv else None
    tags = sorted(os.path.basename(d)[len("corner_"):] for d in glob.glob("docs/results/bias/corner_*")
                  if glob.glob(os.path.join(d, "*.mcap")))
    base_of = lambda t: "re1" if t.startswith("re1") else BASE
    tags.sort(key=lambda t: (base_of(t) != BASE, t != base_of(t), t))
    logs = [glob.glob(f"docs/results/bias/corner_{t}/*.mcap")[0] for t in tags]
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([BIN, "report", *logs, "--out", tmp], check=True, capture_output=True)
        rows = {r["run"]: r for r in csv.DictReader(open(os.path.join(tmp, "summary.csv")))}
    vals = {t: rows[l] for t, l in zip(tags, logs)}
    lines = ["| variant | " + " | ".join(c[1] for c in COLS) + " |", "|---|" + "---|" * len(COLS)]
    for t in tags:
        r, base = vals[t], vals.get(base_of(t))
        cells = []
        for k, _ in COLS:
            v = float(r[k])
            if t == base_of(t) or base is None:
                cells.append(f"{v:.4f}")
            else:
                cells.append(f"{v:.4f} ({100 * (v / float(base[k]) - 1):+.2f} %)")
        lines.append(f"| {WHAT.get(t, t)} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if out:
        open(out, "w").write(text)


if __name__ == "__main__":
    main()
