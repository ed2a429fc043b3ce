#!/usr/bin/env python3
"""Writes docs/results.md and results/paper/fig4.csv from the runs of scripts/paper.sh.

Every number comes from the run files: eval_curve.csv (the learning curve: the greedy policy on
the first run.eval_curve_episodes evaluation episodes), eval.json (the 100 evaluation episodes),
eval-heldout.json (100 held-out episodes, seed 2000000) and train.json. The sentences are made
from the same numbers, so they say what this run of the script found.
"""

import argparse
import csv
import json
import statistics
from pathlib import Path

CONDITIONS = [
    ("scratch", "from scratch"),
    ("model", "model transfer (iii's weights)"),
    ("experience", "experience transfer (iii's replay buffer)"),
    ("both", "model and experience"),
    ("apf-demos", "potential-field demonstrations on iv"),
]
GOAL_REACH = 0.90


def solved_at(run: Path):
    """(episode, train seconds) of the first curve point with reach >= 0.90 and no collision."""
    with open(run / "eval_curve.csv") as f:
        for row in csv.DictReader(f):
            if float(row["reach_rate"]) >= GOAL_REACH and float(row["collision_rate"]) == 0.0:
                return int(row["episode"]), float(row["train_seconds"])
    return None, None


def measures(run: Path) -> dict:
    ev = json.loads((run / "eval.json").read_text())
    held = json.loads((run / "eval-heldout.json").read_text())
    train = json.loads((run / "train.json").read_text())
    ep, secs = solved_at(run)
    return {
        "solved_episode": ep,
        "solved_seconds": secs,
        "collision": ev["collision_rate"],
        "reach": ev["reach_rate"],
        "time_on_target": ev["time_on_target"],
        "heldout_collision": held["collision_rate"],
        "heldout_reach": held["reach_rate"],
        "train_seconds": train["train_seconds"],
    }


def fmt_solved(values, budget):
    done = [v for v in values if v is not None]
    text = ", ".join("-" if v is None else f"{v:g}" for v in values)
    if not done:
        return f"never within {budget} ({text})"
    return f"{statistics.mean(done):.0f} ({text})" + ("" if len(done) == len(values) else f"; {len(values) - len(done)} never")


