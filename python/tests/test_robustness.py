"""Issue 21: bounds, types, interrupts and the command line run from Python."""

import contextlib
import decimal
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from fractions import Fraction

import numpy as np
import pytest

import spheropod
from conftest import cli_command, cli_error, run_cli, write_designs


def python(code, timeout=120):
    """Run `code` in a fresh interpreter; the CompletedProcess (text). SIGINT is given its
    default action in the child first: a test run started in the background of a shell
    without job control inherits SIGINT ignored, and Python then installs no
    KeyboardInterrupt handler, so the Ctrl-C tests would test the shell instead."""

    def default_sigint():
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=timeout,
                          preexec_fn=default_sigint)


@pytest.fixture
def design_file(tmp_path, centre):
    return write_designs(tmp_path / "centre.json", centre)


# Defect 2: the budget's upper bound.


def test_a_huge_budget_is_refused_before_any_work():
    started = time.perf_counter()
    with pytest.raises(ValueError, match="'--budget <FPE>': budget must be a number of forward passes from 1 to 1000000, got 1000000000000$"):
        spheropod.optimize("moon", 30, 0, "adam", steps=1, budget=1e12)
    assert time.perf_counter() - started < 0.5


# Defect 3: a batch above the design files' limit.


@pytest.mark.parametrize("fn", [spheropod.loss_and_grad, spheropod.simulate])
def test_a_batch_above_the_design_limit_is_refused(fn):
    with pytest.raises(ValueError, match="^100001 designs, more than the limit of 100000$"):
        fn(np.zeros((100_001, 11)), "moon", 30, steps=1)


@pytest.mark.parametrize("fn", [spheropod.loss_and_grad, spheropod.to_theta])
def test_a_view_above_the_design_limit_is_refused_before_it_is_copied(fn):
    # A broadcast view of 10**7 rows takes no memory; converted to float64 it took 880 MB and
    # two seconds before the limit refused it (found by test_hostile_matrix.py).
    p = python(
        f"""
        import resource, time
        import numpy as np
        import spheropod

        view = np.broadcast_to(np.zeros(11), (10**7, 11))
        before, started = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, time.perf_counter()
        try:
            spheropod.{fn.__name__}(view, *(("moon", 30) if "{fn.__name__}" == "loss_and_grad" else ()))
        except ValueError as e:
            print(e)
        grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
        print(grown < 100_000, time.perf_counter() - started < 0.5)
        """
    )
    assert p.stdout.splitlines() == ["10000000 designs, more than the limit of 100000", "True True"], p


def test_main_takes_a_list_of_arguments_and_names_a_bad_one():
    with pytest.raises(TypeError, match=r"^argv must be a list of arguments, not one str"):
        spheropod.main("simulate")  # was: error: unrecognized subcommand 's'
    with pytest.raises(TypeError, match=r"^argv\[1\] must be a str or bytes, got NoneType$"):
        spheropod.main(["simulate", None])  # was: expected str, bytes or os.PathLike object, not NoneType
    assert spheropod.main(["--version"]) == 0


