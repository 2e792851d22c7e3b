"""The settings the command line takes: model= wherever it takes --model, and its bounds."""

import json

import numpy as np
import pytest

import spheropod
from conftest import cli_error, run_cli, write_designs

STEPS = 40


def test_rigid_evaluation_is_the_clis_and_not_specs(tmp_path, centre):
    path = write_designs(tmp_path / "centre.json", centre)
    args = ["--design", path, "--gravity", "mars", "--force-cap", 60, "--steps", STEPS, "--json"]
    grad = json.loads(run_cli("grad", *args, "--model", "rigid").stdout)
    sim = json.loads(run_cli("simulate", *args, "--model", "rigid").stdout)
    assert grad["model"] == "rigid"

    loss, g = spheropod.loss_and_grad(centre, "mars", 60, steps=STEPS, model="rigid")
    s = spheropod.simulate(centre, "mars", 60, steps=STEPS, model="rigid")
    assert loss[0] == grad["loss"] == s["loss"][0] == sim["loss"]
    assert list(g[0]) == grad["grad_raw"]
    for name, v in sim["terms"].items():
        assert v == s[name][0], name
    assert list(s["masses"][0]) == sim["masses"]

    spec_loss, spec_grad = spheropod.loss_and_grad(centre, "mars", 60, steps=STEPS)
    assert spheropod.loss_and_grad(centre, "mars", 60, steps=STEPS, model="spec")[0][0] == spec_loss[0]
    assert spec_loss[0] != loss[0] and not np.array_equal(spec_grad, g)


def test_rigid_trial_is_the_clis():
    out = spheropod.optimize("moon", 60, 0, "adam", iters=2, steps=STEPS, model="rigid")
    doc = json.loads(
        run_cli("optimize", "--gravity", "moon", "--force-cap", 60, "--seed", 0, "--optimizer", "adam", "--iters", 2, "--steps", STEPS, "--model", "rigid").stdout
    )
    assert doc["model"] == "rigid"
    assert out["final_loss"] == doc["final_loss"]
    assert list(out["loss_curve"]) == doc["loss_curve"]
    spec = spheropod.optimize("moon", 60, 0, "adam", iters=2, steps=STEPS)
    assert spec["final_loss"] != out["final_loss"]


@pytest.mark.parametrize("fn", [spheropod.loss_and_grad, spheropod.simulate])
def test_an_unknown_model_is_refused_as_by_the_cli(tmp_path, centre, fn):
    path = write_designs(tmp_path / "centre.json", centre)
    with pytest.raises(ValueError) as e:
        fn(centre, "mars", 60, steps=STEPS, model="point")
    assert str(e.value) == cli_error("grad", "--design", path, "--gravity", "mars", "--force-cap", 60, "--model", "point")


@pytest.mark.parametrize(
    "kwargs,flags",
    [
        (dict(budget=2e6), ["--budget", "2000000"]),
        (dict(budget=0.5), ["--budget", "0.5"]),
        (dict(iters=100001), ["--iters", "100001"]),
        (dict(steps=100001), ["--steps", "100001"]),
        (dict(grad_clip=0.0), ["--grad-clip", "0"]),
        (dict(study_seed=-1), ["--study-seed=-1"]),
        (dict(model="point"), ["--model", "point"]),
    ],
)
def test_optimize_has_the_clis_bounds(kwargs, flags):
    with pytest.raises(ValueError) as e:
        spheropod.optimize("mars", 60, 0, **kwargs)
    assert str(e.value) == cli_error("optimize", "--gravity", "mars", "--force-cap", 60, "--seed", 0, *flags)


def test_the_budget_bound_is_checked_before_any_work():
    # A million forward passes is within the bound (hours of work), so only the refusal may be quick:
    # it comes back before a single rollout of the full horizon could have run.
    import time

    started = time.perf_counter()
    with pytest.raises(ValueError, match="budget must be a number of forward passes from 1 to 1000000"):
        spheropod.optimize("mars", 60, 0, budget=1e6 + 1)
    assert time.perf_counter() - started < 0.5


