#!/usr/bin/env python3
"""Issue 40, item 4: the rerun half of the study beside the runs it replaces. Every passage metric
of each case in docs/results/study40/ against the same case and capsule in the committed study at
32/L4 (docs/results/study32, pairs32, trains32: the two-ring curvature fit), old → new and the
change in per cent.

    benches/study/compare40.py [--out docs/results/study40/compare.md] [--all-capsules]

Runs `capsule-view report` (CAPSULE_VIEW, default target/release/capsule-view) once over the old
logs and once over the new ones, each into a temporary folder, and reads the two summary.csv
files. Pairs and trains are normalised as `report` does (by the single's Veq at the same Re and Ca
when that single is among the inputs), so each side is normalised by its own singles; the singles
of the old side are those of study32 at the same (Re, Ca). Trains list their first, middle and last
capsules (0, 4, 9) unless --all-capsules. A case not yet rerun is left out; the table says how many
cases it holds.
"""
import csv, glob, os, subprocess, sys, tempfile

BIN = os.environ.get("CAPSULE_VIEW", "target/release/capsule-view")
NEW = "docs/results/study40"
OLD = ["docs/results/study32", "docs/results/pairs32", "docs/results/trains32"]
COLS = [("v_eq", "Veq"), ("a_eq", "Aeq"), ("v_min_ratio", "Vmin/Veq"), ("v_max_ratio", "Vmax/Veq"),
        ("a_max", "Amax"), ("sigma2_max_peak", "σ2 max peak"), ("sigma2_mean_peak", "σ2 mean peak")]


def report(logs):
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([BIN, "report", *logs, "--out", tmp], check=True, capture_output=True)
        return list(csv.DictReader(open(os.path.join(tmp, "summary.csv"))))


def case_of(log):
    return os.path.basename(log)[: -len(".mcap")]


def singles_for(cases):
    """The single case at each (Ca, Re) of a pair or a train: its normalisation."""
    out = set()
    for c in cases:
        if c.startswith("corner_pair_") or c.startswith("corner_train_"):
            parts = c.split("_")
            out.add(f"corner_single_{parts[2]}_{parts[3]}")
    return out


def main():
    out = sys.argv[sys.argv.index("--out") + 1] if "--out" in sys.argv else None
    all_caps = "--all-capsules" in sys.argv
    new_logs = sorted(l for l in glob.glob(f"{NEW}/*.mcap") if os.path.exists(l[:-5] + ".done"))
    new_cases = {case_of(l) for l in new_logs}
    old_by_case = {case_of(l): l for d in OLD for l in glob.glob(f"{d}/*.mcap")}
    wanted = new_cases | singles_for(new_cases)
    old_logs = sorted(old_by_case[c] for c in wanted if c in old_by_case)
    old = {(r["case"], r["capsule"]): r for r in report(old_logs)}
    new = report(new_logs)
    lines = [
        f"{len(new_cases)} cases rerun. Each cell: study32 (two-ring fit) → study40 (one-ring fit, the "
        "study's numerics), and the change.",
        "",
        "| case | capsule | " + " | ".join(c[1] for c in COLS) + " |",
        "|---|---|" + "---|" * len(COLS),
    ]
    order = {"single": 0, "pair": 1, "train": 2}
    new.sort(key=lambda r: (order.get(r["case"].split("_")[1], 3), -float(r["ca"]), -float(r["re"]),
                            r["case"], int(r["capsule"])))
    for r in new:
        if r["case"].startswith("corner_train_") and not all_caps and r["capsule"] not in ("0", "4", "9"):
            continue
        o = old.get((r["case"], r["capsule"]))
        cells = []
        for k, _ in COLS:
            v = float(r[k])
            if o is None or o[k] in ("", "NaN"):
                cells.append(f"{v:.4f}")
            else:
                w = float(o[k])
                cells.append(f"{w:.4f} → {v:.4f} ({100 * (v / w - 1):+.2f} %)")
        lines.append(f"| {r['case']} | {r['capsule']} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if out:
        open(out, "w").write(text)


if __name__ == "__main__":
    main()
