"""research/scripts/peers_report.py, which makes the README's peers table from the kept results: seconds
are pooled only within one CPU and thread count, and the table names them."""

import importlib.util
import json
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "peers_report.py"
spec = importlib.util.spec_from_file_location("peers_report", SCRIPT)
peers_report = importlib.util.module_from_spec(spec)
spec.loader.exec_module(peers_report)

SCORES = {"collision_rate": 0.0, "reach_rate": 1.0, "time_on_target": 0.8, "mean_final_distance": 0.01}


def result(seed, seconds, cpu=None, threads=None):
    r = {"agent": "SB3 SAC (zoo)", "setting": "i", "seed": seed, "steps": 234000,
         "train_seconds": seconds, "eval": SCORES, "held_out": SCORES}
    if cpu:
        r["made_at"] = {"commit": "abc1234", "date": "2026-12-21", "cpu": cpu}
    if threads:
        r["torch_threads"] = threads
    return r


def test_seconds_are_pooled_per_cpu_and_thread_count():
    rs = [result(0, 100.0, "EPYC"), result(1, 300.0, "EPYC", threads=1),
          result(2, 50.0, "EPYC", threads=2), result(3, 7.0)]
    assert peers_report.training_cells(rs) == \
        "200 s; 50 s; 7 s | EPYC; EPYC, 2 torch threads; unrecorded"


def test_the_table_and_csv_name_the_thread_count(tmp_path):
    kept = tmp_path / "runs"
    kept.mkdir()
    for name, r in {"a": result(0, 100.0, "EPYC"), "b": result(1, 60.0, "EPYC", threads=2)}.items():
        (kept / f"{name}.json").write_text(json.dumps(r))
    peers_report.main(kept, tmp_path)
    table = (tmp_path / "table.md").read_text().splitlines()
    assert table[-1].endswith("| 100 s; 60 s | EPYC; EPYC, 2 torch threads |"), table[-1]
    csv_rows = (tmp_path / "peers.csv").read_text().splitlines()
    assert csv_rows[2].endswith(",EPYC, 2 torch threads") or csv_rows[2].endswith(',"EPYC, 2 torch threads"')
