"""Issue 21: a random fuzz test of the Python boundary (Python's `random`, a fixed seed).

Each case calls a public function with every argument valid but one (or, in the second test,
several) replaced by a hostile value: numbers of every Python and numpy type and size, odd
objects, strings with control characters, line separators, bidirectional controls and lone
surrogates, design arrays of odd shapes, element types and values. What must hold: nothing
but ValueError or TypeError is raised, and its message is one short clean line naming the
argument; a value that is taken gives finite results of the right shape.

The Rust side of the same boundary (`spheropod::arguments`) has its own property test,
tests/fuzz.rs. SPHEROPOD_FUZZ_CASES sets the cases per function (default 150).
"""

import math
import os
import random
import re
from fractions import Fraction

import numpy as np
import pytest

import spheropod

CASES = int(os.environ.get("SPHEROPOD_FUZZ_CASES", "150"))

#: Characters that break a line for str.splitlines or a terminal, or reorder it on screen.
RAW_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def check_message(e, names):
    """`e`'s message is one clean short line that names one of `names`."""
    message = str(e)
    assert message, repr(e)
    assert len(message.splitlines()) == 1, repr(message)
    assert not RAW_CONTROL.search(message), repr(message)
    assert max((len(run) for run in re.findall(r"\d+", message)), default=0) <= 64, repr(message)
    assert len(message) <= 600, (len(message), message[:200])
    assert any(n in message for n in names), f"none of {names} in {message!r}"


def hostile_number(rng):
    """A number or a number-like object of an odd type or size."""
    choices = [
        lambda: rng.choice([0, -1, 1, 2**31, 2**63, 2**64, -(2**63) - 1, 10**25, 10**400, -(10**400), 2**5000, -(2**20000)]),
        lambda: rng.choice([0.0, -0.0, math.nan, math.inf, -math.inf, 1e-300, -1e-300, 5e-324, 1e300, 1.7976931348623157e308]),
        lambda: rng.uniform(-1e6, 1e6),
        lambda: struct_float(rng),
        lambda: rng.choice([np.float32(3.5), np.float16(60), np.int8(-5), np.uint64(2**64 - 1), np.int64(-(2**63)), np.float64(np.nan)]),
        lambda: rng.choice([Fraction(1, 3), Fraction(10**400, 3), Fraction(-(10**400)), Fraction(60)]),
        lambda: rng.choice([True, False, np.bool_(True), 1j, np.complex128(2 + 0j), None, "60", b"60", [60], (60,), np.array(60.0), np.array([1.0, 2.0]), {}, object()]),
    ]
    return rng.choice(choices)()


def struct_float(rng):
    """Any float64 bit pattern."""
    return float(np.frombuffer(rng.getrandbits(64).to_bytes(8, "little"), dtype=np.float64)[0])


def hostile_text(rng):
    alphabet = "ab1.-e \x00\x01\x1b\n\r\t\x0b\x0c\x1c\x85\xa0\u2028\u2029\u200e\u202e\u2066\ufeff\udc80é"
    choices = [
        lambda: "".join(rng.choice(alphabet) for _ in range(rng.randrange(0, 12))),
        lambda: rng.choice(["", " ", "MARS", " moon ", "pluto", "g2.5", "Spec", "LANES", "Adam", "x" * 5000, "9" * 500, "1e-300", "1" * 70 + "x"]),
        lambda: rng.choice([None, 5, 1.5, b"lanes", ["spec"], True]),
    ]
    return rng.choice(choices)()


def hostile_designs(rng):
    """A design array (or something passed as one) of odd shape, type or values."""
    values = [0.0, 0.5, -3.0, math.nan, math.inf, -math.inf, 1e300, -1e308, 5e-324, 1e-300, 30.0]
    n = rng.choice([1, 2, 3])

    def row(width=11):
        return [rng.choice(values) for _ in range(width)]

    choices = [
        lambda: np.array([row() for _ in range(n)]),
        lambda: np.array(row()),
        lambda: np.zeros(rng.choice([(0, 11), (2, 5), (5,), (2, 3, 11), (11, 2), ()])),
        lambda: [row() for _ in range(n)],
        lambda: [row(), row(rng.choice([3, 10, 12]))],
        lambda: [row()[:10] + [rng.choice([True, 10**400, None, "1.5", b"1", 1j, Fraction(1, 3), np.float32(2)])]],
        lambda: np.array([row()], dtype=object),
        lambda: np.array([row()]).astype(rng.choice([np.float32, np.int64, np.complex128, bool, str, "datetime64[s]"])),
        lambda: np.asfortranarray(np.array([row() for _ in range(3)])),
        lambda: np.array([row() for _ in range(4)])[::2],
        lambda: rng.choice([None, 5, "designs", {"raw": row()}, object()]),
    ]
    with np.errstate(invalid="ignore", over="ignore"):  # the casts to integers and float32
        return rng.choice(choices)()


