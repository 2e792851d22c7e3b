"""Improve a design with scipy's L-BFGS-B, loss and exact gradient from one call (jac=True).

    python examples/python/lbfgs.py [--gravity mars] [--force-cap 60] [--steps 2000] [--iters 30]
"""

import argparse

import numpy as np
from scipy.optimize import minimize

import spheropod


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gravity", default="mars")
    p.add_argument("--force-cap", type=float, default=60.0)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--iters", type=int, default=30)
    a = p.parse_args(argv)

    def fun(u):
        loss, grad = spheropod.loss_and_grad(u, a.gravity, a.force_cap, steps=a.steps)
        return loss[0], grad[0]

    u0 = np.zeros(11)
    u0[8] = u0[9] = np.pi  # the SPEC-3 centre design: a trot
    l0, _ = fun(u0)
    res = minimize(fun, u0, jac=True, method="L-BFGS-B", options={"maxiter": a.iters})
    print(f"L-BFGS-B: loss {l0:.6f} -> {res.fun:.6f} in {res.nit} iterations, {res.nfev} evaluations")
    s = spheropod.simulate(res.x, a.gravity, a.force_cap, steps=a.steps)
    print(f"d_x = {s['dx'][0]:.3f} m, survivor: {bool(s['survivor'][0])}")
    print("theta:", " ".join(f"{n}={t:.4f}" for n, t in zip(spheropod.PARAM_NAMES, spheropod.to_theta(res.x))))
    assert res.fun < l0, "L-BFGS-B did not improve the design"
    return res


if __name__ == "__main__":
    main()
