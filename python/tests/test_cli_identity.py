"""Numbers bit-identical to the command line's (`grad --json`, `simulate --json`)."""

import json

import numpy as np
import pytest

import spheropod
from conftest import run_cli, write_designs


def designs(n, seed=7):
    rng = np.random.default_rng(seed)
    u = rng.normal(0.0, 0.8, size=(n, 11))
    u[:, 8:] = rng.uniform(0, 2 * np.pi, size=(n, 3))
    return u


@pytest.mark.parametrize("gravity,force_cap,steps,tau", [("mars", 60.0, 300, None), (9.81, 30.0, 250, 0.001)])
def test_grad_is_bit_identical_to_the_cli(tmp_path, gravity, force_cap, steps, tau):
    u = designs(11)
    path = write_designs(tmp_path / "d.json", u)
    args = ["grad", "--design", path, "--gravity", gravity, "--force-cap", force_cap, "--steps", steps, "--json"]
    if tau is not None:
        args += ["--friction-time", tau]
    rows = [json.loads(line) for line in run_cli(*args).stdout.splitlines()]
    loss, grad = spheropod.loss_and_grad(u, gravity, force_cap, steps=steps, friction_time=tau)
    assert len(rows) == len(u)
    for k, row in enumerate(rows):
        assert row["raw"] == list(u[k])
        assert row["loss"] == loss[k], k
        assert row["grad_raw"] == list(grad[k]), k

    s = spheropod.simulate(u, gravity, force_cap, steps=steps, friction_time=tau)
    args[0] = "simulate"
    rows = [json.loads(line) for line in run_cli(*args).stdout.splitlines()]
    for k, row in enumerate(rows):
        assert row["loss"] == s["loss"][k]
        assert row["dx"] == s["dx"][k]
        for name, v in row["terms"].items():
            assert v == s[name][k], name
        for name, v in row["metrics"].items():
            assert np.array_equal(np.asarray(v), s[name][k]), name
        assert row["masses"] == list(s["masses"][k])


def test_engines_agree_bit_for_bit():
    u = designs(13, seed=3)
    a = spheropod.loss_and_grad(u, "moon", 120, steps=200, engine="lanes")
    b = spheropod.loss_and_grad(u, "moon", 120, steps=200, engine="scalar")
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_optimize_matches_the_cli():
    # Both defaults (multi-start Adam), and SPEC's Adam named on both sides.
    for method in (None, "adam"):
        args = () if method is None else ("--optimizer", method)
        out = spheropod.optimize("mars", 60, 3, **({} if method is None else {"method": method}), iters=4, steps=100)
        doc = json.loads(run_cli("optimize", "--gravity", "mars", "--force-cap", 60, "--seed", 3, "--iters", 4, "--steps", 100, *args).stdout)
        assert out["optimizer"] == doc["optimizer"] == (method or "multistart")
        assert out["final_loss"] == doc["final_loss"]
        assert list(out["loss_curve"]) == doc["loss_curve"]
        assert out["survivor"] == doc["survivor"]
