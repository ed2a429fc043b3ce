"""The peers table: every kept result (KEPT/*.json, one per training, as research/scripts/peers.sh keeps
them) into OUT/peers.csv (one row per training) and OUT/table.md (one row per agent and
setting: means over its seeds, and training seconds' median on each CPU they were trained on,
the medians in the order of the CPU column, since seconds on different CPUs do not compare).

    python3 research/scripts/peers_report.py research/results/peers/runs research/results/peers
"""

import csv
import json
import statistics
import sys
from pathlib import Path

COLUMNS = ["agent", "setting", "seed", "steps", "train_seconds"]
METRICS = ["collision_rate", "reach_rate", "time_on_target", "mean_final_distance"]


def summary(report):
    """What a result.json keeps of an evaluation report (``colav eval --json``'s, or
    ``colav.evaluate``'s): the rates, distances and return, and the smallest clearance."""
    keep = METRICS + ["mean_return"]
    return {k: report[k] for k in keep} | {"min_clearance_min": report["min_clearance"]["min"]}


def cpu(result):
    """The CPU a result was trained on ("unrecorded" for results kept before peers.sh recorded it),
    and its torch threads where it had more than one (their seconds do not compare either)."""
    name = result.get("made_at", {}).get("cpu", "unrecorded")
    threads = result.get("torch_threads", 1)
    return name if threads == 1 else f"{name}, {threads} torch threads"


def training_cells(rs):
    """The table's last two cells for results RS: the median training seconds on each of their
    CPUs, and those CPUs, in the same order (one grouping serves both)."""
    by_cpu = {}
    for r in rs:
        by_cpu.setdefault(cpu(r), []).append(r["train_seconds"])
    cpus = sorted(by_cpu)
    medians = "; ".join(f"{statistics.median(by_cpu[c]):.0f} s" for c in cpus)
    return f"{medians} | {'; '.join(cpus)}"


def main(kept, out):
    results = [json.loads(p.read_text()) for p in sorted(Path(kept).glob("*.json"))]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "peers.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS + METRICS + [f"held_out_{m}" for m in METRICS] + ["cpu"])
        for r in results:
            w.writerow([r[c] for c in COLUMNS] + [r["eval"][m] for m in METRICS]
                       + [r["held_out"][m] for m in METRICS] + [cpu(r)])
    groups = {}
    for r in results:
        groups.setdefault((r["setting"], r["agent"]), []).append(r)
    lines = [
        "| setting | agent | seeds | collision | reach | time on target | final distance "
        "| held-out collision | held-out reach | training (median) | CPU |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (setting, agent), rs in sorted(groups.items(), key=lambda g: (g[0][0], g[0][1] != "colav NAF", g[0][1])):
        mean = lambda part, m: statistics.mean(r[part][m] for r in rs)  # noqa: E731
        seeds = ",".join(str(r["seed"]) for r in sorted(rs, key=lambda r: r["seed"]))
        lines.append(
            f"| {setting} | {agent} | {seeds} | {mean('eval', 'collision_rate'):.2f} "
            f"| {mean('eval', 'reach_rate'):.2f} | {mean('eval', 'time_on_target'):.2f} "
            f"| {100 * mean('eval', 'mean_final_distance'):.1f} cm "
            f"| {mean('held_out', 'collision_rate'):.2f} | {mean('held_out', 'reach_rate'):.2f} "
            f"| {training_cells(rs)} |"
        )
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(*sys.argv[1:3])
