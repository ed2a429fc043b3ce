#!/usr/bin/env python3
"""The fresh draw's table of docs/results/shield.md from the suites of scripts/shield-seeds.sh:
one row per behaviour; per seed and for the potential field as published and behind the safety
layer, contact while the arm moves / any contact / clean reach; and in how many seeds the
policy collides no more than the field, as published and behind the layer.
Usage: scripts/shield_seeds_report.py 80 81 82 83 > results/shield/seeds/table.md"""
import json
import sys

root = "results/shield/seeds"
seeds = sys.argv[1:]
if not seeds:
    sys.exit("usage: scripts/shield_seeds_report.py SEED... (see its header)")


def rows(name):
    return {r["behaviour"]: r for r in json.load(open(f"{root}/{name}/suite.json"))["rows"]}


def cell(r):
    return f"{r['moving_contact_rate']:.2f} / {r['collision_rate']:.2f} / {r['clean_reach_rate']:.2f}"


apf, layer = rows("apf"), rows("apf-layer")
suites = {s: rows(f"s{s}") for s in seeds}
head = ["behaviour", "field as published", "field behind the layer"] + [f"seed {s}" for s in seeds]
head += ["seeds no worse than the field as published", "than the field behind the layer"]
print("Each cell: contact while the arm moves / any contact / clean reach, 100 episodes.\n")
print("| " + " | ".join(head) + " |")
print("|---" * len(head) + "|")
for b in layer:
    per = [suites[s][b] for s in seeds]
    def no_worse(field):
        return sum(r["collision_rate"] <= field[b]["collision_rate"] for r in per)
    out = [b, cell(apf[b]), cell(layer[b])] + [cell(r) for r in per]
    out += [f"{no_worse(apf)} of {len(seeds)}", f"{no_worse(layer)} of {len(seeds)}"]
    print("| " + " | ".join(out) + " |")
