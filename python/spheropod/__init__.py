"""spheropod from Python: numpy in, numpy out.

Differentiable co-design of 12 kg five-sphere legged robots across planetary gravity. The
simulator, its exact adjoint and the optimisation methods are the Rust library's; this package
calls them without the GIL, over all cores and SIMD lanes, and returns numpy arrays whose
numbers are bit-identical to the command line's (``spheropod simulate --json`` and
``spheropod grad --json``).

Designs are raw vectors ``u`` of 11 numbers in SPEC order (``PARAM_NAMES``): the eight
morphology entries map to physical values through ``theta = lo + (hi - lo)(tanh u + 1)/2``
(``BOUNDS``), the three phases are taken as they are. ``to_theta`` and ``to_raw`` convert.

Bad input raises ``ValueError`` with the one-line message the command line prints for it
(without its ``error:`` prefix and its ``(see 'spheropod --help')`` hint).

See docs/PYTHON.md.
"""

from __future__ import annotations

import json
import numbers
import operator
import os
from typing import Any, Dict, List, Optional, Union

import numpy as np

from . import _spheropod

__all__ = [
    "BOUNDS",
    "DESTINATIONS",
    "ENVIRONMENTS",
    "FORCE_CAPS",
    "LANE_WIDTH",
    "PARAM_NAMES",
    "WORLD_FIELDS",
    "grad_world",
    "lanes",
    "loss_and_grad",
    "main",
    "optimize",
    "read_store",
    "set_lanes",
    "simulate",
    "to_raw",
    "to_theta",
]

__version__: str = _spheropod.VERSION

#: Parameter names in SPEC order: r_FL, r_FR, r_BL, r_BR, r_b, s_x, s_y, A, phi_FR, phi_BL, phi_BR.
PARAM_NAMES: "tuple[str, ...]" = tuple(_spheropod.PARAM_NAMES)
#: Bounds ``(lo, hi)`` of the eight bounded (morphology) parameters, by name; the phases are unbounded.
BOUNDS: Dict[str, "tuple[float, float]"] = dict(_spheropod.BOUNDS)
#: The nine environments of SPEC 10, name -> gravity in m/s², in increasing gravity.
ENVIRONMENTS: Dict[str, float] = dict(_spheropod.ENVIRONMENTS)
#: The named destinations beyond them (Enceladus ... Mercury), name -> gravity in m/s², in
#: increasing gravity; ``gravity`` takes their names too (docs/MODEL.md §10.1 gives the sources).
DESTINATIONS: Dict[str, float] = dict(_spheropod.DESTINATIONS)
#: The force caps of the study, N/kg.
FORCE_CAPS: "tuple[float, ...]" = tuple(_spheropod.FORCE_CAPS)
#: Designs evaluated together in SIMD lanes on this machine (batches are split in chunks of it).
LANE_WIDTH: int = _spheropod.LANE_WIDTH

#: The world's keyword arguments (the world, the robot and the task beyond gravity and the
#: force cap), keyword -> SPEC's value, in the order of the flags: ``slope`` (degrees), ``mu``,
#: ``total_mass`` (kg), ``density_ratio``, ``kp`` (N/m), ``kd`` (N·s/m), ``h_ref`` (m), ...
WORLD_FIELDS: Dict[str, float] = dict(_spheropod.WORLD_FIELDS)

Gravity = Union[float, str]


