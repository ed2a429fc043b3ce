import csv
import os
import subprocess
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def colav_bin():
    """The colav binary these tests compare against (scripts/python-tests.sh builds it)."""
    path = os.environ.get("COLAV_BIN")
    if not path:
        pytest.fail("set COLAV_BIN to the colav binary (scripts/python-tests.sh does)")
    if not Path(path).is_file():
        pytest.fail(f"COLAV_BIN={path} is not a file")
    return path


@pytest.fixture
def cli(colav_bin):
    """Runs ``colav ARGS...`` and returns its standard output; a failure shows its stderr."""

    def run(*args):
        p = subprocess.run([colav_bin, *map(str, args)], capture_output=True, text=True)
        assert p.returncode == 0, f"colav {' '.join(map(str, args))} failed:\n{p.stderr}"
        return p.stdout

    return run


def read_trace(path):
    """A trace CSV as a list of rows (dicts of floats), in file order."""
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


@pytest.fixture(scope="session")
def trained(tmp_path_factory, colav_bin):
    """A model from a short `colav train-sync` (40-step episodes, updates from the 2nd)."""
    run = tmp_path_factory.mktemp("run")
    sets = ["env.episode_steps=40", "naf.warmup=40", "naf.batch_size=16"]
    args = [colav_bin, "train-sync", "--setting", "iv", "--episodes", "3", "--run", run / "r"]
    for s in sets:
        args += ["--set", s]
    p = subprocess.run(list(map(str, args)), capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return run / "r" / "model.safetensors", {"env.episode_steps": 40}