def test_ten_million_designs_under_a_memory_limit_raise_instead_of_aborting():
    p = python(
        """
        import resource
        import numpy as np
        import spheropod

        resource.setrlimit(resource.RLIMIT_AS, (6_000_000_000, 6_000_000_000))
        try:
            spheropod.loss_and_grad(np.zeros((10**7, 11)), "moon", 30, steps=1)
        except ValueError as e:
            print("ValueError:", e)
        """
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "ValueError: 10000000 designs, more than the limit of 100000"


# Defect 4: Ctrl-C during a batch, and chunked results.


def seconds_to_interrupt(call):
    """Run `call`, the text of one spheropod call, in a fresh interpreter with SIGINT sent to
    it 0.5 s after it starts; the seconds until its KeyboardInterrupt (the test fails if the
    call finishes instead)."""
    p = python(
        f"""
        import os, signal, threading, time
        import numpy as np
        import spheropod

        threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT)).start()
        started = time.perf_counter()
        try:
            {call}
            print("finished")
        except KeyboardInterrupt:
            print("interrupted after", time.perf_counter() - started)
        """
    )
    assert p.returncode == 0, p.stderr
    word, _, seconds = p.stdout.strip().rpartition(" ")
    assert word == "interrupted after", p.stdout
    return float(seconds)


@pytest.mark.parametrize("fn", ["loss_and_grad", "simulate"])
def test_ctrl_c_interrupts_a_batch_promptly(fn):
    # 100 000 designs of SPEC's horizon take seconds (10 000 had become fast enough in lanes
    # to finish, 0.51 s for simulate, about when the signal came); SIGINT after 0.5 s must end
    # the call soon after.
    assert seconds_to_interrupt(f'spheropod.{fn}(np.zeros((100_000, 11)), "moon", 30, steps=2000)') < 4.0


def test_a_batch_in_chunks_gives_the_numbers_of_each_design_alone():
    rng = np.random.default_rng(21)
    u = rng.normal(0.0, 0.8, size=(1000, 11))
    loss, grad = spheropod.loss_and_grad(u, "mars", 60, steps=40)
    parts = [spheropod.loss_and_grad(u[a:b], "mars", 60, steps=40) for a, b in ((0, 1), (1, 333), (333, 1000))]
    assert np.array_equal(loss, np.concatenate([p[0] for p in parts]))
    assert np.array_equal(grad, np.concatenate([p[1] for p in parts]))
    s = spheropod.simulate(u, "mars", 60, steps=40)
    assert np.array_equal(s["loss"], loss)
    t = spheropod.simulate(u[333:], "mars", 60, steps=40)
    assert np.array_equal(s["leg_contact_frac"][333:], t["leg_contact_frac"])
    assert s["survivor_reasons"][333:] == t["survivor_reasons"]


# Defect 5: main() returns the exit code.


def test_main_returns_the_exit_code_and_atexit_handlers_run(design_file):
    p = python(
        f"""
        import atexit
        import spheropod

        atexit.register(print, "atexit ran")
        print("version", spheropod.main(["--version"]))
        print("help", spheropod.main(["--help"]) == 0)
        print("nothing", spheropod.main([]))
        print("failed", spheropod.main(["grad", "--design", {str(design_file)!r}, "--gravity", "vulcan", "--force-cap", "60"]))
        print("succeeded", spheropod.main(["grad", "--design", {str(design_file)!r}, "--gravity", "mars", "--force-cap", "60", "--steps", "5"]))
        """
    )
    assert p.returncode == 0, p.stderr
    lines = [line for line in p.stdout.splitlines() if line.split(" ")[0] in ("version", "help", "nothing", "failed", "succeeded", "atexit")]
    assert lines == ["version 0", "help True", "nothing 2", "failed 2", "succeeded 0", "atexit ran"], p.stdout
    assert "unknown environment 'vulcan'" in p.stderr


def test_python_m_spheropod_exits_with_the_clis_code():
    p = subprocess.run([sys.executable, "-m", "spheropod", "grad", "--bogus"], capture_output=True, text=True)
    q = run_cli("grad", "--bogus", check=False)
    assert (p.returncode, p.stderr) == (q.returncode, q.stderr) == (2, q.stderr)


# Defect 6: main() restores the signal handlers.


def test_main_restores_the_python_signal_handlers(design_file):
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGPIPE)
    assert spheropod.main(["simulate", "--design", str(design_file), "--gravity", "mars", "--force-cap", "60", "--steps", "5"]) == 0
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGPIPE)) == before


