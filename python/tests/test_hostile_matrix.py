"""Issue 21's matrix, the Python package's row (docs/RELIABILITY.md): every public function under
hostile arguments, each case checked for every class of defect.

The cases run in a child interpreter, one after another, each reported on a pipe as it ends.
The parent counts an *abort* when the child dies during a case (and goes on in a new child from
the next case) and a *hang* when a case runs over 60 s. The child checks each case for

- a *silent wrong number*: a call that returns when it must refuse, numbers that are not
  finite, that differ under the other engine or (a conversion) lie outside their bounds, a store
  read with other rows than it holds;
- *data lost*: a byte of a store (or of a file beside it) changed, or a file created, by a
  reader or a refused command;
- the *interpreter's state changed*: signal handlers, the int digit limit, numpy's error and
  print settings, the warnings filters, the decimal context, the working directory, the
  environment, the umask, sys.stdin/stdout/stderr, sys.path, the recursion limit, the locale,
  the open file descriptors, the Python threads;
- an *unclear error*: anything raised but ValueError or TypeError (by ``main``: anything raised,
  or a code but 0 and 2); a message that is not one clean line (for ``str.splitlines``) of at
  most 600 characters besides the paths given, naming the argument, with no raw control
  character and no run of more than 64 digits; anything written to stdout or stderr by a
  library call; by ``main``, a refusal that is not exactly one ``error:`` line on stderr.

``pytest -s`` prints the row.
"""

import decimal
import json
import locale
import math
import os
import re
import select
import signal
import subprocess
import sys
import threading
import time
import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

import spheropod
from conftest import run_cli

HERE = Path(__file__).resolve().parent
TIMEOUT = 60
CLASSES = ("abort", "hang", "wrong", "lost", "state", "unclear")
RAW_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")

#: What a case must do: refuse, return, or either.
REFUSE, RETURN, EITHER = "refuse", "return", "either"


def centre():
    u = np.zeros(11)
    u[8] = u[9] = np.pi
    return u


def shown(v):
    """A value as a case's label shows it (Python writes no int of more than 4300 digits)."""
    if isinstance(v, int) and v.bit_length() > 4096:
        return f"<an int of {v.bit_length()} bits>"
    return repr(v)[:40]


