"""The examples in examples/python/, each run as a script (with a short horizon)."""

import subprocess
import sys

from conftest import REPO

EXAMPLES = REPO / "examples" / "python"


def run(name, *args, cwd=None):
    p = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], capture_output=True, text=True, cwd=cwd)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_lbfgs():
    out = run("lbfgs.py", "--steps", 300, "--iters", 8)
    assert "L-BFGS-B: loss" in out


def test_cma_population():
    out = run("cma_population.py", "--steps", 200, "--generations", 4)
    assert "CMA-ES: loss" in out


def test_store_survival(study_store, tmp_path):
    png = tmp_path / "survival.png"
    out = run("store_survival.py", study_store, "--out", png)
    assert "survival" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