@pytest.mark.parametrize("command", ["simulate", "study"])
def test_ctrl_c_after_main_raises_keyboard_interrupt(tmp_path, design_file, command):
    args = {
        "simulate": ["simulate", "--design", str(design_file), "--gravity", "mars", "--force-cap", "60", "--steps", "5"],
        "study": ["study", "--db", str(tmp_path / "s.sqlite"), "--envs", "moon", "--caps", "60", "--seeds", "1", "--iters", "2", "--steps", "20"],
    }[command]
    p = python(
        f"""
        import os, signal, time
        import spheropod

        print("code", spheropod.main({args!r}))
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(2)
            print("not interrupted")
        except KeyboardInterrupt:
            print("KeyboardInterrupt")
        """
    )
    assert p.returncode == 0, (p.returncode, p.stderr)
    assert p.stdout.splitlines()[-2:] == ["code 0", "KeyboardInterrupt"], p.stdout


# Defect 7: arguments as the OS's bytes.


def test_an_argument_that_is_not_utf8_reaches_the_cli_as_bytes(tmp_path):
    db = os.fsdecode(b"\xffx.sqlite")
    p = subprocess.run([sys.executable, "-m", "spheropod", "report", "--db", db], capture_output=True, cwd=tmp_path)
    q = subprocess.run([*cli_command(), "report", "--db", db], capture_output=True, cwd=tmp_path)
    assert q.returncode == 2 and len(q.stderr.splitlines()) == 1
    assert (p.returncode, p.stderr) == (q.returncode, q.stderr)
    assert spheropod.main(["report", "--db", b"\xffx.sqlite"]) == 2


# Defect 10: control characters escaped.


def test_control_characters_in_a_message_are_escaped(centre):
    text = "\x1b[2J\nmars"
    with pytest.raises(ValueError) as e:
        spheropod.loss_and_grad(centre, text, 60, steps=5)
    message = str(e.value)
    assert message.startswith("invalid value '\\u{1b}[2J\\nmars' for '--gravity <G>': unknown environment '\\u{1b}[2J\\nmars' ")


# Defect 11: odd types are TypeErrors naming the argument.


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(gravity=True), "gravity"),
        (dict(gravity=np.bool_(True)), "gravity"),
        (dict(gravity=3.7 + 0j), "gravity"),
        (dict(force_cap=True), "force_cap"),
        (dict(force_cap=np.complex128(60 + 1j)), "force_cap"),
        (dict(force_cap="60"), "force_cap"),
        (dict(steps=True), "steps"),
        (dict(steps=10.0), "steps"),
        (dict(friction_time=True), "friction_time"),
        (dict(friction_time=np.complex128(0.002)), "friction_time"),
    ],
)
@pytest.mark.parametrize("fn", [spheropod.loss_and_grad, spheropod.simulate])
def test_odd_scalar_types_are_type_errors(fn, centre, kwargs, name):
    call = dict(gravity="mars", force_cap=60.0, steps=5)
    call.update(kwargs)
    with pytest.raises(TypeError, match=f"^{name} must be "):
        fn(centre, **call)


@pytest.mark.parametrize(
    "designs,kind",
    [
        (np.zeros(11, dtype=complex), "complex"),
        (np.zeros(11, dtype="datetime64[s]"), "datetime64"),
        (np.zeros(11, dtype="timedelta64[s]"), "timedelta64"),
        (np.array([b"0"] * 11), "bytes"),
        (np.array(["0"] * 11), "str"),
        (np.zeros(11, dtype=bool), "bool"),
    ],
)
def test_odd_design_arrays_are_type_errors(designs, kind):
    with pytest.raises(TypeError, match=f"^designs must be an array of real numbers, got an array of {kind}"):
        spheropod.loss_and_grad(designs, "mars", 60, steps=5)
    with pytest.raises(TypeError, match="^theta must be an array of real numbers"):
        spheropod.to_raw(designs)


@pytest.mark.parametrize(
    "kwargs,name",
    [(dict(budget=True), "budget"), (dict(seed=True), "seed"), (dict(iters=True), "iters"), (dict(study_seed=1.0), "study_seed"), (dict(grad_clip=1j), "grad_clip")],
)
def test_odd_optimize_types_are_type_errors(kwargs, name):
    call = dict(gravity="mars", force_cap=60, seed=0)
    call.update(kwargs)
    with pytest.raises(TypeError, match=f"^{name} must be "):
        spheropod.optimize(**call)