def cases(ctx):
    """The cases: (label, function, keyword arguments (made when the case runs), the words that
    name the argument at fault, what it must do)."""
    made = []
    c = centre()
    batch = dict(designs=np.array([c]), gravity="mars", force_cap=60, steps=5)
    long = "x" * 100_000

    def add(label, fn, kwargs, names, expect=EITHER):
        made.append((label, fn, kwargs, names, expect))

    for fn in ("loss_and_grad", "simulate"):
        for name, values, names in [
            (
                "gravity",
                [True, 1j, None, "", " ", "vulcan", "\x1b[2J", "mo\u2028on", "mo\udc80on", long, 0, -0.0, -1, math.nan, math.inf, -math.inf,
                 100.0000001, 1e300, 10**400, -(10**5000), 2**20000, b"mars", decimal.Decimal("3.71"), [3.71]],
                ["gravity"],
            ),
            ("force_cap", [True, None, "60", 0, -30, math.nan, math.inf, 10000.000001, 1e300, 10**400, -(2**9000), np.complex128(60), object()], ["force_cap", "force-cap"]),
            ("steps", [0, -1, 2.0, 2.5, True, "5", None, 10**400, 2**100_000, 100_001, np.uint64(2**64 - 1), np.float64(5)], ["steps"]),
            ("friction_time", [0, -1, math.nan, math.inf, "0.002", 1e-300, 10**400, True], ["friction_time", "friction-time"]),
            ("engine", ["gpu", None, b"lanes", long, "\x00", "lanes\n", 5], ["engine"]),
            ("model", ["x", None, "spec\n", long, ["spec"]], ["model"]),
        ]:
            for v in values:
                add(f"{fn} {name}={shown(v)}", fn, lambda name=name, v=v: {**batch, name: v}, names, REFUSE)
        for name, v in [
            ("gravity", 1e-300), ("gravity", 5e-324), ("gravity", 100), ("gravity", Fraction(371, 100)), ("gravity", np.float32(3.5)),
            ("gravity", np.int64(9)), ("gravity", "EARTH"), ("gravity", " g2.5 "), ("force_cap", 5e-324), ("force_cap", 10000),
            ("force_cap", Fraction(60)), ("steps", 1), ("steps", np.int64(5)), ("friction_time", 1e300), ("friction_time", Fraction(1, 500)),
            ("friction_time", 0.00026041666666666666), ("engine", "scalar"), ("model", "rigid"),
        ]:
            add(f"{fn} {name}={shown(v)}", fn, lambda name=name, v=v: {**batch, name: v}, [name], RETURN)
        for label, designs, expect in [
            ("NaN", lambda: np.full((1, 11), math.nan), REFUSE),
            ("inf", lambda: np.full((2, 11), math.inf), REFUSE),
            ("±1e300", lambda: np.array([[1e300, -1e300] * 5 + [1e300]]), RETURN),
            ("empty list", lambda: [], REFUSE),
            ("(0, 11)", lambda: np.zeros((0, 11)), REFUSE),
            ("(2, 3, 11)", lambda: np.zeros((2, 3, 11)), REFUSE),
            ("(5,)", lambda: np.zeros(5), REFUSE),
            ("a bool in a list", lambda: [[0.0] * 10 + [True]], REFUSE),
            ("None in a list", lambda: [[0.0] * 10 + [None]], REFUSE),
            ("ragged", lambda: [[0.0] * 11, [0.0] * 10], REFUSE),
            ("a str in an object array", lambda: np.array([[0.0] * 10 + ["1.5"]], dtype=object), REFUSE),
            ("complex", lambda: np.zeros((1, 11), dtype=complex), REFUSE),
            ("datetime64", lambda: np.zeros((1, 11), dtype="datetime64[s]"), REFUSE),
            ("bytes", lambda: np.array([[b"0"] * 11]), REFUSE),
            ("str", lambda: np.array([["0"] * 11]), REFUSE),
            ("bool", lambda: np.zeros((1, 11), dtype=bool), REFUSE),
            ("10**400 in a list", lambda: [[0.0] * 10 + [10**400]], REFUSE),
            ("100 001 rows", lambda: np.zeros((100_001, 11)), REFUSE),
            ("a broadcast view of 10**7 rows", lambda: np.broadcast_to(np.zeros(11), (10**7, 11)), REFUSE),
            ("None", lambda: None, REFUSE),
            ("a dict", lambda: {"raw": [0.0] * 11}, REFUSE),
            ("Fortran order", lambda: np.asfortranarray(np.zeros((3, 11))), RETURN),
            ("strided", lambda: np.zeros((6, 11))[::2], RETURN),
            ("float32", lambda: np.zeros((2, 11), dtype=np.float32), RETURN),
            ("int64", lambda: np.zeros((2, 11), dtype=np.int64), RETURN),
            ("one design (11,)", lambda: c, RETURN),
            ("a list of lists", lambda: [list(c), list(-c)], RETURN),
            ("Fractions in a list", lambda: [[Fraction(1, 3)] * 11], RETURN),
            ("subnormals", lambda: np.full((1, 11), 5e-324), RETURN),
        ]:
            add(f"{fn} designs {label}", fn, lambda designs=designs: {**batch, "designs": designs()}, ["designs", "raw", "design "], expect)

    trial = dict(gravity="moon", force_cap=30, seed=0, method="random", steps=2, budget=8)
    for name, values, names in [
        ("method", ["lbfgs", None, long, "ad\x1bam", 5], ["method", "optimizer"]),
        ("iters", [0, -1, 10**6, 2.0, True, 10**5000], ["iters"]),
        ("budget", [0, -1, math.nan, math.inf, 1e12, 1e-300, True, "9", 10**400], ["budget"]),
        ("final_design", ["first", None, ""], ["final_design", "final-design"]),
        ("grad_clip", [0, -1, math.nan, True, "1"], ["grad_clip", "grad-clip"]),
        ("study_seed", [-1, 2**63, 2**64, 10**5000, 1.0], ["study_seed", "study-seed"]),
        ("seed", [-1, 2**64, 1.0, True, 10**5000, None], ["seed"]),
        ("gravity", [0, math.nan, "vulcan", 1e300, None], ["gravity"]),
        ("force_cap", [0, -1, math.inf, "30"], ["force_cap", "force-cap"]),
        ("steps", [0, 100_001, 1.5], ["steps"]),
        ("friction_time", [1e-300, math.nan], ["friction_time", "friction-time"]),
        ("engine", ["gpu", None], ["engine"]),
        ("model", ["x", b"rigid"], ["model"]),
    ]:
        for v in values:
            add(f"optimize {name}={shown(v)}", "optimize", lambda name=name, v=v: {**trial, name: v}, names, REFUSE)
    for changes in [
        dict(method="adam", budget=None, iters=2), dict(method="sgd", budget=None, iters=2, final_design="best"), dict(method="cmaes", budget=30),
        dict(method="multistart", budget=30), dict(method="ADAM", budget=None, iters=1), dict(seed=2**64 - 1), dict(study_seed=2**63 - 1),
        dict(grad_clip=1e-300, method="adam", budget=None, iters=2), dict(grad_clip=1e300, method="adam", budget=None, iters=2),
        dict(model="rigid", gravity=100, force_cap=10000), dict(model="rigid", gravity=5e-324, force_cap=5e-324, method="adam", budget=None, iters=2),
        dict(friction_time=1e300), dict(engine="scalar"), dict(budget=1),
    ]:
        add(f"optimize {changes}", "optimize", lambda changes=changes: {**trial, **changes}, [], RETURN)

    for fn, field in (("to_theta", "raw"), ("to_raw", "theta")):
        lo = np.array([b[0] for b in spheropod.BOUNDS.values()] + [0.0] * 3)
        hi = np.array([b[1] for b in spheropod.BOUNDS.values()] + [0.0] * 3)
        for label, x, expect in [
            ("NaN", lambda: np.full(11, math.nan), REFUSE),
            ("inf", lambda: np.full((2, 11), math.inf), REFUSE),
            ("(0, 11)", lambda: np.zeros((0, 11)), REFUSE),
            ("(3,)", lambda: np.zeros(3), REFUSE),
            ("a bool", lambda: [[0.5] * 10 + [True]], REFUSE),
            ("complex", lambda: np.zeros(11, dtype=complex), REFUSE),
            ("a broadcast view of 10**7 rows", lambda: np.broadcast_to(np.zeros(11), (10**7, 11)), REFUSE),
            ("the bounds", lambda lo=lo: lo, REFUSE if fn == "to_raw" else RETURN),
            ("±1e300", lambda: np.array([1e300, -1e300] * 5 + [1e300]), REFUSE if fn == "to_raw" else RETURN),
            ("inside", lambda lo=lo, hi=hi: (lo + hi) / 2, RETURN),
            ("1e-9 inside", lambda lo=lo, hi=hi: lo + 1e-9 * (hi - lo), RETURN),
            # One ulp inside its interval, a value has no finite raw value: refused, as "outside".
            ("one ulp inside", lambda lo=lo, hi=hi: np.nextafter(lo, hi), EITHER),
        ]:
            add(f"{fn} {label}", fn, lambda x=x, field=field: {field: x()}, [field, "design"], expect)

    stores = Path(ctx["stores"])
    for name in ["tiny.sqlite", "text.sqlite", "empty.sqlite", "bare.sqlite", "foreign.sqlite", "truncated.sqlite", "zeros.sqlite",
                 "fifo", "dir.sqlite", "dangling.sqlite", "missing.sqlite"]:
        expect = RETURN if name == "tiny.sqlite" else REFUSE
        add(f"read_store {name}", "read_store", lambda name=name: {"path": str(stores / name)}, [name], expect)
    tiny = stores / "tiny.sqlite"
    for label, path, expect, names in [
        ("bytes", lambda: os.fsencode(tiny), RETURN, []),
        ("a Path", lambda: tiny, RETURN, []),
        ("NUL", lambda: "a\0b.sqlite", REFUSE, ["a\\0b"]),
        ("undecodable bytes", lambda: b"\xff.sqlite", REFUSE, [".sqlite"]),
        ("empty", lambda: "", REFUSE, ["store", "path"]),
        ("None", lambda: None, REFUSE, ["path"]),
        ("an int", lambda: 5, REFUSE, ["path"]),
        ("a list", lambda: [str(tiny)], REFUSE, ["path"]),
        ("/dev/null", lambda: "/dev/null", REFUSE, ["/dev/null"]),
        ("/dev/zero", lambda: "/dev/zero", REFUSE, ["/dev/zero"]),
        ("10 000 characters", lambda: "x" * 10_000, REFUSE, ["xxx"]),
        ("an escape sequence", lambda: "\x1b[2J.sqlite", REFUSE, [".sqlite"]),
    ]:
        add(f"read_store {label}", "read_store", lambda path=path: {"path": path()}, names, expect)

    out = Path(ctx["out"])
    design = ctx["design"]
    sim = ["simulate", "--design", design, "--gravity", "moon", "--force-cap", "60", "--steps", "5"]
    for label, argv, expect, names in [
        ("--version", ["--version"], RETURN, []),
        ("--help", ["--help"], RETURN, []),
        ("simulate", sim, RETURN, []),
        ("simulate as bytes", [os.fsencode(a) for a in sim], RETURN, []),
        ("study", ["study", "--db", str(out / "s.sqlite"), "--envs", "moon", "--caps", "30", "--seeds", "1", "--iters", "1", "--steps", "2"], RETURN, []),
        ("no command", [], REFUSE, ["Usage:"]),  # the help, on stderr, and code 2
        ("--bogus", ["--bogus"], REFUSE, ["--bogus"]),
        ("a long command", ["x" * 10_000], REFUSE, ["characters"]),
        ("undecodable bytes", [b"\xff"], REFUSE, ["\\u{fffd}", "\ufffd", "UTF-8"]),
        ("a str", "simulate", REFUSE, ["argv"]),
        ("bytes", b"simulate", REFUSE, ["argv"]),
        ("an int", [1], REFUSE, ["argv"]),
        ("None in it", ["simulate", None], REFUSE, ["argv"]),
        ("a negative step count", sim[:-1] + ["-5"], REFUSE, ["--steps"]),
        ("steps of 10 000 digits", sim[:-1] + ["9" * 10_000], REFUSE, ["--steps"]),
        ("report of a damaged store", ["report", "--db", str(stores / "truncated.sqlite"), "--out", str(out / "r")], REFUSE, ["truncated.sqlite"]),
        ("report of a FIFO", ["report", "--db", str(stores / "fifo"), "--out", str(out / "r")], REFUSE, ["fifo"]),
        ("merge from a missing store", ["merge", str(out / "m.sqlite"), str(stores / "missing.sqlite")], REFUSE, ["missing.sqlite"]),
        ("merge into a foreign file", ["merge", str(stores / "foreign.sqlite"), str(tiny)], REFUSE, ["foreign.sqlite"]),
        ("study into a text file", ["study", "--db", str(stores / "text.sqlite"), "--seeds", "1"], REFUSE, ["text.sqlite"]),
        ("league of a method twice", ["league", "--methods", "adam,adam", "--dir", str(out / "l")], REFUSE, ["methods"]),
        ("animate a bad trial", ["animate", "--db", str(tiny), "--trial", "x" * 10_000, "--out", str(out / "a.gif")], REFUSE, ["--trial"]),
    ]:
        add(f"main {label}", "main", lambda argv=argv: {"argv": argv}, names, expect)
    return made