def check_results(out, n):
    loss = out[0] if isinstance(out, tuple) else out["loss"]
    assert loss.shape == (n,)
    if isinstance(out, tuple):
        assert out[1].shape == (n, 11)


#: The arguments of loss_and_grad and simulate, a valid value of each, a generator of hostile
#: ones, and the words that name each in a message (the argument or its flag).
SCENARIO = {
    "designs": (None, hostile_designs, ["designs", "raw", "design "]),
    "gravity": ("mars", lambda rng: hostile_text(rng) if rng.random() < 0.4 else hostile_number(rng), ["gravity"]),
    "force_cap": (60.0, hostile_number, ["force_cap", "--force-cap"]),
    "steps": (3, hostile_number, ["steps"]),
    "friction_time": (None, hostile_number, ["friction_time", "--friction-time"]),
    "engine": ("lanes", hostile_text, ["engine"]),
    "model": ("spec", hostile_text, ["model"]),
    "controller": ("cpg", hostile_text, ["controller"]),
}


def design_count(designs):
    a = np.asarray(designs, dtype=float)
    return 1 if a.ndim == 1 else a.shape[0]


@pytest.mark.parametrize("fn", [spheropod.loss_and_grad, spheropod.simulate])
def test_one_hostile_argument_is_refused_by_name_or_taken(fn, centre):
    rng = random.Random(f"scenario {fn.__name__}")
    for _ in range(CASES):
        name = rng.choice(list(SCENARIO))
        call = {k: v[0] for k, v in SCENARIO.items()}
        call["designs"] = np.array([centre])
        call[name] = SCENARIO[name][1](rng)
        try:
            out = fn(**call)
        except (ValueError, TypeError) as e:
            check_message(e, SCENARIO[name][2])
        else:
            check_results(out, design_count(call["designs"]))


OPTIMIZE = {
    "gravity": ("moon", lambda rng: hostile_text(rng) if rng.random() < 0.4 else hostile_number(rng), ["gravity"]),
    "force_cap": (30.0, hostile_number, ["force_cap", "--force-cap"]),
    "seed": (0, hostile_number, ["seed"]),
    "method": ("random", hostile_text, ["method", "--optimizer"]),
    "iters": (2, hostile_number, ["iters"]),
    "steps": (2, hostile_number, ["steps"]),
    "budget": (None, hostile_number, ["budget"]),
    "final_design": ("last", hostile_text, ["final_design", "--final-design"]),
    "grad_clip": (None, hostile_number, ["grad_clip", "--grad-clip"]),
    "study_seed": (0, hostile_number, ["study_seed", "--study-seed"]),
    "friction_time": (None, hostile_number, ["friction_time", "--friction-time"]),
    "engine": ("lanes", hostile_text, ["engine"]),
    "model": ("spec", hostile_text, ["model"]),
    "controller": ("cpg", hostile_text, ["controller"]),
}


def test_one_hostile_optimize_argument_is_refused_by_name_or_taken():
    rng = random.Random("optimize")
    for _ in range(CASES):
        name = rng.choice(list(OPTIMIZE))
        call = {k: v[0] for k, v in OPTIMIZE.items()}
        call[name] = OPTIMIZE[name][1](rng)
        if name == "steps" and isinstance(call["steps"], int) and 2 < call["steps"]:
            call["iters"] = 1  # a long horizon that is taken runs one iteration only
        if name == "budget":
            call["method"] = "random"
        try:
            out = spheropod.optimize(**call)
        except (ValueError, TypeError) as e:
            check_message(e, OPTIMIZE[name][2])
        else:
            assert out["status"] in ("done", "failed") and len(out["design_raw"]) == 11