def test_numbers_of_every_real_type_are_taken():
    from fractions import Fraction

    a = spheropod.loss_and_grad(np.zeros((1, 11), dtype=np.int32), np.float32(3.71), Fraction(60), steps=np.int64(5))
    b = spheropod.loss_and_grad(np.zeros((1, 11)), float(np.float32(3.71)), 60.0, steps=5)
    assert np.array_equal(a[0], b[0])


# Defect 13: clear errors.


def test_a_tiny_friction_time_gives_one_short_line(centre):
    with pytest.raises(ValueError) as e:
        spheropod.loss_and_grad(centre, "mars", 60, steps=5, friction_time=1e-300)
    message = str(e.value)
    assert message == (
        "invalid value '1e-300' for '--friction-time <TAU>': friction time must be at least h/2 = 0.00026041666666666666 s "
        "(below it the explicit friction step is unstable), got 1e-300"
    )


@pytest.mark.parametrize("fn", [spheropod.loss_and_grad, spheropod.simulate])
def test_a_huge_step_count_names_the_argument(fn, centre, design_file):
    with pytest.raises(ValueError) as e:
        fn(centre, "mars", 60, steps=2**63)
    assert str(e.value) == cli_error("grad", "--design", design_file, "--gravity", "mars", "--force-cap", "60", "--steps", str(2**63))
    with pytest.raises(ValueError, match="'--seed <N>'"):
        spheropod.optimize("mars", 60, 2**64)
    with pytest.raises(ValueError, match="'--iters <K>'"):
        spheropod.optimize("mars", 60, 0, iters=2**100)


def test_read_store_takes_bytes_paths_and_names_its_argument(study_store):
    assert len(spheropod.read_store(os.fsencode(study_store))) == len(spheropod.read_store(study_store)) == 2
    with pytest.raises(TypeError, match="^path must be a str, bytes or os.PathLike, not int"):
        spheropod.read_store(5)


def test_an_empty_store_has_the_columns(tmp_path, study_store):
    path = tmp_path / "empty.sqlite"
    shutil.copy(study_store, path)
    with sqlite3.connect(path) as db:
        db.execute("DELETE FROM trials")
    empty = spheropod.read_store(path)
    full = spheropod.read_store(study_store)
    assert len(empty) == 0
    assert list(empty.columns) == list(full.columns)


# Found by the fuzz target of the Python boundary (test_fuzz.py, tests/fuzz.rs).


def test_an_int_beyond_the_float_range_is_read_from_its_digits(centre):
    big = 10**400
    for kwargs, flag in [(dict(force_cap=big), "--force-cap <A>"), (dict(gravity=big), "--gravity <G>"), (dict(friction_time=big), "--friction-time <TAU>")]:
        call = dict(gravity="mars", force_cap=60, steps=5)
        call.update(kwargs)
        with pytest.raises(ValueError) as e:  # was OverflowError: int too large to convert to float
            spheropod.loss_and_grad(centre, **call)
        assert f"invalid value '1{'0' * 63}… (401 characters)' for '{flag}'" in str(e.value), e.value
    with pytest.raises(ValueError, match="'--budget <FPE>'"):
        spheropod.optimize("moon", 30, 0, "random", steps=1, budget=big)
    with pytest.raises(ValueError, match="^force_cap is beyond the range of a float"):
        spheropod.loss_and_grad(centre, "mars", Fraction(big, 3), steps=5)
    # An int the command line would take is taken the same: force_cap=60 is --force-cap 60.
    assert spheropod.loss_and_grad(centre, "mars", 60, steps=5)[0] == spheropod.loss_and_grad(centre, "mars", 60.0, steps=5)[0]


@contextlib.contextmanager
def any_int_digits():
    """Python converts ints of more than 4300 digits to and from text only when asked to."""
    limit = getattr(sys, "get_int_max_str_digits", lambda: 0)()
    if limit:
        sys.set_int_max_str_digits(0)
    try:
        yield
    finally:
        if limit:
            sys.set_int_max_str_digits(limit)