# The child: run the cases from `start`, one JSON line each on the report descriptor.


def state():
    """What a call may not change in the interpreter."""
    umask = os.umask(0o22)
    os.umask(umask)
    signals = [getattr(signal, s) for s in ("SIGINT", "SIGTERM", "SIGPIPE", "SIGCHLD", "SIGHUP", "SIGUSR1", "SIGALRM") if hasattr(signal, s)]
    return {
        "signal handlers": [signal.getsignal(s) for s in signals],
        "int digit limit": getattr(sys, "get_int_max_str_digits", lambda: None)(),
        "numpy errors": np.geterr(),
        "numpy print": np.get_printoptions(),
        "warnings filters": list(warnings.filters),
        "decimal context": repr(decimal.getcontext()),
        "cwd": os.getcwd(),
        "environment": dict(os.environ),
        "umask": umask,
        "streams": (sys.stdin, sys.stdout, sys.stderr),
        "sys.path": list(sys.path),
        "recursion limit": sys.getrecursionlimit(),
        "locale": locale.setlocale(locale.LC_ALL),
        "file descriptors": sorted(os.listdir("/proc/self/fd")),
        "threads": threading.active_count(),
    }


def tree(root):
    """Every file under `root` with its bytes (lock files aside: they are empty and stay)."""
    files = {}
    for d, dirs, names in os.walk(root):
        for n in names:
            p = os.path.join(d, n)
            if os.path.isfile(p) and not os.path.islink(p) and not n.endswith(".lock"):
                with open(p, "rb") as f:
                    files[p] = f.read()
            elif os.path.islink(p):
                files[p] = b"link:" + os.fsencode(os.readlink(p))
    return files


