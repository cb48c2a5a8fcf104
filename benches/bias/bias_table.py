#!/usr/bin/env python3
"""Issue 40, item 2: tables of the duct bias budget (benches/bias/bias_budget.sh).

    benches/bias/bias_table.py [DIR] [--out OUTDIR]

reads every DIR/<tag>.mcap (default recordings/bias) through `capsule-view series` and writes
OUTDIR/duct_budget.{md,csv} (default docs/results/bias) and OUTDIR/effects.md (each run against
the β = 0.3 run of its (Ca, Re) point, in %) and OUTDIR/beta_scan.md (A_eq, V_eq and the smallest
angle for every β at every point): per run its outcome, A and V at
t = 4, 8, 12, 20, 30, the window means A_eq, V_eq over [T - 4, T] at the run's end T when it
reached t_end, dA/dt over [T - 10, T], the smallest triangle angle at t = 5 and at the end, and
the smallest over the run. Then the β scan against the plain mesh while it is healthy
(OUTDIR/beta_limit.md): at t = 3, 4, 5, 6 the least-squares line of A(β) and V(β) through
β = 0.03, 0.1, 0.3 (and 1), its intercept at β = 0 and the plain run's own value.
"""
import csv
import os
import re
import subprocess
import sys

BIN = os.environ.get("CAPSULE_VIEW", "target/release/capsule-view")
SERIES = ["capsule/0/reduced_area", "capsule/0/speed", "capsule/0/min_angle", "capsule/0/volume_drift"]


def read(mcap):
    out = subprocess.run([BIN, "series", mcap, *SERIES], capture_output=True, text=True, check=True).stdout
    rows = [line.split("\t") for line in out.splitlines()[1:] if line.strip()]
    cols = list(zip(*[[float(x) if x != "-" else float("nan") for x in r] for r in rows]))
    return {"t": list(cols[0]), **{k.split("/")[-1]: list(c) for k, c in zip(SERIES, cols[1:])}}


def at(s, key, t):
    ts, vs = s["t"], s[key]
    if not ts or t < ts[0] - 1e-9 or t > ts[-1] + 1e-9:
        return None
    for i in range(1, len(ts)):
        if ts[i] >= t:
            w = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
            return vs[i - 1] + w * (vs[i] - vs[i - 1])
    return vs[-1]


def window(s, key, lo, hi):
    v = [x for t, x in zip(s["t"], s[key]) if lo - 1e-9 <= t <= hi + 1e-9]
    return sum(v) / len(v) if v else None


def slope(s, key, lo, hi):
    pts = [(t, x) for t, x in zip(s["t"], s[key]) if lo - 1e-9 <= t <= hi + 1e-9]
    if len(pts) < 3:
        return None
    n = len(pts)
    mt = sum(p[0] for p in pts) / n
    mx = sum(p[1] for p in pts) / n
    num = sum((p[0] - mt) * (p[1] - mx) for p in pts)
    den = sum((p[0] - mt) ** 2 for p in pts)
    return num / den


def fit_line(xs, ys):
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    return my - b * mx, b


def stop_reason(reason, rc):
    """`stopped: node speed (numerics.max_node_speed)` from the run's error line."""
    m = re.search(r"capsule \d+: (.*)", reason)
    what = m.group(1) if m else reason
    limit = re.search(r"\((numerics\.[a-z_]+)\)", what)
    short = re.sub(r"\s*\(numerics\.[a-z_]+\)", "", what)[:70]
    return f"stopped: {short}" + (f" ({limit.group(1)})" if limit else "") if what else f"exit {rc}"


def write_table(out, name, lines):
    """Write a markdown table to OUTDIR/name and print it after a blank line."""
    with open(os.path.join(out, name), "w") as f:
        f.write("\n".join(lines) + "\n")
    print()
    print("\n".join(lines))


def fmt(v, d=4):
    return "—" if v is None else f"{v:.{d}f}"


