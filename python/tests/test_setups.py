"""Issue 35 (third round), the Python package's own defects: what a trial ran under is
returned, grad_world's loss is loss_and_grad's, Ctrl-C is answered within one chunk's work
whatever the horizon, and a run whose numbers are not finite is refused."""

import numpy as np
import pytest

import spheropod
from conftest import run_cli
from test_robustness import seconds_to_interrupt


def test_read_store_tells_stores_of_different_worlds_apart(tmp_path):
    # Two stores of the same environments, one on SPEC's world and one on a terrain's: before
    # the fix their rows had the same columns and the same values but the results.
    spec, terrain = tmp_path / "spec.sqlite", tmp_path / "terrain.sqlite"
    tiny = ["--envs", "moon", "--caps", "60", "--seeds", "1", "--iters", "2", "--steps", "40"]
    run_cli("study", "--db", spec, *tiny)
    run_cli("study", "--db", terrain, *tiny, "--model", "rigid", "--controller", "traction", "--slope", "10", "--mu", "0.5",
            "--bound", "r_b=0.15,0.28")
    for path, model, controller, slope, mu, r_b in [(spec, "spec", "cpg", 25.0, 0.9, (0.10, 0.30)),
                                                     (terrain, "rigid", "traction", 10.0, 0.5, (0.15, 0.28))]:
        rows = spheropod.read_store(path)
        row = rows.iloc[0] if hasattr(rows, "iloc") else rows[0]
        assert (row["model"], row["controller"]) == (model, controller), path
        assert row["world"]["slope"] == slope and row["world"]["mu"] == mu, row["world"]
        assert set(row["world"]) == set(spheropod.WORLD_FIELDS), sorted(row["world"])
        assert row["bounds"]["r_b"] == r_b and set(row["bounds"]) == set(spheropod.BOUNDS)


def test_read_store_has_the_setup_columns_when_empty(tmp_path):
    path = tmp_path / "empty.sqlite"
    run_cli("study", "--db", path, "--envs", "moon", "--caps", "60", "--seeds", "1", "--iters", "2", "--steps", "40",
            "--shard", "2/2")
    df = spheropod.read_store(path)
    if hasattr(df, "columns"):
        assert {"model", "controller", "world", "bounds"} <= set(df.columns)


def test_optimize_returns_what_the_trial_ran_under():
    r = spheropod.optimize("moon", 120, 1, "adam", iters=2, steps=40, model="rigid", controller="posture", mu=0.6,
                           bounds={"s_x": (0.2, 0.35)})
    assert (r["model"], r["controller"]) == ("rigid", "posture")
    assert r["world"]["mu"] == 0.6 and r["world"]["slope"] == 25.0
    assert r["bounds"]["s_x"] == (0.2, 0.35) and r["bounds"]["r_b"] == (0.10, 0.30)
    plain = spheropod.optimize("moon", 120, 1, "adam", iters=2, steps=40)
    assert (plain["model"], plain["controller"]) == ("spec", "cpg")
    assert plain["world"] == {k: v for k, v in spheropod.WORLD_FIELDS.items()}


@pytest.mark.parametrize("model,controller", [("spec", "cpg"), ("rigid", "cpg"), ("rigid", "posture"), ("rigid", "traction")])
def test_grad_worlds_loss_is_loss_and_grads_to_the_bit(model, controller):
    rng = np.random.default_rng(35)
    designs = rng.normal(size=(9, 11))
    kw = dict(steps=300, model=model, controller=controller)
    world = spheropod.grad_world(designs, "mars", 60, **kw)
    loss, _ = spheropod.loss_and_grad(designs, "mars", 60, **kw)
    assert np.array_equal(world["loss"].view(np.int64), loss.view(np.int64)), world["loss"] - loss
    assert np.array_equal(spheropod.simulate(designs, "mars", 60, **kw)["loss"].view(np.int64), loss.view(np.int64))


def test_ctrl_c_interrupts_grad_world_at_a_long_horizon_promptly():
    # Before the fix signals were looked at every 256 designs: 512 designs of a long horizon
    # held Ctrl-C for 111 s. Now within one chunk's work (a lane batch, or one design of the
    # dual-number pass).
    call = 'spheropod.grad_world(np.zeros((512, 11)), "earth", 60, steps=20_000, model="rigid", controller="posture")'
    assert seconds_to_interrupt(call) < 6.0


@pytest.mark.parametrize("fn", ["loss_and_grad", "grad_world"])
def test_a_run_whose_numbers_are_not_finite_is_refused(fn, centre):
    # The world of issue 35 where the explicit step is unstable for the centre design: its
    # loss is finite and its gradient is not. The command line refuses it with exit 2; Python
    # returned the NaNs with no error.
    unstable = dict(h_ref=0.1, contact_stiffness=5228)
    with pytest.raises(ValueError, match=r"^design 0: .+ is .+: the explicit step is unstable for this design in this world .+ and none is returned$"):
        getattr(spheropod, fn)(np.stack([centre]), "earth", 30, **unstable)
    # The same designs in SPEC's world are answered.
    getattr(spheropod, fn)(np.stack([centre]), "earth", 30)
