"""Tests of the instruction guard's own logic (.ci/instructions.py): CI runs them before it."""
import sys
import unittest
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import instructions as guard  # noqa: E402

GOOD = """
tolerance = 0.03

[[workload]]
name = "grad"
args = ["grad", "--design", "{designs}"]
instructions = 1000000
reason = "first recorded"
"""


class Counts(unittest.TestCase):
    def test_the_recorded_file_reads_and_formats_back_to_itself(self):
        text = guard.COUNTS.read_text()
        counts = guard.parse_counts(text)
        self.assertGreaterEqual(len(counts.workloads), 10)
        self.assertEqual(guard.format_counts(counts), text)

    def test_a_round_trip_keeps_every_field_and_quotes(self):
        counts = guard.parse_counts(GOOD)
        counts.workloads[0].reason = 'the "solve" moved; a \\ too'
        again = guard.parse_counts(guard.format_counts(counts))
        self.assertEqual(again, counts)

    def test_a_count_without_a_reason_is_refused(self):
        for bad in ['reason = ""', 'reason = "   "']:
            with self.assertRaisesRegex(guard.GuardError, "workload 'grad': reason must say why"):
                guard.parse_counts(GOOD.replace('reason = "first recorded"', bad))
        with self.assertRaisesRegex(guard.GuardError, "reason must say why"):
            guard.parse_counts(GOOD.replace('reason = "first recorded"\n', ""))

    def test_bad_fields_are_named(self):
        cases = [
            (GOOD.replace("tolerance = 0.03", "tolerance = 3"), "tolerance must be"),
            (GOOD.replace("instructions = 1000000", "instructions = -5"), "instructions must be a positive integer"),
            (GOOD.replace("instructions = 1000000", 'instructions = "5"'), "instructions must be a positive integer"),
            (GOOD.replace('args = ["grad", "--design", "{designs}"]', "args = []"), "args must be"),
            (GOOD + GOOD.split("\n", 3)[3], "the name is used twice"),
            (GOOD.replace('reason = "first', 'colour = "red"\nreason = "first'), "unknown key 'colour'"),
            ("tolerance = 0.03\n", "no \\[\\[workload\\]\\] entries"),
            ("tolerance = ", "not TOML"),
        ]
        for text, message in cases:
            with self.assertRaisesRegex(guard.GuardError, message):
                guard.parse_counts(text, "counts.toml")


class Verdict(unittest.TestCase):
    w = guard.Workload("grad", ["grad"], 1_000_000, "first recorded")

    def test_within_the_tolerance_either_way_passes(self):
        for measured in [1_000_000, 1_029_999, 970_001]:
            self.assertIsNone(guard.verdict(self.w, measured, 0.03), measured)

    def test_a_growth_beyond_the_tolerance_fails_naming_the_workload_and_the_remedy(self):
        message = guard.verdict(self.w, 1_031_000, 0.03)
        self.assertIn("grad: 1,031,000 instructions, 3.1% more than the 1,000,000 recorded", message)
        self.assertIn('--record "why" --only grad', message)
        self.assertNotIn("\n", message)

    def test_a_fall_beyond_the_tolerance_fails_too(self):
        self.assertIn("3.1% fewer", guard.verdict(self.w, 969_000, 0.03))


class Collected(unittest.TestCase):
    def test_the_total_is_read_from_callgrinds_summary(self):
        stderr = "==12== Callgrind, a call-graph generating cache profiler\n==12== Events    : Ir\n==12== Collected : 208124685\n==12==\n==12== I   refs:      208,124,685\n"
        self.assertEqual(guard.collected(stderr), 208124685)

    def test_no_summary_is_an_error(self):
        with self.assertRaisesRegex(guard.GuardError, "no 'Collected' total"):
            guard.collected("valgrind: command not found\n")


if __name__ == "__main__":
    unittest.main()