def digits(n):
    """The decimal digits of any int."""
    with any_int_digits():
        return str(n)


def test_an_int_too_long_to_write_gets_the_command_lines_message(centre, design_file, capfd):
    # Was "steps is an integer of 16610 bits, beyond the bounds of every setting", the package's
    # own words; before that "must be a whole number, got '<unprintable int object>'".
    for n, call, flag in [
        (10**5000, lambda n: spheropod.loss_and_grad(centre, "mars", 60, steps=n), "--steps"),
        (10**5000 - 1, lambda n: spheropod.simulate(centre, "mars", 60, steps=n), "--steps"),
        (7 * 10**4999 + 1, lambda n: spheropod.loss_and_grad(centre, "mars", n, steps=5), "--force-cap"),
        (-(2**20000), lambda n: spheropod.loss_and_grad(centre, n, 60, steps=5), "--gravity"),
        (3**9000, lambda n: spheropod.loss_and_grad(centre, "mars", 60, steps=5, friction_time=n), "--friction-time"),
    ]:
        with pytest.raises(ValueError) as e:
            call(n)
        flags = {"--gravity": "mars", "--force-cap": "60", "--steps": "5", flag: digits(n)}
        line = cli_error("simulate", "--design", design_file, *(f"{f}={v}" for f, v in flags.items()))
        assert str(e.value) == line, (str(e.value), line)
        assert f"… ({len(digits(n))} characters)" in line, line
    for n, kwargs, flag in [(-(2**20000), {}, "--seed"), (2**5000, {"iters": 2**5000}, "--iters"), (10**4000, {"study_seed": 10**4000}, "--study-seed")]:
        with pytest.raises(ValueError) as e:
            spheropod.optimize("mars", 60, n if flag == "--seed" else 0, "adam", steps=1, **kwargs)
        flags = {"--gravity": "mars", "--force-cap": "60", "--seed": "0", "--optimizer": "adam", "--steps": "1", flag: digits(n)}
        line = cli_error("optimize", *(f"{f}={v}" for f, v in flags.items()))
        assert str(e.value) == line, (str(e.value), line)
    assert capfd.readouterr().err == ""  # no "Exception ignored" traceback on stderr


def test_a_huge_int_is_refused_at_once():
    started = time.perf_counter()
    with pytest.raises(ValueError) as e:
        spheropod.optimize("mars", 60, 2**(10**8))  # 30 103 000 digits
    assert time.perf_counter() - started < 10
    with decimal.localcontext() as c:  # its first digits another way
        c.prec, c.Emax = 100, 10**12
        first = str(decimal.Decimal(2) ** (10**8)).replace(".", "")[:64]
    assert str(e.value).startswith(f"invalid value '{first}… (30103000 characters)' for '--seed <N>'"), str(e.value)[:300]


