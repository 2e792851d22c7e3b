"""Batches release the GIL: two Python threads evaluating batches together finish faster
than one after the other."""

import threading
import time

import numpy as np

import spheropod


def test_two_threads_beat_sequential(centre):
    # One chunk of the lane width per call: one core each, so two threads can use two cores.
    u = np.tile(centre, (spheropod.LANE_WIDTH, 1))
    steps = 600

    def work():
        spheropod.loss_and_grad(u, "mars", 60, steps=steps)

    work()  # warm up
    best_seq, best_par = float("inf"), float("inf")
    for _ in range(3):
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
        if best_par < 0.8 * best_seq:
            break
    print(f"sequential {best_seq:.3f} s, two threads {best_par:.3f} s")
    assert best_par < 0.8 * best_seq, (best_seq, best_par)