def finite(x):
    return bool(np.all(np.isfinite(np.asarray(x, dtype=float))))


def other_engine(kwargs):
    return {**kwargs, "engine": "lanes" if str(kwargs.get("engine", "lanes")).strip().lower() == "scalar" else "scalar"}


def same(a, b):
    """Equal, bit for bit (NaN equal to NaN), for the values a call returns."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a if k not in ("seconds", "cpu_seconds"))
    if isinstance(a, (tuple, list)) and not isinstance(a, str):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, (np.ndarray, float, np.floating)):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and (a.dtype.kind not in "fc" or np.array_equal(a, b, equal_nan=True)) and (a.dtype.kind in "fc" or np.array_equal(a, b))
    return a == b


def check_return(fn, kwargs, result, ctx):
    """Why a call's result is wrong, or None."""
    f = getattr(spheropod, fn)
    if fn == "loss_and_grad":
        loss, grad = result
        if not (finite(loss) and finite(grad)) or grad.shape != (len(loss), 11):
            return "numbers not finite, or the wrong shape"
        if not same(result, f(**other_engine(kwargs))):
            return "the engines differ"
    elif fn == "simulate":
        numbers = [v for k, v in result.items() if k not in ("survivor", "survivor_reasons")]
        if not all(finite(v) for v in numbers):
            return "numbers not finite"
        if not same(result, f(**other_engine(kwargs))):
            return "the engines differ"
    elif fn == "optimize":
        ok = result["status"] == "done" and math.isfinite(result["final_loss"]) and finite(result["design_raw"]) and finite(result["loss_curve"])
        if not ok and not (result["status"] == "failed" and result["failure"]):
            return f"status {result['status']}, final loss {result['final_loss']}"
        if not same(result, f(**other_engine(kwargs))):
            return "the engines differ"
    elif fn == "to_theta":
        lo = np.array([b[0] for b in spheropod.BOUNDS.values()])
        hi = np.array([b[1] for b in spheropod.BOUNDS.values()])
        t = np.atleast_2d(result)
        if not finite(t) or ((t[:, :8] < lo) | (t[:, :8] > hi)).any():
            return "theta not finite or outside its bounds"
    elif fn == "to_raw":
        if not finite(result):
            return "raw not finite"
    elif fn == "read_store":
        if len(result) != ctx["tiny_trials"] or not (result["final_loss"].notna().all()):
            return f"{len(result)} rows read, the store holds {ctx['tiny_trials']}"
    elif fn == "main":
        if result != 0:
            return f"main returned {result!r}, not 0"
    return None


