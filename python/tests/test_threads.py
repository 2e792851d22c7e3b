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


def speedup(work, rounds):
    """Best (sequential, two threads) wall times of `work` over `rounds` rounds."""
    work()  # warm up
    best_seq, best_par = float("inf"), float("inf")
    for _ in range(rounds):
        t = time.perf_counter()
        work()
        work()
        best_seq = min(best_seq, time.perf_counter() - t)
        threads = [threading.Thread(target=work) for _ in range(2)]
        t = time.perf_counter()
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        best_par = min(best_par, time.perf_counter() - t)
        if best_par < 0.75 * best_seq:
            break
    return best_seq, best_par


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
    seq, par = speedup(work, rounds=10)
    print(f"spheropod: sequential {seq:.3f} s, two threads {par:.3f} s")
    if par >= 0.75 * seq:
        # Is there a second core to be had at all? hashlib also runs without the GIL.
        buf = b"x" * (32 << 20)
        hseq, hpar = speedup(lambda: hashlib.sha256(buf).digest(), rounds=3)
        print(f"hashlib: sequential {hseq:.3f} s, two threads {hpar:.3f} s")
        if hpar >= 0.75 * hseq:
            pytest.skip(f"no second core free on this machine now (hashlib: {hseq:.3f} s vs {hpar:.3f} s)")
        seq, par = speedup(work, rounds=10)
    assert par < 0.75 * seq, (seq, par)
