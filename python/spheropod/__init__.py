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
import operator
from typing import Any, Dict, List, Optional, Union

import numpy as np

from . import _spheropod

__all__ = [
    "BOUNDS",
    "ENVIRONMENTS",
    "FORCE_CAPS",
    "LANE_WIDTH",
    "PARAM_NAMES",
    "loss_and_grad",
    "main",
    "optimize",
    "read_store",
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
#: The force caps of the study, N/kg.
FORCE_CAPS: "tuple[float, ...]" = tuple(_spheropod.FORCE_CAPS)
#: Designs evaluated together in SIMD lanes on this machine (batches are split in chunks of it).
LANE_WIDTH: int = _spheropod.LANE_WIDTH

Gravity = Union[float, str]


def _matrix(x: Any) -> np.ndarray:
    """``x`` as a C-contiguous float64 array (no copy when it already is one)."""
    return np.ascontiguousarray(x, dtype=np.float64)


def _friction(friction_time: Optional[float]) -> Optional[float]:
    return None if friction_time is None else float(friction_time)


def _int(n: Any) -> int:
    """A whole number (an int, a numpy integer); a float such as 200.5 is a TypeError."""
    return operator.index(n)


def _gravity(gravity: Gravity) -> Gravity:
    return gravity if isinstance(gravity, str) else float(gravity)


def loss_and_grad(
    designs: Any,
    gravity: Gravity,
    force_cap: float,
    steps: int = 2000,
    friction_time: Optional[float] = None,
    *,
    engine: str = "lanes",
    model: str = "spec",
) -> "tuple[np.ndarray, np.ndarray]":
    """Loss and exact gradient ``dL/du`` (raw space) of every design.

    ``designs``: an array of shape (n, 11) or (11,) of raw vectors, anything float64-convertible.
    ``gravity``: m/s², or an environment name (``"mars"``, ``"Earth"``, ``"g2.5"``, ...).
    ``force_cap``: a_max in N/kg. ``steps``: control steps T (4 substeps each).
    ``friction_time``: tau_f in s (``None``: SPEC's 0.002). ``engine``: ``"lanes"`` or ``"scalar"``
    (same numbers bit for bit). ``model``: ``"spec"`` (SPEC's point masses) or ``"rigid"``
    (docs/RIGID.md; always one design at a time in the scalar engine), as ``--model``.

    Returns ``(loss, grad)`` of shapes (n,) and (n, 11), also for a single (11,) design.
    Releases the GIL and runs over all cores.
    """
    return _spheropod.loss_and_grad(
        _matrix(designs), _gravity(gravity), float(force_cap), _int(steps), _friction(friction_time), engine, model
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
        _matrix(designs), _gravity(gravity), float(force_cap), _int(steps), _friction(friction_time), engine, model
    )


def to_theta(raw: Any) -> np.ndarray:
    """Physical values ``theta`` of raw vectors: shape (n, 11) for (n, 11), (11,) for (11,)."""
    a = _matrix(raw)
    out = _spheropod.to_theta(a)
    return out[0] if a.ndim == 1 else out


def to_raw(theta: Any) -> np.ndarray:
    """Raw vectors of physical values (the inverse of :func:`to_theta`); every bounded entry
    must lie strictly inside its bounds, else ``ValueError``."""
    a = _matrix(theta)
    out = _spheropod.to_raw(a)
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
    into ``status`` and ``failure``, ``design_raw`` also as ``best_raw``."""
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
) -> Dict[str, Any]:
    """Run one trial of co-optimisation (SPEC 9), as ``spheropod optimize`` does.

    ``method``: ``multistart`` (the default, the league's winner), ``adam`` (K = 300), ``sgd``
    (K = 1000), ``random`` or ``cmaes``.
    The settings are the command line's flags: ``iters`` (K, default the method's),
    ``steps`` (T), ``budget`` (forward-pass equivalents), ``final_design`` (``last``/``best``),
    ``grad_clip``, ``study_seed``, ``friction_time``, ``engine``, ``model``, read and bounded
    as the flags are (a ``budget`` above 1e6 is refused before any work). With the same study
    seed, K and T, ``(gravity, force_cap, seed)`` is that trial of the study.

    Returns a dict: ``initial_raw`` and ``design_raw``/``best_raw`` (the final design; its
    physical values ``design_theta``), ``loss_curve`` and ``best_curve`` (numpy arrays),
    ``final_loss``, the loss terms and metrics, ``masses``, ``survivor`` and
    ``survivor_reasons``, ``status``/``failure`` and the budget spent. Releases the GIL.
    """
    text = _spheropod.optimize_json(
        _gravity(gravity),
        float(force_cap),
        _int(seed),
        method,
        None if iters is None else _int(iters),
        _int(steps),
        None if budget is None else float(budget),
        final_design,
        None if grad_clip is None else float(grad_clip),
        _int(study_seed),
        _friction(friction_time),
        engine,
        model,
    )
    doc = json.loads(text)
    out = _flat(doc, arrays=True)
    out["best_raw"] = out["design_raw"]
    out["budget"] = doc["budget"]
    return out


def read_store(path: Any) -> Any:
    """The trials of a study store (SQLite, opened read only; a study may be writing it).

    One row per finished trial with the store's columns: environment, gravity, force_cap, seed,
    optimizer, iters, steps, status, failure, final_loss, the loss terms (d_x, z_bar, e_b2,
    vz2, E), the metrics, survivor (bool) and survivor_reasons, the designs (initial_raw,
    design_raw, design_theta), masses, loss_curve, first_grad_raw/theta, best_curve, the
    budget spent and the times. Returns a pandas DataFrame when pandas is installed, else a
    list of dicts.
    """
    import os

    rows = [_flat(d, arrays=False) for d in json.loads(_spheropod.read_store_json(os.fspath(path)))]
    try:
        import pandas as pd
    except ImportError:
        return rows
    return pd.DataFrame(rows)


def main(argv: Optional[List[str]] = None) -> None:
    """Run the ``spheropod`` command line in this process (``python -m spheropod ...``).

    ``argv``: the arguments after the program name (default ``sys.argv[1:]``). Returns when the
    command succeeds (or has printed its help); a failing command prints ``error: ...`` and
    exits the process with code 2.
    """
    import signal
    import sys

    args = sys.argv[1:] if argv is None else list(argv)
    sys.stdout.flush()
    sys.stderr.flush()
    # Ctrl-C as for the binary (Python's handler would only run once the command returned),
    # and a closed pipe (`| head`) ends the process quietly.
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if hasattr(signal, "SIGPIPE"):
            signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    except ValueError:  # not the main thread
        pass
    try:
        _spheropod.main(["spheropod", *args])
    except BaseException as e:  # a Rust panic (pyo3's PanicException): exit as the binary would
        if type(e).__name__ != "PanicException":
            raise
        print(f"spheropod panicked: {e}", file=sys.stderr)
        sys.exit(101)
