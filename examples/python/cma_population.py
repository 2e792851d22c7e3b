"""CMA-ES with pycma, each whole population evaluated in one call (all cores, all lanes).

    python examples/python/cma_population.py [--gravity earth] [--force-cap 120] [--steps 2000] [--generations 20]
"""

import argparse

import cma
import numpy as np

import spheropod


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gravity", default="earth")
    p.add_argument("--force-cap", type=float, default=120.0)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--generations", type=int, default=20)
    p.add_argument("--popsize", type=int, default=2 * spheropod.LANE_WIDTH)
    a = p.parse_args(argv)

    u0 = np.zeros(11)
    u0[8] = u0[9] = np.pi
    first = spheropod.simulate(u0, a.gravity, a.force_cap, steps=a.steps)["loss"][0]
    es = cma.CMAEvolutionStrategy(u0, 0.5, {"popsize": a.popsize, "seed": 1, "verbose": -9})
    for _ in range(a.generations):
        population = np.array(es.ask())
        # One call for the whole population: the forward pass only (CMA-ES needs no gradient).
        losses = spheropod.simulate(population, a.gravity, a.force_cap, steps=a.steps)["loss"]
        es.tell(list(population), losses.tolist())
    best = es.result.xbest
    print(f"CMA-ES: loss {first:.6f} -> {es.result.fbest:.6f} after {es.result.iterations} generations of {a.popsize}")
    s = spheropod.simulate(best, a.gravity, a.force_cap, steps=a.steps)
    print(f"d_x = {s['dx'][0]:.3f} m, survivor: {bool(s['survivor'][0])}")
    assert es.result.fbest <= first
    return es


if __name__ == "__main__":
    main()
