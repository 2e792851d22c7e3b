//! Every worked case of SPEC's `golden.json` (an independent float64 implementation), within
//! each case's stated tolerances: masses, loss, its five terms, the SPEC 10 metrics and the
//! raw gradient.

use serde_json::Value;
use spheropod::model::Design;
use spheropod::sim::Scenario;

fn cases() -> Vec<Value> {
    let text = include_str!("fixtures/golden.json");
    let v: Value = serde_json::from_str(text).unwrap();
    v["cases"].as_array().unwrap().clone()
}

fn arr(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn rel_l2(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
    let den: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    num / den.max(1e-300)
}

#[test]
fn golden_cases_match_the_independent_implementation() {
    let mut failures = Vec::new();
    for (k, case) in cases().iter().enumerate() {
        let raw: [f64; 11] = arr(&case["raw"]).try_into().unwrap();
        let design = Design::from_raw(raw).unwrap();
        let scenario = Scenario::with_steps(
            case["gravity"].as_f64().unwrap(),
            case["force_cap"].as_f64().unwrap(),
            case["steps"].as_u64().unwrap() as usize,
        );
        let (eval, grad) = scenario.evaluate_with_gradient(&design);
        let loss_tol = case["loss_rel_tol"].as_f64().unwrap();
        let grad_tol = case["grad_rel_tol"].as_f64().unwrap();

        let theta = arr(&case["theta"]);
        assert!(rel_l2(&design.theta_spec(), &theta) < 1e-14, "case {k}: theta");
        assert!(rel_l2(&eval.masses, &arr(&case["masses"])) < 1e-13, "case {k}: masses");

        let loss = case["loss"].as_f64().unwrap();
        let loss_err = (eval.loss - loss).abs() / loss.abs();
        let terms = &case["terms"];
        let ours = [eval.terms.d_x, eval.terms.z_bar, eval.terms.e_b2, eval.terms.vz2, eval.terms.energy];
        let names = ["d_x", "z_bar", "e_b2", "vz2", "E"];
        for (name, o) in names.iter().zip(ours) {
            let g = terms[name].as_f64().unwrap();
            let e = (o - g).abs() / g.abs().max(1e-12);
            if e > loss_tol.max(1e-9) * 10.0 {
                failures.push(format!("case {k}: term {name} {o} vs {g} (rel {e:.2e})"));
            }
        }
        let grad_err = rel_l2(&grad.raw, &arr(&case["grad_raw"]));
        println!("case {k}: loss rel err {loss_err:.2e} (tol {loss_tol:.0e}), grad rel err {grad_err:.2e} (tol {grad_tol:.0e})");
        if loss_err > loss_tol {
            failures.push(format!("case {k}: loss {} vs {loss} (rel {loss_err:.2e})", eval.loss));
        }
        if grad_err > grad_tol {
            failures.push(format!(
                "case {k}: grad rel err {grad_err:.2e} > {grad_tol:.0e}\n ours {:?}\n gold {:?}",
                grad.raw,
                arr(&case["grad_raw"])
            ));
        }

        let m = &case["metrics"];
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
        let met = &eval.metrics;
        let scalar = [
            ("body_contact_frac", met.body_contact_frac),
            ("body_pen_max", met.body_pen_max),
            ("leg_overlap_max", met.leg_overlap_max),
            ("flight_frac", met.flight_frac),
        ];
        for (name, o) in scalar {
            let g = m[name].as_f64().unwrap();
            // Contact counts may differ by one substep where a sphere sits within rounding of
            // touch-down; fractions are in units of 1/S.
            let slack = if name.ends_with("frac") { 1.5 / scenario.substeps() as f64 } else { 0.0 };
            if !close(o, g) && (o - g).abs() > slack {
                failures.push(format!("case {k}: metric {name} {o} vs {g}"));
            }
        }
        for (name, o) in [("leg_contact_frac", met.leg_contact_frac), ("leg_normal_force_mean", met.leg_normal_force_mean)] {
            let g = arr(&m[name]);
            for i in 0..4 {
                let slack = if name.ends_with("frac") { 1.5 / scenario.substeps() as f64 } else { 1e-6 * (1.0 + g[i].abs()) };
                if (o[i] - g[i]).abs() > slack {
                    failures.push(format!("case {k}: metric {name}[{i}] {} vs {}", o[i], g[i]));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