@pytest.mark.parametrize("controller", ["posture", "traction"])
def test_controller_is_the_clis_and_needs_the_rigid_model(tmp_path, centre, controller):
    """controller= wherever the command line takes --controller (docs/RIGID.md §14, §16)."""
    path = write_designs(tmp_path / "centre.json", centre)
    args = ["--design", path, "--gravity", "earth", "--force-cap", 60, "--steps", STEPS, "--json"]
    grad = json.loads(run_cli("grad", *args, "--model", "rigid", "--controller", controller).stdout)
    assert grad["controller"] == controller
    loss, g = spheropod.loss_and_grad(centre, "earth", 60, steps=STEPS, model="rigid", controller=controller)
    s = spheropod.simulate(centre, "earth", 60, steps=STEPS, model="rigid", controller=controller)
    assert loss[0] == grad["loss"] == s["loss"][0]
    assert list(g[0]) == grad["grad_raw"]
    cpg = spheropod.loss_and_grad(centre, "earth", 60, steps=STEPS, model="rigid")[0][0]
    assert cpg != loss[0]
    out = spheropod.optimize("moon", 60, 0, "adam", iters=2, steps=STEPS, model="rigid", controller=controller)
    doc = json.loads(
        run_cli(
            "optimize", "--gravity", "moon", "--force-cap", 60, "--seed", 0, "--optimizer", "adam", "--iters", 2,
            "--steps", STEPS, "--model", "rigid", "--controller", controller,
        ).stdout
    )
    assert doc["controller"] == controller and out["final_loss"] == doc["final_loss"]
    for call in (
        lambda: spheropod.loss_and_grad(centre, "earth", 60, steps=STEPS, controller=controller),
        lambda: spheropod.optimize("moon", 60, 0, "adam", iters=2, steps=STEPS, controller=controller),
    ):
        with pytest.raises(ValueError, match=controller):
            call()
    with pytest.raises(ValueError, match="controller"):
        spheropod.simulate(centre, "earth", 60, steps=STEPS, model="rigid", controller="reflex")


WORLD = dict(slope=12.0, mu=0.6, total_mass=20.0, density_ratio=2.0)
WORLD_FLAGS = ["--slope", 12, "--mu", 0.6, "--total-mass", 20, "--density-ratio", 2]


@pytest.mark.parametrize("model", ["spec", "rigid"])
def test_the_world_is_the_clis(tmp_path, centre, model):
    """slope=, mu=, total_mass=, density_ratio= wherever the command line takes --slope, --mu,
    --total-mass and --density-ratio: the same numbers, and not SPEC's world's."""
    path = write_designs(tmp_path / "centre.json", centre)
    args = ["--design", path, "--gravity", "europa", "--force-cap", 60, "--steps", STEPS, "--json", "--model", model]
    grad = json.loads(run_cli("grad", *args, *WORLD_FLAGS).stdout)
    assert (grad["slope_deg"], grad["mu"], grad["total_mass"], grad["density_ratio"]) == (12.0, 0.6, 20.0, 2.0)
    loss, g = spheropod.loss_and_grad(centre, "europa", 60, steps=STEPS, model=model, **WORLD)
    s = spheropod.simulate(centre, "europa", 60, steps=STEPS, model=model, **WORLD)
    assert loss[0] == grad["loss"] == s["loss"][0]
    assert list(g[0]) == grad["grad_raw"]
    assert abs(s["masses"][0].sum() - 20.0) < 1e-12
    assert spheropod.loss_and_grad(centre, "europa", 60, steps=STEPS, model=model)[0][0] != loss[0]
    out = spheropod.optimize("moon", 60, 0, "adam", iters=2, steps=STEPS, model=model, **WORLD)
    doc = json.loads(
        run_cli(
            "optimize", "--gravity", "moon", "--force-cap", 60, "--seed", 0, "--optimizer", "adam", "--iters", 2,
            "--steps", STEPS, "--model", model, *WORLD_FLAGS,
        ).stdout
    )
    assert doc["slope_deg"] == 12.0 and out["final_loss"] == doc["final_loss"]


@pytest.mark.parametrize(
    "kwargs,flags",
    [
        (dict(slope=90), ["--slope", "90"]),
        (dict(slope=float("nan")), ["--slope", "NaN"]),
        (dict(mu=-0.1), ["--mu", "-0.1"]),
        (dict(total_mass=0), ["--total-mass", "0"]),
        (dict(density_ratio=1e9), ["--density-ratio", "1000000000"]),
    ],
)
def test_the_world_has_the_clis_bounds(tmp_path, centre, kwargs, flags):
    path = write_designs(tmp_path / "centre.json", centre)
    line = cli_error("simulate", "--design", path, "--gravity", "mars", "--force-cap", 60, "--steps", STEPS, *flags)
    for call in (
        lambda: spheropod.simulate(centre, "mars", 60, steps=STEPS, **kwargs),
        lambda: spheropod.loss_and_grad(centre, "mars", 60, steps=STEPS, **kwargs),
        lambda: spheropod.optimize("mars", 60, 0, "adam", iters=1, steps=STEPS, **kwargs),
    ):
        with pytest.raises(ValueError) as e:
            call()
        assert str(e.value) == line
    with pytest.raises(TypeError, match="slope"):
        spheropod.simulate(centre, "mars", 60, steps=STEPS, slope="steep")


