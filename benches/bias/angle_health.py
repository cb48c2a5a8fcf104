#!/usr/bin/env python3
"""Issue 40, item 3: the mesh's health by the smallest triangle angle, plain and with the
neighbourhood's stretch removed (`min_angle_unstretched`), for each log given: the value at
t = 5, the smallest value after it (and when), and their ratio (the criterion: ≥ 0.8).

    benches/bias/angle_health.py LOG.mcap... [--out FILE.md]

Reads the series through `capsule-view series` (CAPSULE_VIEW, default target/release/capsule-view).
"""
import os, subprocess, sys

BIN = os.environ.get("CAPSULE_VIEW", "target/release/capsule-view")


def series(log, names):
    out = subprocess.run([BIN, "series", log, *names], capture_output=True, text=True, check=True).stdout
    rows = [l.split("\t") for l in out.strip().split("\n")[1:]]
    return [(float(r[0]), [float(v) if v != "-" else float("nan") for v in r[1:]]) for r in rows]


def health(log):
    rows = series(log, ["capsule/0/min_angle", "capsule/0/min_angle_unstretched"])
    at5 = min(rows, key=lambda r: abs(r[0] - 5.0))
    after = [r for r in rows if r[0] >= at5[0]]
    res = []
    for k in range(2):
        t_min, v_min = min(((r[0], r[1][k]) for r in after), key=lambda x: x[1])
        res.append((at5[1][k], v_min, t_min, v_min / at5[1][k]))
    return rows[-1][0], res


def main():
    args = sys.argv[1:]
    out = None
    if "--out" in args:
        i = args.index("--out")
        out = args[i + 1]
        del args[i : i + 2]
    lines = [
        "| log | t end | plain: t = 5 | min after (t) | ratio | unstretched: t = 5 | min after (t) | ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for log in args:
        t_end, (p, u) = health(log)
        cell = lambda h: f"{h[0]:.1f}° | {h[1]:.1f}° ({h[2]:.1f}) | {h[3]:.2f}"
        lines.append(f"| {os.path.basename(os.path.dirname(log))}/{os.path.basename(log)} | {t_end:.1f} | {cell(p)} | {cell(u)} |")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if out:
        with open(out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
