#!/usr/bin/env python3
"""Where the time on target goes (docs/results/shield.md): for each trace of `colav eval
--trace`, the share of steps with the tip on target (within the reach radius), split into
steps on which the obstacle touches the arm, the shield (or plain monitoring) braked, and the
rest, free; and the share of steps touched at all.
Usage: scripts/shield_on_target.py [--radius 0.05] TRACE.csv...
"""
import csv
import sys

args = sys.argv[1:]
radius = 0.05
if args[:1] == ["--radius"]:
    radius, args = float(args[1]), args[2:]
if not args:
    sys.exit(__doc__)
BRAKE = "5"  # colav_env::Intervention::code
print("| trace | on target | of which touched | braked | free | steps touched |")
print("|---|---|---|---|---|---|")
for path in args:
    rows = list(csv.DictReader(open(path)))
    n = len(rows)
    on = [r for r in rows if float(r["d_target"]) < radius]
    touched = sum(r["collided"] == "1" for r in on)
    braked = sum(r["changed_by"] == BRAKE and r["collided"] == "0" for r in on)
    free = len(on) - touched - braked
    hit = sum(r["collided"] == "1" for r in rows)
    print(f"| {path} | {len(on) / n:.3f} | {touched / n:.3f} | {braked / n:.3f} | "
          f"{free / n:.3f} | {hit / n:.3f} |")