def main():
    args = sys.argv[1:]
    out = "docs/results/bias"
    if "--out" in args:
        i = args.index("--out")
        out = args[i + 1]
        del args[i : i + 2]
    src = args[0] if args else "recordings/bias"
    os.makedirs(out, exist_ok=True)
    tags = sorted(f[:-5] for f in os.listdir(src) if f.endswith(".mcap") and ".resume-" not in f)
    runs = {}
    for tag in tags:
        done = os.path.join(src, tag + ".done")
        if not os.path.exists(done):
            continue  # still running
        s = read(os.path.join(src, tag + ".mcap"))
        note = open(done).read().strip()
        m = re.search(r"exit (\d+), (\d+) s", note)
        rc, wall = (int(m.group(1)), int(m.group(2))) if m else (None, None)
        reason = note.split(";", 1)[1].strip() if ";" in note else ""
        runs[tag] = (s, rc, wall, reason)
    header = ["run", "outcome", "t_last", "wall_s", "A4", "A8", "A12", "A20", "A30", "V4", "V8", "V12",
              "V20", "V30", "A_eq", "V_eq", "dA_dt", "angle5", "angle_end", "angle_min"]
    lines, table = [], []
    for tag, (s, rc, wall, reason) in runs.items():
        T = s["t"][-1]
        complete = rc == 0
        eq = complete and T >= 20
        row = {
            "run": tag,
            "outcome": "t_end" if complete else stop_reason(reason, rc),
            "t_last": T,
            "wall_s": wall,
            **{f"A{t}": at(s, "reduced_area", t) for t in (4, 8, 12, 20, 30)},
            **{f"V{t}": at(s, "speed", t) for t in (4, 8, 12, 20, 30)},
            "A_eq": window(s, "reduced_area", T - 4, T) if eq else None,
            "V_eq": window(s, "speed", T - 4, T) if eq else None,
            "dA_dt": slope(s, "reduced_area", T - 10, T) if eq else None,
            "angle5": at(s, "min_angle", 5),
            "angle_end": s["min_angle"][-1],
            "angle_min": min(s["min_angle"][1:]) if len(s["min_angle"]) > 1 else None,
        }
        table.append(row)
    with open(os.path.join(out, "duct_budget.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=header)
        w.writeheader()
        for r in table:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    lines.append("| run | outcome | t reached | wall (s) | A(4) | A(8) | A(12) | A(30) | V(4) | V(12) | V(30) | "
                 "A_eq | V_eq | dA/dt (per a/U0) | angle t=5 / end / min |")
    lines.append("|" + "---|" * 15)
    for r in table:
        ang = f"{fmt(r['angle5'], 1)}° / {fmt(r['angle_end'], 1)}° / {fmt(r['angle_min'], 1)}°"
        da = "—" if r["dA_dt"] is None else f"{r['dA_dt']:.2e}"
        lines.append(
            f"| {r['run']} | {r['outcome']} | {r['t_last']:.2f} | {r['wall_s']} | {fmt(r['A4'])} | {fmt(r['A8'])} | "
            f"{fmt(r['A12'])} | {fmt(r['A30'])} | {fmt(r['V4'])} | {fmt(r['V12'])} | {fmt(r['V30'])} | "
            f"{fmt(r['A_eq'])} | {fmt(r['V_eq'])} | {da} | {ang} |"
        )
    write_table(out, "duct_budget.md", lines)

    # each choice against the base run of its point (β = 0.3, everything else the study's numerics)
    by_tag = {r["run"]: r for r in table}
    elines = ["| run | against | ΔA(4) | ΔA(8) | ΔA_eq | ΔV(4) | ΔV(8) | ΔV_eq |", "|" + "---|" * 8]
    pct = lambda a, b: "—" if a is None or b is None else f"{100 * (a / b - 1):+.2f} %"
    for tag, r in by_tag.items():
        m = re.match(r"(duct_ca[0-9.]+_re[0-9.]+)_b([0-9.]+)", tag)
        base = by_tag.get(m.group(1) + "_b0.3") if m else None
        # any other choice at another resolution (a β other than 0.3, the two-ring fit): against
        # β = 0.3 at that resolution; the resolution's own base run against the 32/L4 base
        g = re.search(r"_g[0-9]+(L[0-9]+)?", tag)
        if m and g and tag != m.group(1) + "_b0.3" + g.group(0):
            base = by_tag.get(m.group(1) + "_b0.3" + g.group(0), base)
        if base is None or base is r:
            continue
        elines.append(
            f"| {tag} | {base['run']} | {pct(r['A4'], base['A4'])} | {pct(r['A8'], base['A8'])} | "
            f"{pct(r['A_eq'], base['A_eq'])} | {pct(r['V4'], base['V4'])} | {pct(r['V8'], base['V8'])} | "
            f"{pct(r['V_eq'], base['V_eq'])} |"
        )
    write_table(out, "effects.md", elines)

    # the β scan by point: A_eq / V_eq and the smallest angle, one row per β
    points = ["duct_ca0.35_re50", "duct_ca0.35_re1", "duct_ca0.25_re50", "duct_ca0.25_re1"]
    plines = ["| β | " + " | ".join(f"{p[5:].replace('_', ' ')}: A_eq / V_eq | angle t 5 → end" for p in points) + " |",
              "|" + "---|" * (1 + 2 * len(points))]
    for b in ["0", "0.03", "0.1", "0.3", "1"]:
        cells = []
        for p in points:
            r = by_tag.get(f"{p}_b{b}")
            if r is None:
                cells += ["not run", ""]
            elif r["A_eq"] is None:
                cells += [f"{r['outcome']} at t = {r['t_last']:.2f}", f"{fmt(r['angle5'], 1)}° → {fmt(r['angle_end'], 1)}°"]
            else:
                lost = r["angle5"] and r["angle_end"] < 0.8 * r["angle5"]
                cells += [f"{r['A_eq']:.4f} / {r['V_eq']:.4f}" + (" (mesh lost, no steady state)" if lost else ""),
                          f"{fmt(r['angle5'], 1)}° → {fmt(r['angle_end'], 1)}°"]
        plines.append(f"| {b} | " + " | ".join(cells) + " |")
    write_table(out, "beta_scan.md", plines)

    # the β → 0 limit while the plain mesh is healthy
    blines = ["| point | t | A(β=0) | A line → β=0 | A(0.03) | A(0.1) | A(0.3) | A(1) | slope dA/dβ | "
              "V(β=0) | V line → β=0 | V(0.3) | slope dV/dβ |", "|" + "---|" * 13]
    for point in sorted({re.sub(r"_b[0-9.]+$", "", t) for t in runs if re.search(r"_b[0-9.]+$", t)}):
        by_b = {float(t.rsplit("_b", 1)[1]): runs[t][0] for t in runs if re.fullmatch(re.escape(point) + r"_b[0-9.]+", t)}
        if 0.0 not in by_b or len(by_b) < 3:
            continue
        for t in (3, 4, 5, 6):
            vals = {b: (at(s, "reduced_area", t), at(s, "speed", t)) for b, s in by_b.items()}
            pos = [(b, a, v) for b, (a, v) in sorted(vals.items()) if b > 0 and b <= 0.3 and a is not None]
            if len(pos) < 2 or vals[0.0][0] is None:
                continue
            a0, sa = fit_line([p[0] for p in pos], [p[1] for p in pos])
            v0, sv = fit_line([p[0] for p in pos], [p[2] for p in pos])
            g = lambda b, k: fmt(vals[b][k]) if b in vals and vals[b][k] is not None else "—"
            blines.append(
                f"| {point} | {t} | {g(0.0, 0)} | {a0:.4f} | {g(0.03, 0)} | {g(0.1, 0)} | {g(0.3, 0)} | {g(1.0, 0)} | "
                f"{sa:+.2e} | {g(0.0, 1)} | {v0:.4f} | {g(0.3, 1)} | {sv:+.2e} |"
            )
    write_table(out, "beta_limit.md", blines)


if __name__ == "__main__":
    main()