def _matrix(x: Any, name: str = "designs") -> np.ndarray:
    """``x`` as a C-contiguous float64 array (no copy when it already is one). An array of
    booleans, complex numbers, dates, times, bytes or strings, and an object array or a list
    holding anything but real numbers (a bool among numbers, None, a str), is a TypeError
    naming ``name``; rows of different lengths and a number beyond the range of a float are a
    ValueError naming it."""
    try:
        a = np.asarray(x)
    except ValueError as e:  # rows of different lengths
        raise ValueError(f"{name} must be an array of shape (n, 11) or (11,), got {_one_line(e)}") from None
    if a.dtype.kind not in "fiuO":
        raise TypeError(f"{name} must be an array of real numbers, got an array of {_KINDS.get(a.dtype.kind, a.dtype.name)}")
    if a.dtype.kind == "O" or isinstance(x, (list, tuple)):
        # numpy takes a bool among numbers as 0 or 1, None as NaN, and "1.5" in an object array as 1.5.
        for t in set(map(type, (a if a.dtype.kind == "O" else np.array(x, dtype=object)).flat)):
            if issubclass(t, (bool, np.bool_)) or not issubclass(t, numbers.Real):
                raise TypeError(f"{name} must be an array of real numbers, got an element of type {t.__name__}")
    # The shape before any copy (a broadcast view of 10**7 rows is 880 MB once converted).
    _spheropod.check_shape(a.shape, "theta" if name == "theta" else "raw")
    try:
        return np.ascontiguousarray(a, dtype=np.float64)
    except OverflowError:
        raise ValueError(f"{name} holds a number beyond the range of a float (about ±1.8e308)") from None


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())


_KINDS = {"b": "bool", "c": "complex", "M": "datetime64", "m": "timedelta64", "S": "bytes", "U": "str", "V": "void"}


