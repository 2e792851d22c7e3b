"""The golden cases of tests/fixtures/golden.json, through Python."""

import numpy as np

import spheropod


def rel_l2(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300)


def test_golden_cases(golden):
    for k, case in enumerate(golden):
        raw = np.array(case["raw"])
        assert rel_l2(spheropod.to_theta(raw), case["theta"]) < 1e-14, k
        loss, grad = spheropod.loss_and_grad(raw, case["gravity"], case["force_cap"], steps=case["steps"])
        assert loss.shape == (1,) and grad.shape == (1, 11)
        assert abs(loss[0] - case["loss"]) / abs(case["loss"]) <= case["loss_rel_tol"], k
        assert rel_l2(grad[0], case["grad_raw"]) <= case["grad_rel_tol"], k

        s = spheropod.simulate(raw, case["gravity"], case["force_cap"], steps=case["steps"])
        assert s["loss"][0] == loss[0], k  # the forward pass alone gives the same loss bit for bit
        assert rel_l2(s["masses"][0], case["masses"]) < 1e-13, k
        tol = max(case["loss_rel_tol"], 1e-9) * 10
        for name in ["d_x", "z_bar", "e_b2", "vz2", "E"]:
            g = case["terms"][name]
            assert abs(s[name][0] - g) / max(abs(g), 1e-12) <= tol, (k, name)
        assert s["dx"][0] == s["d_x"][0]
        substeps = 4 * case["steps"]
        m = case["metrics"]
        for name in ["body_contact_frac", "body_pen_max", "leg_overlap_max", "flight_frac"]:
            slack = 1.5 / substeps if name.endswith("frac") else 0.0
            o, g = s[name][0], m[name]
            assert abs(o - g) <= 1e-9 * (1 + abs(g)) or abs(o - g) <= slack, (k, name, o, g)
        for name in ["leg_contact_frac", "leg_normal_force_mean"]:
            assert s[name].shape == (1, 4)
            for i in range(4):
                g = m[name][i]
                slack = 1.5 / substeps if name.endswith("frac") else 1e-6 * (1 + abs(g))
                assert abs(s[name][0, i] - g) <= slack, (k, name, i)


def test_golden_cases_as_one_batch(golden):
    """A batch gives each design the numbers it gets alone, whatever its neighbours."""
    cases = [c for c in golden if c["steps"] == 200]
    g, a = cases[0]["gravity"], cases[0]["force_cap"]
    raws = np.array([c["raw"] for c in cases] * 5)
    loss, grad = spheropod.loss_and_grad(raws, g, a, steps=200)
    for i, r in enumerate(raws):
        l1, g1 = spheropod.loss_and_grad(r, g, a, steps=200)
        assert l1[0] == loss[i] and np.array_equal(g1[0], grad[i])
