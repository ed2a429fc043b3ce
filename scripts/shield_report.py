#!/usr/bin/env python3
"""The tables of docs/results/shield.md from results/shield/rows.csv (scripts/shield.sh): per
obstacle speed, one row per behaviour; per policy and variant, the share of episodes with a
contact while the arm moves, with any contact, the clean reach, the time on target and the
share of steps braked. Usage: scripts/shield_report.py [--tag NAME] > results/shield/table.md"""
import csv
import sys
from collections import OrderedDict

tag = sys.argv[sys.argv.index("--tag") + 1] if "--tag" in sys.argv else None
rows = [r for r in csv.DictReader(open("results/shield/rows.csv")) if tag in (None, r["tag"])]
VARIANTS = [("shield", "shield"), ("brake", "shield, brake only"), ("ssm", "plain SSM"), ("off", "no shield")]
cells = {(r["policy"], r["speed"], r["variant"], r["behaviour"]): r for r in rows}
speeds = list(OrderedDict.fromkeys(r["speed"] for r in rows))
behaviours = list(OrderedDict.fromkeys(r["behaviour"] for r in rows))
policies = list(OrderedDict.fromkeys(r["policy"] for r in rows))

for speed in speeds:
    print(f"\n#### Obstacle at {speed} m/s\n")
    print("Each cell: contact while the arm moves / any contact, clean reach, time on target, "
          "share of steps braked.\n")
    cols = [(p, v, name) for p in policies for v, name in VARIANTS
            if any((p, speed, v, b) in cells for b in behaviours)]
    print("| behaviour | " + " | ".join(f"{p} {name}" for p, _, name in cols) + " |")
    print("|---|" + "---|" * len(cols))
    for b in behaviours:
        out = []
        for p, v, _ in cols:
            r = cells.get((p, speed, v, b))
            out.append("-" if r is None else
                       f"{float(r['moving_contact']):.2f} / {float(r['collision']):.2f}, "
                       f"{float(r['clean_reach']):.2f}, {float(r['time_on_target']):.2f}, "
                       f"{float(r['braking_share']):.2f}")
        print(f"| {b} | " + " | ".join(out) + " |")
