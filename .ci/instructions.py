#!/usr/bin/env python3
"""The guard on the work the commands do (issue 33): the instructions (callgrind's Ir) that the
workloads users run execute, against the counts kept in benches/instructions/counts.toml.

    python3 .ci/instructions.py [--binary PATH]            check (CI): exit 1 if a count moved more than the tolerance
    python3 .ci/instructions.py --record "why" [--only N]  measure and write the new counts, with the reason

Instruction counts, not times: this machine is shared and noisy, and callgrind counts the same
binary's work to a few parts in a million from run to run. Under valgrind the CPU it emulates
has no AVX-512, so the lanes run at pulp's AVX2 width (4) on every machine CI runs on: the counts
follow the code, not the host. A count that grows more than the tolerance (3%) fails CI until
the change that made it records the new count and the reason in the same commit; one that falls
as far fails too, so that the recorded count stays tight (a guard at an old, higher count would
let the next regression through unseen).

Stdlib only: CI runs it before any venv exists.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import os
import re
import subprocess
import sys
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
COUNTS = ROOT / "benches" / "instructions" / "counts.toml"
HEADER = """\
# The instructions (callgrind's Ir) each workload executes, checked in CI by
# `python3 .ci/instructions.py` (docs/PERFORMANCE.md, "The instruction guard"). CI fails when a
# count moves more than `tolerance` (either way). A change that moves one on purpose records the
# new count and says why, in the same commit: `python3 .ci/instructions.py --record "why"`.
# Placeholders in args: {designs} is benches/instructions/designs4.json, {tmp} a fresh folder.
"""
COLLECTED = re.compile(r"^==\d+== Collected : (\d+)\s*$", re.MULTILINE)


@dataclass
class Workload:
    """One command as users run it, and the instructions it was last recorded to execute."""

    name: str
    args: list[str]
    instructions: int
    reason: str


@dataclass
class Counts:
    """The file's contents: the tolerance and the workloads, in order."""

    tolerance: float
    workloads: list[Workload]


class GuardError(Exception):
    """A one-line reason the guard cannot run or refuses the counts file."""


def parse_counts(text: str, origin: str = str(COUNTS)) -> Counts:
    """The counts file, every field checked: a missing or empty reason is refused."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise GuardError(f"{origin}: not TOML: {e}") from None
    tolerance = data.get("tolerance")
    if not isinstance(tolerance, (int, float)) or not 0 < tolerance < 1:
        raise GuardError(f"{origin}: tolerance must be a number strictly between 0 and 1, got {tolerance!r}")
    entries = data.get("workload")
    if not isinstance(entries, list) or not entries:
        raise GuardError(f"{origin}: no [[workload]] entries")
    workloads, names = [], set()
    for k, e in enumerate(entries):
        where = f"{origin}: workload {k + 1}"
        name = e.get("name")
        if not isinstance(name, str) or not name:
            raise GuardError(f"{where}: name must be a non-empty string")
        where = f"{origin}: workload {name!r}"
        if name in names:
            raise GuardError(f"{where}: the name is used twice")
        names.add(name)
        args = e.get("args")
        if not isinstance(args, list) or not args or not all(isinstance(a, str) for a in args):
            raise GuardError(f"{where}: args must be a non-empty list of strings")
        count = e.get("instructions")
        if not isinstance(count, int) or isinstance(count, bool) or count <= 0:
            raise GuardError(f"{where}: instructions must be a positive integer, got {count!r}")
        reason = e.get("reason")
        if not isinstance(reason, str) or not reason.strip():
            raise GuardError(f"{where}: reason must say why the count is what it is")
        unknown = set(e) - {"name", "args", "instructions", "reason"}
        if unknown:
            raise GuardError(f"{where}: unknown key {sorted(unknown)[0]!r}")
        workloads.append(Workload(name, args, count, reason.strip()))
    return Counts(float(tolerance), workloads)


def toml_string(s: str) -> str:
    """A TOML basic string."""
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def format_counts(counts: Counts) -> str:
    """The counts file, in the one layout `--record` writes (parse_counts reads it back)."""
    out = [HEADER, f"tolerance = {counts.tolerance}\n"]
    for w in counts.workloads:
        out.append("\n[[workload]]\n")
        out.append(f"name = {toml_string(w.name)}\n")
        out.append("args = [" + ", ".join(toml_string(a) for a in w.args) + "]\n")
        out.append(f"instructions = {w.instructions}\n")
        out.append(f"reason = {toml_string(w.reason)}\n")
    return "".join(out)


def collected(stderr: str) -> int:
    """callgrind's total of executed instructions, from its summary line on stderr."""
    found = COLLECTED.findall(stderr)
    if len(found) != 1:
        raise GuardError("callgrind printed no 'Collected' total (is valgrind installed and working?)")
    return int(found[0])