def test_every_world_keyword_at_specs_value_is_specs_world(centre):
    """Each keyword of WORLD_FIELDS is taken by every function, and at its SPEC value gives
    SPEC's numbers bit for bit (None too)."""
    base = spheropod.loss_and_grad(centre, "mars", 60, steps=STEPS)
    for keyword, spec in spheropod.WORLD_FIELDS.items():
        for value in (spec, None):
            loss, grad = spheropod.loss_and_grad(centre, "mars", 60, steps=STEPS, **{keyword: value})
            assert loss[0] == base[0][0] and list(grad[0]) == list(base[1][0]), keyword


def test_an_unknown_world_keyword_is_a_type_error(centre):
    for call in (
        lambda: spheropod.simulate(centre, "mars", 60, steps=STEPS, slope_deg=10),
        lambda: spheropod.loss_and_grad(centre, "mars", 60, steps=STEPS, slope_deg=10),
        lambda: spheropod.grad_world(centre, "mars", 60, steps=STEPS, slope_deg=10),
        lambda: spheropod.optimize("mars", 60, 0, "adam", iters=1, steps=STEPS, slope_deg=10),
    ):
        with pytest.raises(TypeError, match="unexpected keyword argument 'slope_deg' \\(the world's keywords are slope, mu"):
            call()


def test_the_world_stub_names_every_world_keyword():
    """The stub's World (the keywords' types) lists exactly WORLD_FIELDS, in its order."""
    import ast
    from pathlib import Path

    stub = ast.parse(Path(spheropod.__file__).with_name("__init__.pyi").read_text())
    world = next(n for n in stub.body if isinstance(n, ast.ClassDef) and n.name == "World")
    keys = [n.target.id for n in world.body if isinstance(n, ast.AnnAssign)]
    assert keys == list(spheropod.WORLD_FIELDS)


@pytest.mark.parametrize("model", ["spec", "rigid"])
def test_grad_world_is_the_clis(tmp_path, centre, model):
    """grad_world gives grad --json's grad_world and loss, in SPEC's world and another."""
    path = write_designs(tmp_path / "centre.json", centre)
    for world, flags in ((dict(), []), (WORLD, WORLD_FLAGS)):
        doc = json.loads(
            run_cli("grad", "--design", path, "--gravity", "mars", "--force-cap", 60, "--steps", STEPS, "--json", "--model", model, *flags).stdout
        )
        w = spheropod.grad_world(centre, "mars", 60, steps=STEPS, model=model, **world)
        assert set(w) == {"loss", "gravity", "slope_deg", "mu"}
        for key in ("gravity", "slope_deg", "mu"):
            assert w[key].shape == (1,) and w[key][0] == doc["grad_world"][key], key
        assert abs(w["loss"][0] - doc["loss"]) <= 1e-12 * max(1.0, abs(doc["loss"]))


@pytest.mark.parametrize("model", ["spec", "rigid"])
def test_bounds_are_the_clis(tmp_path, centre, model):
    """bounds= wherever the command line takes --bound: the same numbers; to_theta and to_raw
    map within them; a bad interval has the command line's message."""
    path = write_designs(tmp_path / "centre.json", centre)
    bounds = {"r_b": (0.15, 0.35), "A": (0.0, 0.3)}
    flags = ["--bound", "r_b=0.15,0.35", "--bound", "A=0,0.3"]
    doc = json.loads(
        run_cli("grad", "--design", path, "--gravity", "mars", "--force-cap", 60, "--steps", STEPS, "--json", "--model", model, *flags).stdout
    )
    loss, g = spheropod.loss_and_grad(centre, "mars", 60, steps=STEPS, model=model, bounds=bounds)
    assert loss[0] == doc["loss"] and list(g[0]) == doc["grad_raw"]
    assert spheropod.simulate(centre, "mars", 60, steps=STEPS, model=model, bounds=bounds)["loss"][0] == doc["loss"]
    theta = spheropod.to_theta(centre, bounds=bounds)
    assert list(theta) == doc["theta"] and abs(theta[4] - 0.25) < 1e-15
    assert np.allclose(spheropod.to_raw(theta, bounds=bounds), centre, rtol=0, atol=1e-12)
    line = cli_error("simulate", "--design", path, "--gravity", "mars", "--force-cap", 60, "--steps", STEPS, "--bound", "r_b=0.3,0.2")
    with pytest.raises(ValueError) as e:
        spheropod.simulate(centre, "mars", 60, steps=STEPS, bounds={"r_b": (0.3, 0.2)})
    assert str(e.value) == line
    with pytest.raises(TypeError, match="pair"):
        spheropod.simulate(centre, "mars", 60, steps=STEPS, bounds={"r_b": 0.3})