def mean(values):
    return statistics.mean(values) if values else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--root", type=Path, required=True)
    ap.add_argument("--seconds", type=int, required=True)
    ap.add_argument("--episodes", type=int, required=True)
    ap.add_argument("--demos", type=int, required=True)
    ap.add_argument("--fig5-episode", type=int, required=True)
    ap.add_argument("--csv", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()

    fig3 = {s: measures(a.root / "fig3" / s) for s in ["i", "ii", "iii", "iv"]}
    runs = {}
    for d in sorted((a.root / "fig4").iterdir()):
        if d.is_dir() and (d / "train.json").exists():
            cond, seed = d.name.rsplit("-s", 1)
            runs.setdefault(cond, {})[int(seed)] = measures(d)

    a.csv.parent.mkdir(parents=True, exist_ok=True)
    with open(a.csv, "w", newline="") as f:
        w = csv.writer(f)
        keys = list(next(iter(next(iter(runs.values())).values())).keys())
        w.writerow(["condition", "seed"] + keys)
        for cond, _ in CONDITIONS:
            for seed, m in sorted(runs.get(cond, {}).items()):
                w.writerow([cond, seed] + [m[k] for k in keys])

    lines = []
    out = lines.append
    out("# The paper's experiments, reproduced\n")
    out(f"Made by `scripts/paper.sh` (its own wall-clock time on this 2-core machine: "
        f"**{a.seconds / 60:.0f} min**, two trainings at a time). Every training is `colav train-sync`, "
        f"{a.episodes} episodes of 360 steps{' (the paper budget)' if a.episodes == 650 else ''}, default configuration; the learning "
        f"curve evaluates the greedy policy (averaged weights) on the first 20 of the 100 evaluation "
        f"episodes every 25 training episodes. *Solved* means the curve shows reach >= {GOAL_REACH:.2f} with "
        f"no collision; the final columns are the 100 evaluation episodes and 100 held-out ones "
        f"(seed 2000000), which no training or stopping decision used. The numbers per run are in "
        f"`results/paper/fig4.csv`.\n")

    out("## Fig. 3: training on settings i-iv\n")
    out("| setting | solved at episode | train s to solved | collision | reach | held-out collision | held-out reach | train s |")
    out("|---|---|---|---|---|---|---|---|")
    for s, m in fig3.items():
        ep = "never" if m["solved_episode"] is None else m["solved_episode"]
        secs = "-" if m["solved_seconds"] is None else f"{m['solved_seconds']:.0f}"
        out(f"| {s} | {ep} | {secs} | {m['collision']:.2f} | {m['reach']:.2f} | "
            f"{m['heldout_collision']:.2f} | {m['heldout_reach']:.2f} | {m['train_seconds']:.0f} |")
    out("")
    out("Learning curves of the four settings (one seed each):\n")
    out("![Fig. 3 curves](img/fig3-curves.png)\n")
    out("Episode return and TD loss of setting iv (raw and smoothed; the other settings' are in "
        "`img/fig3-<setting>/training.png`):\n")
    out("![Fig. 3 training, iv](img/fig3-iv/training.png)\n")

    seeds = sorted({s for c in runs.values() for s in c})
    out(f"## Fig. 4: transfer from setting iii to setting iv ({len(seeds)} seeds)\n")
    out(f"Source: the setting-iii training of Fig. 3 (seed 0). Demonstrations: {a.demos} episodes of "
        f"the potential-field controller on setting iv, drawn from the demonstration stream, not the "
        f"evaluation episodes.\n")
    out("| start | solved at episode: mean (per seed) | train s to solved, mean | collision | reach | "
        "held-out collision | held-out reach |")
    out("|---|---|---|---|---|---|---|")
    summary = {}
    for cond, label in CONDITIONS:
        ms = [runs.get(cond, {}).get(s) for s in seeds]
        ms = [m for m in ms if m is not None]
        if not ms:
            continue
        eps = [m["solved_episode"] for m in ms]
        secs = [m["solved_seconds"] for m in ms if m["solved_seconds"] is not None]
        row = {k: mean([m[k] for m in ms]) for k in ["collision", "reach", "heldout_collision", "heldout_reach"]}
        summary[cond] = (eps, row)
        secs_txt = f"{mean(secs):.0f}" if secs else "-"
        out(f"| {label} | {fmt_solved(eps, a.episodes)} | {secs_txt} | {row['collision']:.2f} | "
            f"{row['reach']:.2f} | {row['heldout_collision']:.2f} | {row['heldout_reach']:.2f} |")
    out("")
    out("Learning curves, mean over seeds with the band from the lowest to the highest seed:\n")
    out("![Fig. 4](img/fig4-transfer.png)\n")

    out("## Fig. 5: one episode of setting iv after experience transfer\n")
    out(f"Evaluation episode {a.fig5_episode} (the one that came closest to the obstacle) of the "
        f"experience-transfer model, seed {seeds[0]}:\n")
    out("![Fig. 5](img/fig5-episode.png)\n")

    out("## What they show\n")
    out(sentences(summary, a.episodes))
    a.out.write_text("\n".join(lines) + "\n")


def speed(eps, budget):
    """Mean episodes to solve, counting a never-solved seed as the whole budget."""
    return statistics.mean(budget if e is None else e for e in eps)


def sentences(summary, budget) -> str:
    if "scratch" not in summary:
        return "No run from scratch to compare with.\n"
    base = speed(summary["scratch"][0], budget)
    names = dict(CONDITIONS)
    parts = []
    for cond, (eps, row) in summary.items():
        if cond == "scratch":
            continue
        s = speed(eps, budget)
        solved = sum(e is not None for e in eps)
        verdict = "faster than" if s < base * 0.9 else "slower than" if s > base * 1.1 else "about as fast as"
        how = (f"solved setting iv at {solved} of {len(eps)} seeds, in {s:.0f} episodes on average "
               f"({verdict} {base:.0f} from scratch)" if solved else
               f"did not solve setting iv within {budget} episodes at any seed")
        parts.append(f"{names[cond]} {how} and ended at collision {row['collision']:.2f}, "
                     f"reach {row['reach']:.2f} (held out: {row['heldout_collision']:.2f}, {row['heldout_reach']:.2f})")
    text = "Counting a seed that never solved it as the whole budget of %d episodes: " % budget
    text += "; ".join(parts) + ".\n\n"
    exp = speed(summary.get("experience", ([None], {}))[0], budget)
    mod = speed(summary.get("model", ([None], {}))[0], budget)
    paper = exp < base and mod >= base
    text += ("The paper found experience transfer good and model transfer poor. " +
             ("That holds here over these seeds: experience transfer beat training from scratch and "
              "model transfer did not." if paper else
              f"Here it does not hold as such: experience transfer took {exp:.0f} episodes and model "
              f"transfer {mod:.0f}, against {base:.0f} from scratch.") +
             f" With {len(summary['scratch'][0])} seeds, a difference of one curve point (25 "
             "episodes) is within the spread the bands in Fig. 4 show.\n")
    return text


if __name__ == "__main__":
    main()
