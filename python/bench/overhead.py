"""What Python adds over the Rust call, for a batch of loss-and-gradient evaluations.

    python python/bench/overhead.py [--n 64] [--steps 2000] [--rounds 5]

Each round times the batch once from Rust alone (`_spheropod.rust_batch_seconds`: the same
par_chunks(lane_width()) loop over `loss_and_gradient_batch` that `loss_and_grad` runs, with
no Python between) and once through `spheropod.loss_and_grad` (conversion, checks, GIL
release, numpy outputs), interleaved; the overhead is min(Python) / min(Rust) - 1. On a shared
machine that ratio is as noisy as the machine; so the script also measures the Python layer's
fixed cost alone, the same batch at T = 1 (where the simulation costs next to nothing), Python
minus Rust over many calls, and gives it as a share of the T = 2000 batch.
"""

import argparse
import time

import numpy as np

import spheropod
from spheropod import _spheropod


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=64)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--rounds", type=int, default=5)
    a = p.parse_args()
    rng = np.random.default_rng(0)
    u = rng.normal(0, 0.5, size=(a.n, 11))
    u[:, 8:] = rng.uniform(0, 2 * np.pi, size=(a.n, 3))
    designs = u.tolist()  # a plain list: the Python side converts it, as a user's input
    spheropod.loss_and_grad(u[: spheropod.LANE_WIDTH], "mars", 60, steps=a.steps)  # warm up
    rust, py = [], []
    for _ in range(a.rounds):
        rust += _spheropod.rust_batch_seconds(u, "mars", 60.0, a.steps, 1)
        t = time.perf_counter()
        spheropod.loss_and_grad(designs, "mars", 60, steps=a.steps)
        py.append(time.perf_counter() - t)
    r, q = min(rust), min(py)
    print(f"batch of {a.n} gradients, T = {a.steps}: Rust {r * 1e3:.1f} ms, Python {q * 1e3:.1f} ms "
          f"(min of {a.rounds}); overhead {100 * (q / r - 1):+.2f}%")
    print(f"medians: Rust {np.median(rust) * 1e3:.1f} ms, Python {np.median(py) * 1e3:.1f} ms")

    calls = 2000
    tiny_rust = min(_spheropod.rust_batch_seconds(u, "mars", 60.0, 1, calls))
    tiny_py = []
    for _ in range(calls):
        t = time.perf_counter()
        spheropod.loss_and_grad(designs, "mars", 60, steps=1)
        tiny_py.append(time.perf_counter() - t)
    fixed = min(tiny_py) - tiny_rust
    print(f"the Python layer alone (T = 1, min of {calls}): Python {min(tiny_py) * 1e6:.1f} us - Rust "
          f"{tiny_rust * 1e6:.1f} us = {fixed * 1e6:.1f} us per call = {100 * fixed / r:.3f}% of the T = {a.steps} batch")


if __name__ == "__main__":
    main()