@pytest.mark.parametrize("fn,name", [(spheropod.to_theta, "raw"), (spheropod.to_raw, "theta")])
def test_hostile_design_arrays_in_conversions(fn, name):
    rng = random.Random(f"conversion {name}")
    for _ in range(CASES):
        designs = hostile_designs(rng)
        try:
            out = fn(designs)
        except (ValueError, TypeError) as e:
            check_message(e, [name, "design "])
        else:
            assert np.isfinite(out).all(), (designs, out)


@pytest.mark.parametrize("fn", [spheropod.loss_and_grad, spheropod.simulate])
def test_many_hostile_arguments_raise_only_value_and_type_errors(fn):
    rng = random.Random(f"many {fn.__name__}")
    for _ in range(CASES):
        call = {k: (v[1](rng) if rng.random() < 0.5 else v[0]) for k, v in SCENARIO.items()}
        if call["designs"] is None:
            call["designs"] = np.zeros(11)
        try:
            fn(**call)
        except (ValueError, TypeError) as e:
            check_message(e, [w for v in SCENARIO.values() for w in v[2]])


def hostile_bounds(rng):
    """A `bounds=` argument of odd keys, shapes, types and values."""
    names = list(spheropod.BOUNDS) + ["phi_FR", "r_x", "", "R_B", "r_b\x00"]
    ends = [0.001, 0.0009, 0.05, 0.2, 0.35, 1e-300, 5e-324, -0.1, math.nan, math.inf, 10.0, 1000.0, 2e3]

    def interval():
        return rng.choice([
            lambda: (rng.choice(ends), rng.choice(ends)),
            lambda: (0.05, 0.3),
            lambda: [rng.choice(ends), rng.choice(ends)],
            lambda: (rng.choice(ends),),
            lambda: (0.05, 0.2, 0.3),
            lambda: hostile_number(rng),
            lambda: ("0.05", "0.3"),
            lambda: (hostile_number(rng), 0.3),
        ])()

    choices = [
        lambda: {rng.choice(names): interval() for _ in range(rng.randrange(1, 4))},
        lambda: {rng.choice(list(spheropod.BOUNDS)): (0.05, 0.3)},
        lambda: rng.choice([[], (0.05, 0.3), "r_b=0.1,0.2", 5, object(), {1: (0.1, 0.2)}, {None: (0.1, 0.2)}]),
    ]
    return rng.choice(choices)()


def world_value(rng, keyword):
    """A hostile number, or one the bounds may take: 0.1 to 10 times SPEC's value (a slope in
    degrees, from -80 to 80), where the explicit step may be unstable and must be refused."""
    if rng.random() < 0.5:
        return hostile_number(rng)
    spec = spheropod.WORLD_FIELDS[keyword]
    if keyword == "slope":
        return rng.uniform(-80.0, 80.0)
    return spec * 10 ** rng.uniform(-1.0, 1.0)


@pytest.mark.parametrize("fn", [spheropod.loss_and_grad, spheropod.simulate, spheropod.grad_world])
def test_one_hostile_world_keyword_or_bound_is_refused_by_name_or_taken(fn, centre):
    # Issue 35, point 4: each world keyword and `bounds=` given a hostile value, or a plausible
    # one inside or outside its bounds. A refusal names the keyword, its flag or (an unstable
    # run, refused as the command line refuses it) the design; a run that is taken has finite
    # numbers only.
    rng = random.Random(f"world {fn.__name__}")
    for _ in range(CASES):
        if rng.random() < 0.25:
            world = {"bounds": hostile_bounds(rng)}
            names = ["bounds", "--bound", *spheropod.BOUNDS, "design "]
        else:
            keyword = rng.choice(list(spheropod.WORLD_FIELDS))
            world = {keyword: world_value(rng, keyword)}
            names = [keyword, "--" + keyword.replace("_", "-"), "design "]
        try:
            out = fn(np.array([centre]), "mars", 60, steps=3, **world)
        except (ValueError, TypeError) as e:
            check_message(e, names)
        else:
            values = list(out) if isinstance(out, tuple) else [v for v in out.values() if isinstance(v, np.ndarray) and v.dtype == float]
            assert all(np.isfinite(v).all() for v in values), (world, out)
