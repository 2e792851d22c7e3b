"""Shared helpers: the repository, the golden cases and the command line."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def cli_command():
    """The command line to compare with: $SPHEROPOD_BIN, else the cargo-built binary of this
    tree (target/release/spheropod, as `cargo test --release` leaves it), else `python -m
    spheropod` (the same code, compiled into the extension)."""
    env = os.environ.get("SPHEROPOD_BIN")
    if env:
        return [env]
    built = REPO / "target" / "release" / "spheropod"
    if built.exists():
        return [str(built)]
    return [sys.executable, "-m", "spheropod"]


def run_cli(*args, check=True, cwd=None):
    """Run the command line; returns the CompletedProcess (text)."""
    p = subprocess.run([*cli_command(), *map(str, args)], capture_output=True, text=True, cwd=cwd)
    if check and p.returncode != 0:
        raise AssertionError(f"spheropod {' '.join(map(str, args))} failed ({p.returncode}): {p.stderr}")
    return p


def cli_error(*args):
    """The one-line message the command line prints for a bad invocation, without its
    'error: ' prefix and its "(see 'spheropod --help')" hint."""
    p = run_cli(*args, check=False)
    assert p.returncode == 2, p
    line = p.stderr.strip().splitlines()[-1]
    assert line.startswith("error: "), line
    line = line[len("error: "):]
    hint = " (see 'spheropod --help')"
    return line[: -len(hint)] if line.endswith(hint) else line


def write_designs(path, designs):
    """A design file {"raw": [...]} per row (Python's repr of a float is its shortest
    round-trip form, which Rust reads back exactly)."""
    rows = [{"raw": [float(x) for x in d]} for d in np.atleast_2d(designs)]
    Path(path).write_text(json.dumps(rows))
    return path


@pytest.fixture(scope="session")
def golden():
    return json.loads((REPO / "tests" / "fixtures" / "golden.json").read_text())["cases"]


@pytest.fixture(scope="session")
def centre():
    u = np.zeros(11)
    u[8] = u[9] = np.pi
    return u


@pytest.fixture(scope="session")
def study_store(tmp_path_factory):
    """A tiny study store made with the command line: Moon and Earth, 60 N/kg, one seed each."""
    path = tmp_path_factory.mktemp("study") / "tiny.sqlite"
    run_cli("study", "--db", path, "--envs", "moon,earth", "--caps", "60", "--seeds", "1", "--iters", "3", "--steps", "60")
    return path