def unclear(message, names, paths):
    """Why a message is not one clear line naming one of `names`, or None."""
    shown = message
    for p in paths:
        shown = shown.replace(p, "PATH")
    if not message or len(message.splitlines()) != 1:
        return "not one line"
    if RAW_CONTROL.search(message):
        return "a raw control character"
    if max((len(r) for r in re.findall(r"\d+", shown)), default=0) > 64:
        return "a run of more than 64 digits"
    if len(shown) > 600:
        return f"{len(shown)} characters"
    if names and not any(n in message for n in names):
        return f"names none of {names}"
    return None


def child():
    ctx = json.loads(os.environ["SPHEROPOD_MATRIX"])
    start = int(os.environ["SPHEROPOD_MATRIX_START"])
    report = os.fdopen(os.dup(1), "w", buffering=1)
    capture = open(ctx["capture"], "w+b")
    saved = os.dup(1), os.dup(2)
    import pandas  # noqa: F401  (read_store imports it the first time: not a change of state)

    all_cases = cases(ctx)
    for i in range(start, len(all_cases)):
        label, fn, make, names, expect = all_cases[i]
        kwargs = make()
        # A message quotes a path whole, however long: the paths given are not counted.
        given = [kwargs.get("path")] + [a for a in (kwargs["argv"] if isinstance(kwargs.get("argv"), list) else []) if "/" in str(a)]
        paths = [ctx["stores"], ctx["out"], ctx["design"]] + [p for p in given if isinstance(p, str) and len(p) > 1]
        defects = {}
        before_state, before_files = state(), tree(ctx["stores"])
        sys.stdout.flush()
        sys.stderr.flush()
        capture.seek(0)
        capture.truncate()
        os.dup2(capture.fileno(), 1)
        os.dup2(capture.fileno(), 2)
        raised = result = None
        try:
            result = getattr(spheropod, fn)(**kwargs)
        except BaseException as e:  # noqa: BLE001 (every kind is counted)
            raised = e
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
        capture.seek(0)
        noise = capture.read().decode("utf-8", "replace")
        after_state = state()
        changed = [k for k in before_state if before_state[k] != after_state[k]]
        if changed:
            defects["state"] = f"changed: {changed}"
        if tree(ctx["stores"]) != before_files:
            defects["lost"] = "the stores' directory changed"
        refused = raised is not None or (fn == "main" and result == 2)
        if fn == "main":
            if raised is not None and not isinstance(raised, TypeError):
                defects["unclear"] = f"raised {type(raised).__name__}: {raised}"
            elif raised is not None:
                why = unclear(str(raised), names, paths)
                if why:
                    defects["unclear"] = f"{why}: {str(raised)[:300]!r}"
            elif result not in (0, 2):
                defects["unclear"] = f"returned {result!r}"
            elif result == 2 and names == ["Usage:"]:
                if "Usage:" not in noise:
                    defects["unclear"] = f"no help: {noise[:300]!r}"
            elif result == 2:
                lines = [line for line in noise.splitlines() if line.strip()]
                errors = [line for line in lines if line.startswith("error: ")]
                why = "not exactly one error line" if len(errors) != 1 else unclear(errors[0], names, paths)
                if why:
                    defects["unclear"] = f"{why}: {noise[:300]!r}"
        else:
            if raised is not None and not isinstance(raised, (ValueError, TypeError)):
                defects["unclear"] = f"raised {type(raised).__name__}: {str(raised)[:300]}"
            elif raised is not None:
                why = unclear(str(raised), names, paths)
                if why:
                    defects["unclear"] = f"{why}: {str(raised)[:300]!r}"
            if noise:
                defects.setdefault("unclear", f"wrote {noise[:300]!r}")
        if expect == REFUSE and not refused:
            defects["wrong"] = "returned what must be refused"
        elif expect == RETURN and refused:
            defects["wrong"] = f"refused what must be taken: {raised or noise}"[:400]
        elif not refused:
            why = check_return(fn, kwargs, result, ctx)
            if why:
                defects["wrong"] = why
        print(json.dumps({"i": i, "label": label, "refused": refused, "defects": defects}), file=report)
        if isinstance(raised, KeyboardInterrupt):
            raise raised