def test_the_first_digits_of_a_long_int_are_exact():
    rng = random.Random(21)
    cases = [10**e + d for e in (1300, 5000) for d in (-1, 0, 1)] + [123 * 10**2000, (10**3000 - 1) // 9, 2**30000, 3**20000]
    for _ in range(40):
        text = str(rng.randrange(1, 10)) + "".join(rng.choice("0123456789") for _ in range(rng.randrange(1300, 6000)))
        cut = rng.randrange(60, 90)
        with any_int_digits():
            cases.append(int(text[:cut] + rng.choice("09") * (len(text) - cut)))
    for n in cases:
        assert spheropod._leading_digits(n, 64) == (digits(n)[:64], len(digits(n)))


def test_a_long_number_is_shown_by_its_beginning_and_length_not_rewritten(centre):
    with pytest.raises(ValueError) as e:
        spheropod.loss_and_grad(centre, "mars", 60, steps=10**400)  # was "invalid value 'inf' ... got inf"
    assert str(e.value) == f"invalid value '1{'0' * 63}… (401 characters)' for '--steps <T>': must be at most 100000, got 1{'0' * 63}… (401 characters)"
    with pytest.raises(ValueError) as e:
        spheropod.loss_and_grad(centre, "1234567890123456789012345x", 60, steps=5)  # was rewritten as 1.2345678901234568e24x
    assert str(e.value).startswith("invalid value '1234567890123456789012345x' for '--gravity <G>': unknown environment '1234567890123456789012345x'")
    with pytest.raises(ValueError) as e:
        spheropod.loss_and_grad(centre, "mars", 60, steps=5, model="x" * 100_000)  # was 200 081 characters
    assert len(str(e.value)) < 300, len(str(e.value))


def test_a_seed_beyond_every_seed_says_so():
    with pytest.raises(ValueError, match="'--seed <N>': must be at most 18446744073709551615, got 18446744073709551616$"):
        spheropod.optimize("mars", 60, 2**64)  # was "must be a whole number >= 0"


@pytest.mark.parametrize("text", ["mo\u2028on", "mo\u2029on", "mo\u202eon", "mo\u2066on", "mo\u200eon"])
def test_line_separators_and_bidirectional_controls_are_escaped(centre, text):
    with pytest.raises(ValueError) as e:
        spheropod.loss_and_grad(centre, text, 60, steps=5)
    message = str(e.value)
    assert len(message.splitlines()) == 1 and text not in message, repr(message)
    assert message.startswith(f"invalid value 'mo\\u{{{ord(text[2]):x}}}on' for '--gravity <G>'"), repr(message)


def test_names_must_be_strings_and_lone_surrogates_are_escaped(centre):
    for kwargs, name in [(dict(engine=None), "engine"), (dict(model=b"spec"), "model")]:
        with pytest.raises(TypeError, match=f"^{name} must be a str, got "):  # was "'None' is not an instance of 'str'"
            spheropod.loss_and_grad(centre, "mars", 60, steps=5, **kwargs)
    with pytest.raises(TypeError, match="^method must be a str, got int"):
        spheropod.optimize("mars", 60, 0, 5)
    with pytest.raises(ValueError, match=r"^invalid value 'mo\\udc80on' for '--gravity <G>'"):  # was UnicodeEncodeError
        spheropod.loss_and_grad(centre, "mo\udc80on", 60, steps=5)


@pytest.mark.parametrize(
    "designs,error,message",
    [
        ([[0.0] * 11, [0.0] * 10], ValueError, "^designs must be an array of shape \\(n, 11\\) or \\(11,\\), got setting an array element"),
        ([[0.0] * 10 + [True]], TypeError, "^designs must be an array of real numbers, got an element of type bool$"),
        ([[0] * 10 + [True]], TypeError, "element of type bool$"),
        ([[0.0] * 10 + [None]], TypeError, "element of type NoneType$"),
        (np.array([["1.5"] * 11], dtype=object), TypeError, "element of type str$"),
        (np.array([[1j] * 11], dtype=object), TypeError, "element of type complex$"),
        ({"raw": [0.0] * 11}, TypeError, "element of type dict$"),
        ([[0.0] * 10 + [10**400]], ValueError, "^designs holds a number beyond the range of a float"),
    ],
)
def test_design_lists_and_object_arrays_are_checked_element_by_element(designs, error, message):
    # Before: numpy's own errors naming no argument, or the value silently taken (True as 1,
    # None as NaN, "1.5" as 1.5).
    with pytest.raises(error, match=message):
        spheropod.loss_and_grad(designs, "mars", 60, steps=5)


def test_to_theta_refuses_what_a_design_refuses():
    with pytest.raises(ValueError, match=r"^raw\[0\] = NaN is not a finite number$"):  # was an array of NaN
        spheropod.to_theta(np.full(11, np.nan))
    with pytest.raises(ValueError, match=r"^design 1: raw\[2\] = inf is not a finite number$"):
        spheropod.to_theta(np.array([np.zeros(11), [0, 0, np.inf] + [0] * 8]))
