"""The fixed names and shapes of the API."""

import numpy as np
import pytest

import spheropod


def test_constants():
    assert spheropod.PARAM_NAMES[0] == "r_FL" and len(spheropod.PARAM_NAMES) == 11
    assert spheropod.BOUNDS["r_b"] == (0.10, 0.30) and len(spheropod.BOUNDS) == 8
    assert spheropod.ENVIRONMENTS["Mars"] == 3.71 and len(spheropod.ENVIRONMENTS) == 9
    assert spheropod.DESTINATIONS["Europa"] == 1.315 and len(spheropod.DESTINATIONS) == 7
    assert not set(spheropod.DESTINATIONS) & set(spheropod.ENVIRONMENTS)
    assert spheropod.LANE_WIDTH >= 4


def test_theta_round_trip():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(5, 11))
    theta = spheropod.to_theta(u)
    assert theta.shape == (5, 11)
    for j, (name, (lo, hi)) in enumerate(spheropod.BOUNDS.items()):
        assert spheropod.PARAM_NAMES[j] == name
        assert np.all((theta[:, j] > lo) & (theta[:, j] < hi))
    assert np.array_equal(theta[:, 8:], u[:, 8:])
    assert np.allclose(spheropod.to_raw(theta), u, atol=1e-9)
    assert spheropod.to_theta(u[0]).shape == (11,)
    assert spheropod.to_raw(theta[0]).shape == (11,)


def test_shapes_and_input_kinds(centre):
    loss, grad = spheropod.loss_and_grad(centre, "mars", 60, steps=50)
    assert loss.shape == (1,) and grad.shape == (1, 11) and loss.dtype == np.float64
    for variant in [list(centre), tuple(centre), np.asfortranarray(np.array([centre, centre])), np.array([centre, centre, centre])[::2]]:
        l2, g2 = spheropod.loss_and_grad(variant, "mars", 60, steps=50)
        assert l2[0] == loss[0] and np.array_equal(g2[0], grad[0])
    ints = np.zeros((2, 11), dtype=np.int32)
    assert spheropod.loss_and_grad(ints, 3.71, 60, steps=50)[0].shape == (2,)
    s = spheropod.simulate(np.array([centre] * 3), "mars", 60, steps=50)
    assert s["loss"].shape == (3,) and s["leg_contact_frac"].shape == (3, 4)
    assert s["survivor"].dtype == bool and len(s["survivor_reasons"]) == 3


def test_destinations_by_name(centre):
    loss, grad = spheropod.loss_and_grad(centre, "Europa", 60, steps=50)
    by_number = spheropod.loss_and_grad(centre, 1.315, 60, steps=50)
    assert loss[0] == by_number[0][0] and np.array_equal(grad, by_number[1])
    named, numbered = (spheropod.optimize(g, 60, 0, budget=12, steps=60) for g in ("IO", 1.796))
    assert named["final_loss"] == numbered["final_loss"]


@pytest.mark.parametrize("method", ["adam", "sgd", "random", "cmaes", "multistart"])
def test_optimize_every_method(method):
    r = spheropod.optimize("moon", 120, 1, method, budget=12, steps=60)
    assert r["optimizer"] == method and r["status"] == "done"
    assert r["initial_raw"].shape == (11,) and r["best_raw"].shape == (11,)
    assert np.array_equal(r["design_theta"], spheropod.to_theta(r["design_raw"]))
    assert isinstance(r["survivor"], bool) and isinstance(r["survivor_reasons"], list)
    assert r["loss_curve"].ndim == 1 and r["best_curve"].shape[1] == 2
    assert r["budget_spent"] <= 12 + 1e-9


def test_read_store(study_store):
    df = spheropod.read_store(study_store)
    assert len(df) == 2
    assert set(df["environment"]) == {"Moon", "Earth"}
    for col in ["gravity", "force_cap", "seed", "survivor", "final_loss", "d_x", "design_raw", "loss_curve"]:
        assert col in df.columns
    assert df["survivor"].dtype == bool


def test_read_store_without_pandas(study_store, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pandas(name, *a, **k):
        if name == "pandas":
            raise ImportError("no pandas")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    rows = spheropod.read_store(study_store)
    assert isinstance(rows, list) and isinstance(rows[0], dict) and len(rows) == 2


def test_python_dash_m(tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "spheropod", "--version"], capture_output=True, text=True)
    assert p.returncode == 0 and p.stdout.startswith("spheropod")
    p = subprocess.run([sys.executable, "-m", "spheropod", "simulate", "--gravity", "pluto"], capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.startswith("error: ")


def test_whole_numbers_only(centre):
    with pytest.raises(TypeError):
        spheropod.loss_and_grad(centre, "mars", 60, steps=200.5)
    assert spheropod.loss_and_grad(centre, "mars", 60, steps=np.int64(20))[0].shape == (1,)


def test_stubs_and_docstrings():
    import ast
    from pathlib import Path

    stub = Path(spheropod.__file__).with_name("__init__.pyi")
    names = {n.name for n in ast.parse(stub.read_text()).body if isinstance(n, ast.FunctionDef)}
    names |= {t.id for n in ast.parse(stub.read_text()).body if isinstance(n, ast.AnnAssign) for t in [n.target]}
    assert set(spheropod.__all__) <= names, set(spheropod.__all__) - names
    assert Path(spheropod.__file__).with_name("py.typed").exists()
    for name in spheropod.__all__:
        obj = getattr(spheropod, name)
        if callable(obj):
            assert obj.__doc__, name


def test_read_store_only_reads(study_store, tmp_path):
    """A copy of the store on a read-only file in a read-only folder reads, and nothing is
    created beside it (no -wal, -shm or .lock) and no byte of it changes."""
    import os
    import shutil
    import stat

    folder = tmp_path / "ro"
    folder.mkdir()
    copy = folder / "store.sqlite"
    shutil.copyfile(study_store, copy)
    before = copy.read_bytes()
    os.chmod(copy, stat.S_IRUSR | stat.S_IRGRP | stat.S_IROTH)
    os.chmod(folder, stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP | stat.S_IROTH | stat.S_IXOTH)
    try:
        rows = spheropod.read_store(copy)
        assert len(rows) == 2
        assert sorted(os.listdir(folder)) == ["store.sqlite"]
        assert copy.read_bytes() == before
    finally:
        os.chmod(folder, stat.S_IRWXU)
        os.chmod(copy, stat.S_IRUSR | stat.S_IWUSR)