# The parent.


def test_the_python_package_under_hostile_arguments(tmp_path, study_store, capsys):
    stores = tmp_path / "stores"
    stores.mkdir()
    (stores / "tiny.sqlite").write_bytes(Path(study_store).read_bytes())
    good = (stores / "tiny.sqlite").read_bytes()
    (stores / "text.sqlite").write_bytes(b"not a database\n" * 300)
    (stores / "empty.sqlite").write_bytes(b"")
    (stores / "truncated.sqlite").write_bytes(good[: len(good) // 2])
    (stores / "zeros.sqlite").write_bytes(bytes(8192))
    import sqlite3

    with sqlite3.connect(stores / "foreign.sqlite") as c:
        c.execute("CREATE TABLE notes (t TEXT)")
    c.close()
    c = sqlite3.connect(stores / "bare.sqlite")
    c.execute("PRAGMA journal_mode = WAL")
    c.close()
    os.mkfifo(stores / "fifo")
    (stores / "dir.sqlite").mkdir()
    (stores / "dangling.sqlite").symlink_to(stores / "nowhere.sqlite")
    out = tmp_path / "out"
    out.mkdir()
    design = tmp_path / "centre.json"
    design.write_text(json.dumps({"raw": list(centre())}))
    trials = int(run_cli("report", "--db", stores / "tiny.sqlite", "--out", tmp_path / "r", "--no-motion").stdout.split()[2])
    ctx = {"stores": str(stores), "out": str(out), "design": str(design), "capture": str(tmp_path / "capture"), "tiny_trials": trials}
    total = len(cases(ctx))

    counts = dict.fromkeys(CLASSES, 0)
    examples, refusals, start = [], 0, 0
    while start < total:
        env = {**os.environ, "SPHEROPOD_MATRIX": json.dumps(ctx), "SPHEROPOD_MATRIX_START": str(start)}
        p = subprocess.Popen(
            [sys.executable, "-c", "import test_hostile_matrix as m; m.child()"],
            cwd=HERE, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
        )
        buffer, deadline = b"", time.monotonic() + TIMEOUT
        while True:
            ready, _, _ = select.select([p.stdout], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:  # the case at `start` ran over the limit
                p.kill()
                p.wait()
                counts["hang"] += 1
                examples.append(f"hang: case {start}: {cases(ctx)[start][0]}")
                start += 1
                break
            chunk = os.read(p.stdout.fileno(), 1 << 16)
            if not chunk:  # the child died during the case at `start`, or finished
                code = p.wait()
                if start < total:
                    counts["abort"] += 1
                    examples.append(f"abort ({code}): case {start}: {cases(ctx)[start][0]}: {p.stderr.read()[-500:]!r}")
                    start += 1
                break
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            for line in lines:
                r = json.loads(line)
                assert r["i"] == start, (r, start)
                refusals += r["refused"]
                for k, why in r["defects"].items():
                    counts[k] += 1
                    examples.append(f"{k}: {r['label']}: {why}")
                start += 1
                deadline = time.monotonic() + TIMEOUT
        p.stdout.close()
        p.stderr.close()
    with capsys.disabled():
        print(
            f"\n| Python package API | `python/tests/test_hostile_matrix.py` | {total} ({total - refusals} calls returned, {refusals} refused) | "
            + " | ".join(str(counts[k]) for k in CLASSES) + " |"
        )
    assert sum(counts.values()) == 0, "\n".join(examples)
