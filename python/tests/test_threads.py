"""Batches release the GIL: two Python threads evaluating batches together finish faster
than one after the other."""

import hashlib
import threading
import time

import numpy as np
import pytest

import spheropod


def batch(centre):
    # One chunk of the lane width: one core per call, so two threads can use two cores.
    return np.tile(centre, (spheropod.LANE_WIDTH, 1))


# Two threads that run one after the other (a held GIL) use one core: their CPU time over
# wall time measured 1.00 with a pure-Python loop as the work. Released, they overlap: 1.56 to
# 1.73 cores with spheropod's batches (each thread's Python loop between calls takes the GIL).
# They also take less wall time than one after the other, but how much less depends on the
# host, whose two vCPUs may share a physical core's SIMD units (a CI run measured 0.86 of the
# sequential time for spheropod while hashlib reached 0.68 in the same minute), and the best of
# a few rounds of a held GIL came to 0.91 by noise; so the bound on time is 0.95 and the
# overlap is the sharper test.
FASTER = 0.95
OVERLAP = 1.3


def won(seq, par, overlap):
    """Two threads finished faster than one after the other, and ran side by side."""
    return par < FASTER * seq and overlap > OVERLAP


def speedup(work, rounds):
    """Best (sequential, two threads) wall times of `work` over `rounds` rounds, and the
    two threads' CPU time over wall time in their best round."""
    work()  # warm up
    best_seq, best_par, overlap = float("inf"), float("inf"), 0.0
    for _ in range(rounds):
        t = time.perf_counter()
        work()
        work()
        best_seq = min(best_seq, time.perf_counter() - t)
        threads = [threading.Thread(target=work) for _ in range(2)]
        t, cpu = time.perf_counter(), time.process_time()
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        wall, cpu = time.perf_counter() - t, time.process_time() - cpu
        if wall < best_par:
            best_par, overlap = wall, cpu / wall
        if won(best_seq, best_par, overlap):
            break
    return best_seq, best_par, overlap


def test_the_gil_is_released_during_a_batch(centre):
    """While a batch runs in one thread, Python code runs in another."""
    u = np.tile(batch(centre), (4, 1))
    done = threading.Event()

    def work():
        spheropod.loss_and_grad(u, "mars", 60, steps=2000)
        done.set()

    th = threading.Thread(target=work)
    ticks = 0
    th.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0)
    th.join()
    assert ticks > 100, ticks


def test_two_threads_beat_sequential(centre):
    u = batch(centre)

    # Long enough (about 40 ms of one core a thread) that the machine's noise does not decide:
    # four calls, about 10 ms, once lost to it.
    def work():
        for _ in range(16):
            spheropod.loss_and_grad(u, "mars", 60, steps=2000)

    # Each round stops the search once two threads win; up to 10, since a neighbour on the host
    # can take the second core for seconds (a CI run once saw 0.76 over 5 rounds).
    seq, par, overlap = speedup(work, rounds=10)
    print(f"spheropod: sequential {seq:.3f} s, two threads {par:.3f} s using {overlap:.2f} cores")
    if not won(seq, par, overlap):
        # Is there a second core to be had at all? hashlib also runs without the GIL.
        buf = b"x" * (32 << 20)
        hseq, hpar, hoverlap = speedup(lambda: hashlib.sha256(buf).digest(), rounds=3)
        print(f"hashlib: sequential {hseq:.3f} s, two threads {hpar:.3f} s using {hoverlap:.2f} cores")
        if not won(hseq, hpar, hoverlap):
            pytest.skip(f"no second core free on this machine now (hashlib: {hseq:.3f} s vs {hpar:.3f} s, {hoverlap:.2f} cores)")
        seq, par, overlap = speedup(work, rounds=10)
    assert won(seq, par, overlap), (seq, par, overlap)