def verdict(w: Workload, measured: int, tolerance: float) -> str | None:
    """None where `measured` is within the tolerance of the recorded count, else the one-line
    failure: what moved, by how much, and what to do."""
    change = measured / w.instructions - 1.0
    if abs(change) <= tolerance:
        return None
    direction = "more" if change > 0 else "fewer"
    return (
        f"{w.name}: {measured:,} instructions, {abs(change):.1%} {direction} than the {w.instructions:,} recorded "
        f"in {COUNTS.relative_to(ROOT)} (tolerance {tolerance:.0%}); if the change is meant, record the new count "
        f"and its reason in the same commit: python3 .ci/instructions.py --record \"why\" --only {w.name}"
    )


def measure(w: Workload, binary: Path) -> int:
    """The instructions one workload executes: its command under callgrind, one thread."""
    with tempfile.TemporaryDirectory(prefix="spheropod-instructions-") as tmp:
        designs = str(ROOT / "benches" / "instructions" / "designs4.json")
        args = [a.replace("{designs}", designs).replace("{tmp}", tmp) for a in w.args]
        env = dict(os.environ, RAYON_NUM_THREADS="1")
        cmd = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", str(binary), *args]
        try:
            run = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        except FileNotFoundError:
            raise GuardError("valgrind is not installed (Debian: apt-get install valgrind)") from None
        if run.returncode != 0:
            lines = [l for l in run.stderr.splitlines() if not l.startswith("==")]
            last = lines[-1] if lines else f"exit {run.returncode}"
            raise GuardError(f"{w.name}: `spheropod {' '.join(w.args)}` failed: {last}")
        return collected(run.stderr)


def measure_all(workloads: list[Workload], binary: Path) -> list[int]:
    """Every workload's count, as many at once as there are cores (each is one thread)."""
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        return list(pool.map(lambda w: measure(w, binary), workloads))


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--binary", type=Path, default=ROOT / "target" / "release" / "spheropod")
    p.add_argument("--record", metavar="REASON", help="write the measured counts with this reason")
    p.add_argument("--only", metavar="NAME", action="append", help="only this workload (repeatable)")
    a = p.parse_args(argv)
    try:
        counts = parse_counts(COUNTS.read_text())
        if a.record is not None and not a.record.strip():
            raise GuardError("--record: the reason is empty")
        chosen = [w for w in counts.workloads if not a.only or w.name in a.only]
        missing = set(a.only or []) - {w.name for w in counts.workloads}
        if missing:
            raise GuardError(f"--only: no workload named {sorted(missing)[0]!r} in {COUNTS.relative_to(ROOT)}")
        if not a.binary.is_file():
            raise GuardError(f"{a.binary}: no such binary (build it: cargo build --release)")
        measured = measure_all(chosen, a.binary)
    except GuardError as e:
        print(f"instructions: {e}", file=sys.stderr)
        return 2
    failures = []
    print(f"{'workload':<28} {'recorded':>15} {'measured':>15} {'change':>8}")
    for w, m in zip(chosen, measured):
        print(f"{w.name:<28} {w.instructions:>15,} {m:>15,} {m / w.instructions - 1:>+8.2%}")
        if a.record is not None:
            w.instructions, w.reason = m, a.record.strip()
        elif (v := verdict(w, m, counts.tolerance)) is not None:
            failures.append(v)
    if a.record is not None:
        COUNTS.write_text(format_counts(counts))
        print(f"recorded {len(chosen)} counts in {COUNTS.relative_to(ROOT)}")
        return 0
    for f in failures:
        print(f"instructions: {f}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
