"""Bad input raises ValueError with the command line's one-line message."""

from pathlib import Path

import numpy as np
import pytest

import spheropod
from conftest import cli_error, write_designs


@pytest.fixture
def design_file(tmp_path, centre):
    return write_designs(tmp_path / "centre.json", centre)


def args(design_file, gravity="mars", force_cap="60", steps="10", tau=None):
    a = ["grad", "--design", design_file, "--gravity", gravity, "--force-cap", force_cap, "--steps", steps]
    return a + (["--friction-time", tau] if tau is not None else [])


@pytest.mark.parametrize(
    "kwargs,flags",
    [
        (dict(gravity="vulcan"), dict(gravity="vulcan")),
        (dict(gravity=-1.0), dict(gravity="-1")),
        (dict(gravity=0), dict(gravity="0")),
        (dict(gravity=float("nan")), dict(gravity="NaN")),
        (dict(force_cap=0.0), dict(force_cap="0")),
        (dict(force_cap=-30), dict(force_cap="-30")),
        (dict(force_cap=float("inf")), dict(force_cap="inf")),
        (dict(steps=0), dict(steps="0")),
        (dict(steps=-5), dict(steps="-5")),
        (dict(friction_time=1e-6), dict(tau="0.000001")),
    ],
)
@pytest.mark.parametrize("fn", [spheropod.loss_and_grad, spheropod.simulate])
def test_scalar_arguments(fn, centre, design_file, kwargs, flags):
    call = dict(gravity="mars", force_cap=60.0, steps=10)
    call.update(kwargs)
    with pytest.raises(ValueError) as e:
        fn(centre, **call)
    message = str(e.value)
    expected = cli_error(*args(design_file, **flags))
    if "friction" in message:
        # The flag echoes the text as typed; the reason is the same.
        assert message.split("': ", 1)[1] == expected.split("': ", 1)[1]
    else:
        assert message == expected


def test_environment_names_any_case(centre):
    a = spheropod.loss_and_grad(centre, "MARS", 60, steps=20)
    b = spheropod.loss_and_grad(centre, 3.71, 60, steps=20)
    assert a[0] == b[0]


def test_wrong_width(tmp_path):
    with pytest.raises(ValueError) as e:
        spheropod.loss_and_grad(np.zeros(3), "mars", 60, steps=10)
    path = tmp_path / "short.json"
    path.write_text('{"raw": [0, 0, 0]}')
    assert f"{path}: {e.value}" == cli_error("grad", "--design", path, "--gravity", "mars", "--force-cap", "60")

    with pytest.raises(ValueError) as e:
        spheropod.simulate(np.zeros((2, 5)), "mars", 60, steps=10)
    path.write_text('[{"raw": [0, 0, 0, 0, 0]}, {"raw": [0, 0, 0, 0, 0]}]')
    assert f"{path}: {e.value}" == cli_error("grad", "--design", path, "--gravity", "mars", "--force-cap", "60")


def test_other_shapes():
    for bad in [np.zeros((2, 3, 11)), np.float64(1.0), np.zeros((0, 11))]:
        with pytest.raises(ValueError):
            spheropod.loss_and_grad(bad, "mars", 60, steps=10)
    with pytest.raises(ValueError, match="the design array is empty"):
        spheropod.loss_and_grad(np.zeros((0, 11)), "mars", 60, steps=10)


def test_nan_and_infinity(centre):
    u = np.array([centre, centre])
    u[1, 3] = np.nan
    with pytest.raises(ValueError, match=r"^design 1: raw\[3\] = NaN is not a finite number$"):
        spheropod.loss_and_grad(u, "mars", 60, steps=10)
    v = centre.copy()
    v[0] = np.inf
    with pytest.raises(ValueError, match=r"^raw\[0\] = inf is not a finite number$"):
        spheropod.simulate(v, "mars", 60, steps=10)


def test_theta_out_of_bounds(tmp_path):
    theta = spheropod.to_theta(np.zeros(11))
    theta[0] = 0.5
    with pytest.raises(ValueError) as e:
        spheropod.to_raw(theta)
    path = tmp_path / "theta.json"
    path.write_text('{"theta": [%s]}' % ", ".join(repr(float(t)) for t in theta))
    assert f"{path}: {e.value}" == cli_error("grad", "--design", path, "--gravity", "mars", "--force-cap", "60")


def test_not_convertible():
    with pytest.raises((ValueError, TypeError)):
        spheropod.loss_and_grad([["a"] * 11], "mars", 60, steps=10)


def test_optimize_arguments():
    with pytest.raises(ValueError, match="unknown optimizer 'lbfgs'"):
        spheropod.optimize("mars", 60, 0, "lbfgs")
    with pytest.raises(ValueError, match="unknown environment 'vulcan'"):
        spheropod.optimize("vulcan", 60, 0)
    with pytest.raises(ValueError, match="must be at least 1"):
        spheropod.optimize("mars", 60, 0, steps=0)
    with pytest.raises(ValueError, match="force cap must be"):
        spheropod.optimize("mars", -1, 0)


def test_missing_store(tmp_path):
    with pytest.raises(ValueError, match="no such store"):
        spheropod.read_store(tmp_path / "none.sqlite")
