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
    out("![Fig. 3 curves](../img/fig3-curves.png)\n")
    out("Episode return and TD loss of setting iv (raw and smoothed; the other settings' are in "
        "`../img/fig3-<setting>/training.png`):\n")
    out("![Fig. 3 training, iv](../img/fig3-iv/training.png)\n")

    zero = json.loads((a.root / "zero-shot-iv.json").read_text())
    apf = json.loads((a.root / "apf-eval-iv.json").read_text())
    same = (a.root / "fig3/iv/model.safetensors").read_bytes() == (a.root / "fig4/scratch-s0/model.safetensors").read_bytes()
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
    out(f"| *for reference:* iii's model on iv, before any training there | - | - | {zero['collision_rate']:.2f} | "
        f"{zero['reach_rate']:.2f} | | |")
    out(f"| *for reference:* the potential-field controller itself | - | - | {apf['collision_rate']:.2f} | "
        f"{apf['reach_rate']:.2f} | | |")
    out("")
    out("The seconds are train-sync's own training time with two trainings sharing the two cores "
        "(evaluations excluded). " + ("Seed 0 from scratch is Fig. 3's setting-iv run again: its model "
        "file is byte-identical, as a seeded train-sync promises.\n" if same else
        "Seed 0 from scratch and Fig. 3's setting-iv run differ: they should not.\n"))
    out("Learning curves, mean over seeds with the band from the lowest to the highest seed:\n")
    out("![Fig. 4](../img/fig4-transfer.png)\n")

    out("## Fig. 5: one episode of setting iv after experience transfer\n")
    out(f"Evaluation episode {a.fig5_episode} (the one that came closest to the obstacle) of the "
        f"experience-transfer model, seed {seeds[0]}:\n")
    out("![Fig. 5](../img/fig5-episode.png)\n")

    out("## What they show\n")
    out(sentences(summary, a.episodes, zero))
    a.out.write_text("\n".join(lines) + "\n")


def speed(eps, budget):
    """Mean episodes to solve, counting a never-solved seed as the whole budget."""
    return statistics.mean(budget if e is None else e for e in eps)


def sentences(summary, budget, zero) -> str:
    if "scratch" not in summary:
        return "No run from scratch to compare with.\n"
    names = dict(CONDITIONS)
    base = speed(summary["scratch"][0], budget)
    ranked = sorted(summary, key=lambda c: speed(summary[c][0], budget))
    lines = []
    parts = []
    for cond in ranked:
        eps, row = summary[cond]
        solved = sum(e is not None for e in eps)
        how = (f"solved at {solved} of {len(eps)} seeds, in {speed(eps, budget):.0f} episodes on average"
               if solved else f"never solved within {budget} episodes")
        parts.append(f"{names[cond]}: {how}, ending at collision {row['collision']:.2f} and reach "
                     f"{row['reach']:.2f} (held out {row['heldout_collision']:.2f} and {row['heldout_reach']:.2f})")
    lines.append("Fastest first (a seed that never solved setting iv counts as the whole budget of "
                 f"{budget} episodes): " + "; ".join(parts) + ".")
    meets = zero["collision_rate"] == 0.0 and zero["reach_rate"] >= 0.95
    lines.append(f"Before any training on iv, setting iii's model has a collision rate of "
                 f"{zero['collision_rate']:.2f} and a reach rate of {zero['reach_rate']:.2f} on iv's "
                 "evaluation episodes" + (", which already meets setting iv's goal (no collision, reach "
                 ">= 0.95)" if meets else "") + ". The two settings differ only in how the obstacle moves; "
                 "what iii learnt carries over to iv" + (
                     ", and that, not faster learning, is what model transfer's first curve point "
                     "shows: between these two settings transfer is close to trivial here, and a harder "
                     "pair would test it better." if meets else "."))
    exp = speed(summary["experience"][0], budget) if "experience" in summary else None
    mod = speed(summary["model"][0], budget) if "model" in summary else None
    if exp is not None and mod is not None:
        exp_half = ("holds: experience transfer beat training from scratch" if exp < base * 0.9 else
                    "does not hold: experience transfer was no faster than training from scratch")
        mod_half = ("holds too: model transfer was no faster" if mod >= base * 0.9 else
                    "does not: model transfer was the faster of the two")
        lines.append(f"The paper found experience transfer good and model transfer poor. The first half "
                     f"{exp_half}; the second {mod_half} ({exp:.0f} and {mod:.0f} episodes against "
                     f"{base:.0f} from scratch, over {len(summary['scratch'][0])} seeds; one curve point "
                     "is 25 episodes, and the bands in Fig. 4 show the spread).")
    if "apf-demos" in summary:
        d = speed(summary["apf-demos"][0], budget)
        word = "slower than" if d > base * 1.1 else "faster than" if d < base * 0.9 else "about as fast as"
        lines.append(f"Potential-field demonstrations made learning {word} training from scratch "
                     f"({d:.0f} against {base:.0f} episodes). Why is not measured here; the "
                     "demonstrations stay in the buffer (capacity 1 M) for the whole run and come from "
                     "a policy unlike the one being learnt.")
    return "\n\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