def _real(x: Any, name: str) -> Union[int, float, str]:
    """A real number: an int (or numpy integer) as an int of any size, which the extension
    reads from its digits (:func:`_whole`); any other (float, numpy float, Fraction, ...) as a
    float. A bool, a complex number, a string or anything else is a TypeError naming ``name``;
    a Fraction beyond the range of a float a ValueError naming it."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(x).__name__}")
    if isinstance(x, numbers.Integral):
        return _whole(operator.index(x))
    try:
        return float(x)
    except OverflowError:
        raise ValueError(f"{name} is beyond the range of a float (about ±1.8e308)") from None


#: Bits of the largest int given to the extension as an int, which writes its digits. Every
#: bound of a setting is below 2**64, and Python writes the digits of an int of more than 4300
#: of them (about 14 000 bits) only after ``sys.set_int_max_str_digits``, in quadratic time.
_MAX_INT_BITS = 4096


def _whole(n: int) -> Union[int, str]:
    """``n`` for the extension to read from its digits, as the command line reads a flag. An
    int of more than ``_MAX_INT_BITS`` bits (beyond every bound) is given as a text in its
    place: its sign and first ``MAX_SHOWN`` digits, then zeros to its length. A message shows
    a text that long by its first ``MAX_SHOWN`` characters and its length, and the digits after
    them change no verdict, so the refusal is the command line's for its digits, word for word
    (``invalid value '1000…0… (5001 characters)' for '--steps <T>': must be at most 100000, ...``)."""
    if n.bit_length() <= _MAX_INT_BITS:
        return n
    digits, count = _leading_digits(abs(n), _spheropod.MAX_SHOWN)
    return ("-" if n < 0 else "") + digits + "0" * (count - len(digits))


def _leading_digits(n: int, k: int) -> "tuple[str, int]":
    """The first ``k`` decimal digits of an int ``n`` of more than ``k`` digits, and how many
    it has, exactly and in time about linear in its size: from the logarithm of its top bits,
    bracketed; when the bracket leaves them in doubt (a run of zeros or nines after the k-th
    digit, as in 10**5000), from a power of ten."""
    import decimal

    shift = max(0, n.bit_length() - 4 * k - 64)  # the top 4k + 64 bits, k digits and more
    top = n >> shift
    with decimal.localcontext() as ctx:
        ctx.prec = 2 * k + 40
        log2 = decimal.Decimal(2).log10()
        margin = decimal.Decimal(10) ** -(k + 20)  # far above the rounding of these steps
        found = set()
        # log10(n) lies in [log10(top), log10(top + 1)] + shift·log10(2); the digit count and
        # the first k digits are monotone in it: the same at both ends, they are n's.
        for end, side in ((top, -margin), (top + 1, margin)):
            log = decimal.Decimal(end).log10() + shift * log2 + side
            count = int(log.to_integral_value(rounding=decimal.ROUND_FLOOR)) + 1
            first = int((decimal.Decimal(10) ** (log - count + k)).to_integral_value(rounding=decimal.ROUND_FLOOR))
            found.add((first, count))
    if len(found) == 1:
        first, count = found.pop()
    else:
        counts = sorted(c for _, c in found)
        count = counts[-1] if n >= 10 ** (counts[-1] - 1) else counts[0]
        first = n // 10 ** (count - k)
    return str(first), count


def _name(x: Any, name: str) -> str:
    """A name (a str); a lone surrogate in it (an undecodable file name's byte) is written as
    its escape, ``\\udc80``; anything else is a TypeError naming ``name``."""
    if not isinstance(x, str):
        raise TypeError(f"{name} must be a str, got {type(x).__name__}")
    return x.encode("utf-8", "backslashreplace").decode("utf-8")


def _friction(friction_time: Optional[float]) -> Optional[Union[int, float, str]]:
    return None if friction_time is None else _real(friction_time, "friction_time")


def _world(function: str, world: Dict[str, Any]) -> Dict[str, Union[int, float, str]]:
    """The world's keyword arguments for the extension: each a real number (``None``: SPEC's
    value, left out), read and bounded there as its flag is (``slope`` as ``--slope``, ``mu`` as
    ``--mu``, ...). A keyword that is not one of :data:`WORLD_FIELDS` is a TypeError, as Python
    gives for an unknown keyword argument."""
    for name in world:
        if name not in WORLD_FIELDS:
            known = ", ".join(WORLD_FIELDS)
            raise TypeError(f"{function}() got an unexpected keyword argument '{name}' (the world's keywords are {known})")
    return {name: _real(x, name) for name, x in world.items() if x is not None}


def _bounds(bounds: Any) -> Optional[Dict[str, "tuple[Union[int, float, str], Union[int, float, str]]"]]:
    """The ``bounds`` keyword for the extension: ``None`` (SPEC's) or a dict of parameter names
    (``PARAM_NAMES``' eight bounded ones) to ``(lo, hi)``, each end a real number, read and
    checked there as ``--bound NAME=LO,HI`` is."""
    if bounds is None:
        return None
    if not isinstance(bounds, dict):
        raise TypeError(f"bounds must be a dict of parameter names to (lo, hi), got {type(bounds).__name__}")
    out = {}
    for name, pair in bounds.items():
        _name(name, "bounds' parameter name")
        if isinstance(pair, (str, bytes)) or not hasattr(pair, "__len__") or len(pair) != 2:
            raise TypeError(f"bounds[{name!r}] must be a pair (lo, hi), got {type(pair).__name__}")
        out[name] = (_real(pair[0], f"bounds[{name!r}] lo"), _real(pair[1], f"bounds[{name!r}] hi"))
    return out


def _int(n: Any, name: str) -> Union[int, str]:
    """A whole number (an int, a numpy integer); a bool or a float such as 200.5 is a
    TypeError naming ``name``."""
    if isinstance(n, (bool, np.bool_)):
        raise TypeError(f"{name} must be an integer, got bool")
    try:
        n = operator.index(n)
    except TypeError:
        raise TypeError(f"{name} must be an integer, got {type(n).__name__}") from None
    return _whole(n)


def _gravity(gravity: Gravity) -> Union[str, int, float]:
    return _name(gravity, "gravity") if isinstance(gravity, str) else _real(gravity, "gravity")


def loss_and_grad(
    designs: Any,
    gravity: Gravity,
    force_cap: float,
    steps: int = 2000,
    friction_time: Optional[float] = None,
    *,
    engine: str = "lanes",
    model: str = "spec",
    controller: str = "cpg",
    bounds: Optional[Dict[str, "tuple[float, float]"]] = None,
    **world: Optional[float],
) -> "tuple[np.ndarray, np.ndarray]":
    """Loss and exact gradient ``dL/du`` (raw space) of every design.

    ``designs``: an array of shape (n, 11) or (11,) of raw vectors, anything float64-convertible.
    ``gravity``: m/s², or an environment name (``"mars"``, ``"Earth"``, ``"g2.5"``, a destination such as ``"europa"``, ...).
    ``force_cap``: a_max in N/kg. ``steps``: control steps T (4 substeps each).
    ``friction_time``: tau_f in s (``None``: SPEC's 0.002). ``engine``: ``"lanes"`` or ``"scalar"``
    (same numbers bit for bit). ``model``: ``"spec"`` (SPEC's point masses) or ``"rigid"``
    (docs/RIGID.md), as ``--model``; both models run on both engines. ``controller``:
    ``"cpg"`` (SPEC's open-loop CPG), ``"posture"`` (the rigid model's levelling reflex,
    docs/RIGID.md §14) or ``"traction"`` (the rigid model's traction controller, §16); the last
    two need ``model="rigid"``, as ``--controller``. The world, the robot and
    the task as keyword arguments ``**world``, each ``None`` or left out for SPEC's value: the
    keywords of :data:`WORLD_FIELDS` (``slope`` in degrees, ``mu``, ``total_mass`` in kg,
    ``density_ratio``, ``kp``, ``kd``, ``h_ref``, ...), each read and bounded as its flag is
    (``--slope``, ``--mu``, ...; docs/CLI.md). ``bounds``: the morphology parameters' bounds
    over SPEC's ``BOUNDS``, a dict such as ``{"r_b": (0.15, 0.35)}``, as ``--bound r_b=0.15,0.35``.

    Returns ``(loss, grad)`` of shapes (n,) and (n, 11), also for a single (11,) design.
    Releases the GIL and runs over all cores.
    """
    return _spheropod.loss_and_grad(
        _matrix(designs),
        _gravity(gravity),
        _real(force_cap, "force_cap"),
        _int(steps, "steps"),
        _friction(friction_time),
        _name(engine, "engine"),
        _name(model, "model"),
        _name(controller, "controller"),
        _world("loss_and_grad", world),
        _bounds(bounds),
    )


def simulate(
    designs: Any,
    gravity: Gravity,
    force_cap: float,
    steps: int = 2000,
    friction_time: Optional[float] = None,
    *,
    engine: str = "lanes",
    model: str = "spec",
    controller: str = "cpg",
    bounds: Optional[Dict[str, "tuple[float, float]"]] = None,
    **world: Optional[float],
) -> Dict[str, Any]:
    """Simulate every design: a dict of numpy arrays, one entry per design.

    Keys: ``loss``; ``dx`` (= ``d_x``) and the other loss terms ``z_bar``, ``e_b2``, ``vz2``,
    ``E``; the SPEC 10 metrics ``body_contact_frac``, ``body_pen_max``, ``leg_overlap_max``,
    ``flight_frac`` (shape (n,)) and ``leg_contact_frac``, ``leg_normal_force_mean`` (shape
    (n, 4), legs FL, FR, BL, BR); ``masses`` (n, 5: body, FL, FR, BL, BR); ``survivor`` (bool,
    SPEC 10's thresholds) and ``survivor_reasons`` (a list of lists of strings).
    Arguments as for :func:`loss_and_grad`.
    """
    return _spheropod.simulate(
        _matrix(designs),
        _gravity(gravity),
        _real(force_cap, "force_cap"),
        _int(steps, "steps"),
        _friction(friction_time),
        _name(engine, "engine"),
        _name(model, "model"),
        _name(controller, "controller"),
        _world("simulate", world),
        _bounds(bounds),
    )


def grad_world(
    designs: Any,
    gravity: Gravity,
    force_cap: float,
    steps: int = 2000,
    friction_time: Optional[float] = None,
    *,
    model: str = "spec",
    controller: str = "cpg",
    bounds: Optional[Dict[str, "tuple[float, float]"]] = None,
    **world: Optional[float],
) -> Dict[str, np.ndarray]:
    """The gradient of every design's loss with respect to the world, as ``spheropod grad
    --json``'s ``grad_world``: a dict of arrays of shape (n,), ``loss``, ``gravity``
    (``dL/dg``, per m/s²), ``slope_deg`` (``dL/d(slope in degrees)``) and ``mu`` (``dL/dmu``).
    Exact to rounding (dual numbers over the model's forward code). Arguments as for
    :func:`loss_and_grad` (no ``engine``: one path serves both).
    """
    return _spheropod.grad_world(
        _matrix(designs),
        _gravity(gravity),
        _real(force_cap, "force_cap"),
        _int(steps, "steps"),
        _friction(friction_time),
        _name(model, "model"),
        _name(controller, "controller"),
        _world("grad_world", world),
        _bounds(bounds),
    )


def to_theta(raw: Any, bounds: Optional[Dict[str, "tuple[float, float]"]] = None) -> np.ndarray:
    """Physical values ``theta`` of raw vectors: shape (n, 11) for (n, 11), (11,) for (11,),
    within ``bounds`` (SPEC's ``BOUNDS`` where not given, as for :func:`simulate`).
    Every entry must be finite, as for a design, else ``ValueError``."""
    a = _matrix(raw, "raw")
    out = _spheropod.to_theta(a, _bounds(bounds))
    return out[0] if a.ndim == 1 else out


def to_raw(theta: Any, bounds: Optional[Dict[str, "tuple[float, float]"]] = None) -> np.ndarray:
    """Raw vectors of physical values (the inverse of :func:`to_theta`); every bounded entry
    must lie strictly inside its bounds (``bounds`` over SPEC's), else ``ValueError``."""
    a = _matrix(theta, "theta")
    out = _spheropod.to_raw(a, _bounds(bounds))
    return out[0] if a.ndim == 1 else out


_ARRAYS = {
    "initial_raw",
    "design_raw",
    "design_theta",
    "masses",
    "loss_curve",
    "first_grad_raw",
    "first_grad_theta",
    "best_curve",
    "leg_contact_frac",
    "leg_normal_force_mean",
}


def _flat(doc: Dict[str, Any], arrays: bool) -> Dict[str, Any]:
    """A trial record as one flat dict: terms and metrics lifted to the top, the status split
    into ``status`` and ``failure``, ``design_raw`` also as ``best_raw``, and what the trial
    ran under: ``model``, ``controller``, ``world`` (a dict of every :data:`WORLD_FIELDS`
    keyword's value) and ``bounds`` (each morphology parameter's ``(lo, hi)``)."""
    r = dict(doc["record"])
    status = r.pop("status")
    if isinstance(status, dict):
        r["status"], r["failure"] = "failed", status.get("Failed")
    else:
        r["status"], r["failure"] = "done", None
    terms = r.pop("terms")
    r.update({k: (np.nan if v is None else v) for k, v in terms.items()})
    r["dx"] = r["d_x"]
    r.update(r.pop("metrics"))
    for k in ("final_loss", "d_x", "dx", "z_bar", "e_b2", "vz2", "E", "body_contact_frac", "body_pen_max", "leg_overlap_max", "flight_frac"):
        if r.get(k) is None:
            r[k] = np.nan
    r["survivor_reasons"] = list(doc["survivor_reasons"])
    setup = doc["setup"]
    r["model"], r["controller"] = setup["model"], setup["controller"]
    r["world"] = dict(setup["world"])
    r["bounds"] = {name: tuple(b) for name, b in setup["bounds"].items()}
    if arrays:
        for k in _ARRAYS:
            if k in r:
                r[k] = np.array([np.nan if v is None else v for v in r[k]] if k != "best_curve" else r[k], dtype=np.float64)
    return r


def optimize(
    gravity: Gravity,
    force_cap: float,
    seed: int,
    method: str = "multistart",
    *,
    iters: Optional[int] = None,
    steps: int = 2000,
    budget: Optional[float] = None,
    final_design: str = "last",
    grad_clip: Optional[float] = None,
    study_seed: int = 0,
    friction_time: Optional[float] = None,
    engine: str = "lanes",
    model: str = "spec",
    controller: str = "cpg",
    bounds: Optional[Dict[str, "tuple[float, float]"]] = None,
    **world: Optional[float],
) -> Dict[str, Any]:
    """Run one trial of co-optimisation (SPEC 9), as ``spheropod optimize`` does.

    ``method``: ``multistart`` (the default, the league's winner), ``adam`` (K = 300), ``sgd``
    (K = 1000), ``random`` or ``cmaes``.
    The settings are the command line's flags: ``iters`` (K, default the method's),
    ``steps`` (T), ``budget`` (forward-pass equivalents), ``final_design`` (``last``/``best``),
    ``grad_clip``, ``study_seed``, ``friction_time``, ``engine``, ``model``, ``controller``, and the
    world's keywords ``**world`` (as for :func:`loss_and_grad`), read and bounded
    as the flags are (a ``budget`` above 1e6 is refused before any work). With the same study
    seed, K and T, ``(gravity, force_cap, seed)`` is that trial of the study.

    Returns a dict: ``initial_raw`` and ``design_raw``/``best_raw`` (the final design; its
    physical values ``design_theta``), ``loss_curve`` and ``best_curve`` (numpy arrays),
    ``final_loss``, the loss terms and metrics, ``masses``, ``survivor`` and
    ``survivor_reasons``, ``status``/``failure``, the budget spent, and what it ran under:
    ``model``, ``controller``, ``world`` (every :data:`WORLD_FIELDS` keyword's value, as a
    dict) and ``bounds`` (each morphology parameter's ``(lo, hi)``). Releases the GIL.
    """
    text = _spheropod.optimize_json(
        _gravity(gravity),
        _real(force_cap, "force_cap"),
        _int(seed, "seed"),
        _name(method, "method"),
        None if iters is None else _int(iters, "iters"),
        _int(steps, "steps"),
        None if budget is None else _real(budget, "budget"),
        _name(final_design, "final_design"),
        None if grad_clip is None else _real(grad_clip, "grad_clip"),
        _int(study_seed, "study_seed"),
        _friction(friction_time),
        _name(engine, "engine"),
        _name(model, "model"),
        _name(controller, "controller"),
        _world("optimize", world),
        _bounds(bounds),
    )
    doc = json.loads(text)
    out = _flat(doc, arrays=True)
    out["best_raw"] = out["design_raw"]
    out["budget"] = doc["budget"]
    return out


#: The columns of :func:`read_store`'s DataFrame, in its order (the record's fields sorted, as
#: its JSON gives them, then those :func:`_flat` adds).
_STORE_COLUMNS = (
    "best_curve",
    "budget_spent",
    "cpu_seconds",
    "design_raw",
    "design_theta",
    "environment",
    "final_design",
    "final_loss",
    "first_grad_raw",
    "first_grad_theta",
    "force_cap",
    "forward_calls",
    "gradient_calls",
    "gravity",
    "initial_raw",
    "iters",
    "loss_curve",
    "masses",
    "optimizer",
    "seconds",
    "seed",
    "skipped_updates",
    "steps",
    "survivor",
    "total_mass",
    "status",
    "failure",
    "E",
    "d_x",
    "e_b2",
    "vz2",
    "z_bar",
    "dx",
    "body_contact_frac",
    "body_pen_max",
    "flight_frac",
    "leg_contact_frac",
    "leg_normal_force_mean",
    "leg_overlap_max",
    "survivor_reasons",
    "model",
    "controller",
    "world",
    "bounds",
)


def read_store(path: Any) -> Any:
    """The trials of a study store (SQLite, opened read only; a study may be writing it).

    One row per finished trial with the store's columns: environment, gravity, force_cap, seed,
    optimizer, iters, steps, status, failure, final_loss, the loss terms (d_x, z_bar, e_b2,
    vz2, E), the metrics, survivor (bool) and survivor_reasons, the designs (initial_raw,
    design_raw, design_theta), masses and total_mass (the trial's mass budget), loss_curve,
    first_grad_raw/theta, best_curve, the budget spent and the times, and the study's setup:
    model, controller, world (a dict of every :data:`WORLD_FIELDS` keyword's value) and bounds
    (each morphology parameter's ``(lo, hi)``), so that stores of different worlds can be told
    apart. Returns a pandas DataFrame when pandas is installed (with
    these columns also when the store holds no trial), else a list of dicts. ``path``: a str,
    bytes or os.PathLike.
    """
    try:
        path = os.fsdecode(path)
    except TypeError:
        raise TypeError(f"path must be a str, bytes or os.PathLike, not {type(path).__name__}") from None
    rows = [_flat(d, arrays=False) for d in json.loads(_spheropod.read_store_json(path))]
    try:
        import pandas as pd
    except ImportError:
        return rows
    return pd.DataFrame(rows, columns=None if rows else list(_STORE_COLUMNS))


def set_lanes(width: Optional[int] = None) -> Optional[int]:
    """Run the lanes engine of this process at ``width`` designs per SIMD register from now on:
    8 (AVX-512), 4 (AVX2), 2 or 1, one this CPU runs, or the CPU's widest (``None``, the
    default), as the command line's ``--lanes``. No number depends on it (every width is the
    scalar engine's, bit for bit), only the speed (docs/PERFORMANCE.md, "The lane width").
    Returns the choice it replaced (``None``: the widest). ``LANE_WIDTH`` stays the CPU's
    widest; :func:`lanes` gives the width in use. A width this CPU does not run is a
    ValueError naming the ones it does."""
    if width is not None and (isinstance(width, bool) or not isinstance(width, int)):
        raise TypeError(f"width must be an int or None, not {type(width).__name__}")
    if width is not None and width not in (1, 2, 4, 8):
        raise ValueError(f"lanes: expected 1, 2, 4 or 8, got {width}")
    return _spheropod.set_lanes(width)


def lanes() -> int:
    """The lane width the lanes engine runs now: :func:`set_lanes`'s choice, by default the
    CPU's widest (``LANE_WIDTH``)."""
    return _spheropod.lanes()


def main(argv: Optional[List[Union[str, bytes]]] = None) -> int:
    """Run the ``spheropod`` command line in this process (``python -m spheropod ...``).

    ``argv``: the arguments after the program name (default ``sys.argv[1:]``), str or bytes,
    passed to the command line as the OS's bytes (``os.fsencode``). Returns the command's exit
    code: 0, or 2 after it has printed ``error: ...`` (101 after a panic); it never ends the
    interpreter. During the command Ctrl-C and a closed pipe act as for the binary; the signal
    handlers are restored on return. A str instead of a list, or an argument that is not a str,
    bytes or path, is a TypeError naming it.
    """
    import signal
    import sys

    if isinstance(argv, (str, bytes)):  # list("simulate") ran "s": "unrecognized subcommand 's'"
        raise TypeError(f"argv must be a list of arguments, not one {type(argv).__name__} (main(['simulate', ...]))")
    args = sys.argv[1:] if argv is None else list(argv)
    for i, a in enumerate(args):  # os.fsdecode's own TypeError named no argument
        if not isinstance(a, (str, bytes, os.PathLike)):
            raise TypeError(f"argv[{i}] must be a str or bytes, got {type(a).__name__}")
    sys.stdout.flush()
    sys.stderr.flush()
    # Ctrl-C as for the binary (Python's handler would only run once the command returned),
    # and a closed pipe (`| head`) ends the process quietly; the handlers come back on return
    # (also over the one a study installs for Ctrl-C).
    signals = [s for s in (signal.SIGINT, getattr(signal, "SIGPIPE", None)) if s is not None]
    saved = {s: signal.getsignal(s) for s in signals}
    try:
        for s in signals:
            signal.signal(s, signal.SIG_DFL)
    except ValueError:  # not the main thread: nothing changed, nothing to restore
        saved = {}
    try:
        return _spheropod.main(["spheropod", *(os.fsdecode(a) for a in args)])
    except BaseException as e:  # a Rust panic (pyo3's PanicException): the binary's code
        if type(e).__name__ != "PanicException":
            raise
        print(f"spheropod panicked: {e}", file=sys.stderr)
        return 101
    finally:
        for s, handler in saved.items():
            if handler is not None:  # None: a handler not set from Python, which cannot be put back
                signal.signal(s, handler)
