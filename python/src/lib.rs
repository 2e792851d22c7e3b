//! `spheropod._spheropod`: the PyO3 extension behind the Python package `spheropod`.
//!
//! The Python layer (`python/spheropod/__init__.py`) converts its inputs to contiguous float64
//! arrays and calls the functions here, which read every setting with the command line's own
//! parsers (`spheropod::parse`: the same bounds, the same messages), release the GIL and evaluate the designs in parallel over all cores (rayon, in chunks of
//! the lane width) through the chosen engine, exactly as `spheropod simulate` / `grad` do.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyInt, PyList, PyString};
use spheropod::cli::study::TrialFlags;
use spheropod::parallel::in_lane_batches;
use spheropod::parse;
use spheropod::study::store::Store;
use spheropod_core::limits::MAX_DESIGNS;
use spheropod_core::model::constants::STEPS;
use spheropod_core::model::design::{theta_of, BOUNDS, N_MORPHOLOGY, N_PARAMS, PARAM_NAMES};
use spheropod_core::model::environment::{ENVIRONMENTS, FORCE_CAPS};
use spheropod_core::model::{Design, DesignFileProblem};
use spheropod_core::optimize::{FinalDesign, OptimizerKind, SimProblem, TrialSpec, Unobserved};
use spheropod_core::sim::batch::{evaluate_batch, loss_and_gradient_batch, Case};
use spheropod_core::sim::{lane_width, Engine, Model, Scenario, SurvivorCriteria};

/// A `ValueError` with `message` as the command line prints it: control characters escaped
/// (the text of a setting may hold any), and every number written out in more than 24
/// characters (`1e-300` in full) in its short exponent form, so the message stays one short line.
fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(short_numbers(&spheropod::cli::printable(&message.into())))
}

/// `message` with each run of digits and points longer than 24 characters that reads as a
/// number written in its exponent form (`0.000…01` as `1e-300`).
fn short_numbers(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut run = String::new();
    let flush = |run: &mut String, out: &mut String| {
        match run.parse::<f64>() {
            Ok(x) if run.len() > 24 => out.push_str(&format!("{x:e}")),
            _ => out.push_str(run),
        }
        run.clear();
    };
    for c in message.chars() {
        if c.is_ascii_digit() || c == '.' {
            run.push(c);
        } else {
            flush(&mut run, &mut out);
            out.push(c);
        }
    }
    flush(&mut run, &mut out);
    out
}

/// The message the command line prints for a bad value of `flag` (without its `error: `
/// prefix and its `(see 'spheropod --help')` hint).
fn invalid(text: &str, flag: &str, why: &str) -> PyErr {
    value_error(format!("invalid value '{text}' for '{flag}': {why}"))
}

/// A setting given as a number or a name, read by the command line's parser for `flag` from
/// its text, with the command line's message.
fn setting<T, E: std::fmt::Display>(text: String, flag: &str, parser: impl Fn(&str) -> Result<T, E>) -> PyResult<T> {
    parser(&text).map_err(|why| invalid(&text, flag, &why.to_string()))
}

/// A gravity: an environment name or a number of m/s², read as `--gravity` is.
fn gravity_of(value: &Bound<'_, PyAny>) -> PyResult<f64> {
    let text = if value.is_instance_of::<PyString>() { value.extract::<String>()? } else { format!("{}", value.extract::<f64>()?) };
    setting(text, "--gravity <G>", parse::gravity)
}

/// A friction time, read as `--friction-time` is; `None`: SPEC's.
fn friction_time_of(t: Option<f64>) -> PyResult<f64> {
    match t {
        None => Ok(spheropod_core::model::constants::FRICTION_TIME),
        Some(t) => setting(format!("{t}"), "--friction-time <TAU>", parse::friction_time),
    }
}

fn engine_of(name: &str) -> PyResult<Engine> {
    setting(name.to_string(), "--engine <ENGINE>", str::parse::<Engine>)
}

fn model_of(name: &str) -> PyResult<Model> {
    setting(name.to_string(), "--model <MODEL>", str::parse::<Model>)
}

/// A whole number's text, to be read by its flag's parser (so that one beyond every integer
/// type gets the flag's message); `None`: `default`.
fn int_text(value: Option<&Bound<'_, PyInt>>, default: usize) -> String {
    value.map_or_else(|| default.to_string(), |v| v.to_string())
}

fn scenario_of(gravity: &Bound<'_, PyAny>, force_cap: f64, steps: String, friction_time: Option<f64>, model: &str) -> PyResult<Scenario> {
    let gravity = gravity_of(gravity)?;
    let force_cap = setting(format!("{force_cap}"), "--force-cap <A>", parse::force_cap)?;
    let steps = setting(steps, "--steps <T>", parse::steps)?;
    let scenario =
        Scenario::with_steps(gravity, force_cap, steps).with_friction_time(friction_time_of(friction_time)?).with_model(model_of(model)?);
    scenario.validate().map_err(|e| value_error(e.to_string()))?;
    Ok(scenario)
}

/// The rows of a float64 array of shape (n, 11) or (11,), with the design file's messages
/// (a 1-D array is one design, as a file with one object; rows are "design k" as in an array).
fn rows_of(designs: &PyReadonlyArrayDyn<'_, f64>, field: &str) -> PyResult<(Vec<[f64; N_PARAMS]>, bool)> {
    let shape = designs.shape().to_vec();
    let single = shape.len() == 1;
    let (n, m) = match shape.as_slice() {
        [m] => (1, *m),
        [n, m] => (*n, *m),
        _ => {
            return Err(value_error(format!(
                "expected an array of shape (n, {N_PARAMS}) or ({N_PARAMS},) of {field} vectors, found shape {shape:?}"
            )))
        }
    };
    if m != N_PARAMS {
        let e = format!("field {field}: expected {N_PARAMS} numbers, found {m}");
        return Err(value_error(if single || n == 0 { e } else { format!("design 0: {e}") }));
    }
    if n == 0 {
        return Err(value_error("the design array is empty"));
    }
    // The design files' limit, before any copy: a batch beyond it is refused, not allocated.
    if n > MAX_DESIGNS {
        return Err(value_error(DesignFileProblem::TooMany { count: n, limit: MAX_DESIGNS }.to_string()));
    }
    let flat: Vec<f64> = match designs.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => designs.as_array().iter().copied().collect(),
    };
    let rows = flat.chunks_exact(N_PARAMS).map(|c| <[f64; N_PARAMS]>::try_from(c).expect("11")).collect();
    Ok((rows, single))
}

fn prefixed(single: bool, k: usize, e: impl std::fmt::Display) -> PyErr {
    value_error(if single { e.to_string() } else { format!("design {k}: {e}") })
}

fn designs_of(designs: &PyReadonlyArrayDyn<'_, f64>) -> PyResult<Vec<Design>> {
    let (rows, single) = rows_of(designs, "raw")?;
    rows.into_iter().enumerate().map(|(k, r)| Design::from_raw(r).map_err(|e| prefixed(single, k, e))).collect()
}

/// Designs a batch evaluates between two looks at Python's signals: a few hundred (a
/// multiple of every lane width), under a second of SPEC's horizon on two cores, so Ctrl-C
/// interrupts a long batch at once.
const SIGNAL_CHUNK: usize = 256;

/// `batch` applied to `designs` as [`in_lane_batches`] does, `SIGNAL_CHUNK` designs at a time
/// without the GIL; between chunks a pending signal's Python handler runs (Ctrl-C:
/// `KeyboardInterrupt`). The outputs are those of one call over all the designs.
fn in_interruptible_chunks<T: Send>(
    py: Python<'_>,
    designs: &[Design],
    batch: impl Fn(&[Design]) -> Vec<T> + Sync + Send,
) -> PyResult<Vec<T>> {
    let mut out = Vec::with_capacity(designs.len());
    for chunk in designs.chunks(SIGNAL_CHUNK) {
        out.extend(py.detach(|| in_lane_batches(chunk, &batch)));
        py.check_signals()?;
    }
    Ok(out)
}

/// The losses (n,) and the gradients (n, 11) of a batch.
type LossAndGrad<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// Loss and `dL/du` of each row of `designs` (float64, (n, 11)), without the GIL, over all
/// cores and lanes.
#[pyfunction]
#[pyo3(signature = (designs, gravity, force_cap, steps=None, friction_time=None, engine="lanes", model="spec"))]
#[allow(clippy::too_many_arguments)]
fn loss_and_grad<'py>(
    py: Python<'py>,
    designs: PyReadonlyArrayDyn<'py, f64>,
    gravity: &Bound<'py, PyAny>,
    force_cap: f64,
    steps: Option<&Bound<'py, PyInt>>,
    friction_time: Option<f64>,
    engine: &str,
    model: &str,
) -> PyResult<LossAndGrad<'py>> {
    let scenario = scenario_of(gravity, force_cap, int_text(steps, STEPS), friction_time, model)?;
    let engine = engine_of(engine)?;
    let designs = designs_of(&designs)?;
    let n = designs.len();
    let results = in_interruptible_chunks(py, &designs, |chunk| {
        let cases: Vec<Case> = chunk.iter().map(|d| (*d, scenario)).collect();
        loss_and_gradient_batch(engine, &cases)
    })?;
    let loss: Vec<f64> = results.iter().map(|(t, _)| t.loss()).collect();
    let grad: Vec<f64> = results.iter().flat_map(|(_, g)| g.raw).collect();
    let grad = PyArray1::from_vec(py, grad).reshape([n, N_PARAMS])?;
    Ok((PyArray1::from_vec(py, loss), grad))
}

/// Loss, its terms, the masses, the SPEC 10 metrics and the survivor verdict of each row of
/// `designs`, as a dict of numpy arrays.
#[pyfunction]
#[pyo3(signature = (designs, gravity, force_cap, steps=None, friction_time=None, engine="lanes", model="spec"))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    designs: PyReadonlyArrayDyn<'py, f64>,
    gravity: &Bound<'py, PyAny>,
    force_cap: f64,
    steps: Option<&Bound<'py, PyInt>>,
    friction_time: Option<f64>,
    engine: &str,
    model: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario_of(gravity, force_cap, int_text(steps, STEPS), friction_time, model)?;
    let engine = engine_of(engine)?;
    let designs = designs_of(&designs)?;
    let n = designs.len();
    let evaluations = in_interruptible_chunks(py, &designs, |chunk| {
        let cases: Vec<Case> = chunk.iter().map(|d| (*d, scenario)).collect();
        evaluate_batch(engine, &cases)
    })?;
    let criteria = SurvivorCriteria::default();
    let out = PyDict::new(py);
    let column = |f: &dyn Fn(&spheropod_core::sim::Evaluation) -> f64| PyArray1::from_vec(py, evaluations.iter().map(f).collect());
    out.set_item("loss", column(&|e| e.loss))?;
    out.set_item("dx", column(&|e| e.terms.d_x))?;
    out.set_item("d_x", column(&|e| e.terms.d_x))?;
    out.set_item("z_bar", column(&|e| e.terms.z_bar))?;
    out.set_item("e_b2", column(&|e| e.terms.e_b2))?;
    out.set_item("vz2", column(&|e| e.terms.vz2))?;
    out.set_item("E", column(&|e| e.terms.energy))?;
    out.set_item("body_contact_frac", column(&|e| e.metrics.body_contact_frac))?;
    out.set_item("body_pen_max", column(&|e| e.metrics.body_pen_max))?;
    out.set_item("leg_overlap_max", column(&|e| e.metrics.leg_overlap_max))?;
    out.set_item("flight_frac", column(&|e| e.metrics.flight_frac))?;
    let per_leg = |f: &dyn Fn(&spheropod_core::sim::Evaluation) -> [f64; 4]| {
        PyArray1::from_vec(py, evaluations.iter().flat_map(f).collect()).reshape([n, 4])
    };
    out.set_item("leg_contact_frac", per_leg(&|e| e.metrics.leg_contact_frac)?)?;
    out.set_item("leg_normal_force_mean", per_leg(&|e| e.metrics.leg_normal_force_mean)?)?;
    let masses: Vec<f64> = evaluations.iter().flat_map(|e| e.masses).collect();
    out.set_item("masses", PyArray1::from_vec(py, masses).reshape([n, 5])?)?;
    let verdicts: Vec<_> = evaluations.iter().map(|e| criteria.judge(e.terms.d_x, &e.metrics)).collect();
    let survivor: Vec<bool> = verdicts.iter().map(|v| v.survivor).collect();
    out.set_item("survivor", PyArray1::from_vec(py, survivor))?;
    let reasons = PyList::empty(py);
    for v in &verdicts {
        reasons.append(v.reasons.clone())?;
    }
    out.set_item("survivor_reasons", reasons)?;
    Ok(out)
}

/// The batch of [`loss_and_grad`] evaluated `repeats` times from Rust alone (no Python between
/// the runs): the seconds of each run. For measuring what the Python layer adds (docs/PYTHON.md).
#[pyfunction]
#[pyo3(signature = (designs, gravity, force_cap, steps=None, repeats=5))]
fn rust_batch_seconds(
    py: Python<'_>,
    designs: PyReadonlyArrayDyn<'_, f64>,
    gravity: &Bound<'_, PyAny>,
    force_cap: f64,
    steps: Option<&Bound<'_, PyInt>>,
    repeats: usize,
) -> PyResult<Vec<f64>> {
    let scenario = scenario_of(gravity, force_cap, int_text(steps, STEPS), None, "spec")?;
    let designs = designs_of(&designs)?;
    Ok(py.detach(|| {
        (0..repeats)
            .map(|_| {
                let t = std::time::Instant::now();
                let results = in_lane_batches(&designs, |chunk| {
                    let cases: Vec<Case> = chunk.iter().map(|d| (*d, scenario)).collect();
                    loss_and_gradient_batch(Engine::Lanes, &cases)
                });
                std::hint::black_box(&results);
                t.elapsed().as_secs_f64()
            })
            .collect()
    }))
}

/// Physical values `theta` of raw vectors (same shape).
#[pyfunction]
fn to_theta<'py>(py: Python<'py>, raw: PyReadonlyArrayDyn<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (rows, _) = rows_of(&raw, "raw")?;
    let n = rows.len();
    let flat: Vec<f64> = rows.iter().flat_map(theta_of).collect();
    PyArray1::from_vec(py, flat).reshape([n, N_PARAMS])
}

/// Raw vectors of physical values `theta`; each bounded entry must lie strictly inside its bounds.
#[pyfunction]
fn to_raw<'py>(py: Python<'py>, theta: PyReadonlyArrayDyn<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (rows, single) = rows_of(&theta, "theta")?;
    let n = rows.len();
    let mut flat = Vec::with_capacity(n * N_PARAMS);
    for (k, r) in rows.into_iter().enumerate() {
        flat.extend(Design::from_theta(r).map_err(|e| prefixed(single, k, e))?.raw);
    }
    PyArray1::from_vec(py, flat).reshape([n, N_PARAMS])
}

/// One trial of co-optimisation with any method, as `spheropod optimize` runs it: every
/// setting read by the flag's parser, then checked as the trial settings are, before any
/// work. The record (and the survivor reasons) as JSON.
#[pyfunction]
#[pyo3(signature = (gravity, force_cap, seed, method="multistart", iters=None, steps=None, budget=None,
    final_design="last", grad_clip=None, study_seed=None, friction_time=None, engine="lanes", model="spec"))]
#[allow(clippy::too_many_arguments)]
fn optimize_json(
    py: Python<'_>,
    gravity: &Bound<'_, PyAny>,
    force_cap: f64,
    seed: &Bound<'_, PyInt>,
    method: &str,
    iters: Option<&Bound<'_, PyInt>>,
    steps: Option<&Bound<'_, PyInt>>,
    budget: Option<f64>,
    final_design: &str,
    grad_clip: Option<f64>,
    study_seed: Option<&Bound<'_, PyInt>>,
    friction_time: Option<f64>,
    engine: &str,
    model: &str,
) -> PyResult<String> {
    let gravity = gravity_of(gravity)?;
    let force_cap = setting(format!("{force_cap}"), "--force-cap <A>", parse::force_cap)?;
    let seed = setting(seed.to_string(), "--seed <N>", parse::seed)?;
    let optimizer = setting(method.to_string(), "--optimizer <NAME>", str::parse::<OptimizerKind>)?;
    let budget = budget.map(|b| setting(format!("{b}"), "--budget <FPE>", parse::budget)).transpose()?;
    let final_design = setting(final_design.to_string(), "--final-design <WHICH>", str::parse::<FinalDesign>)?;
    let iters = iters.map(|k| setting(k.to_string(), "--iters <K>", parse::iters)).transpose()?;
    let steps = steps.map(|t| setting(t.to_string(), "--steps <T>", parse::steps)).transpose()?;
    let grad_clip = grad_clip.map(|c| setting(format!("{c}"), "--grad-clip <C>", parse::grad_clip)).transpose()?;
    let study_seed = study_seed.map(|s| setting(s.to_string(), "--study-seed <S>", parse::study_seed)).transpose()?;
    let friction_time = friction_time_of(friction_time)?;
    let engine = engine_of(engine)?;
    let model = model_of(model)?;
    // The trial settings as `spheropod optimize` makes them from its flags (a setting left
    // out keeps its default, `K` the method's own).
    let flags = TrialFlags {
        optimizer: Some(optimizer),
        budget,
        final_design: Some(final_design),
        iters,
        steps,
        grad_clip,
        study_seed,
        friction_time: Some(friction_time),
        model: Some(model),
    };
    let settings = flags.settings().map_err(|e| value_error(e.to_string()))?;
    let spec = TrialSpec { environment: spheropod::study::config::environment_name_for(gravity), gravity, force_cap, seed };
    spec.scenario(&settings).validate().map_err(|e| value_error(e.to_string()))?;
    let record = py.detach(|| {
        let mut problem = SimProblem::with_engine(spec.scenario(&settings), engine);
        spheropod_core::optimize::trial::run_trial_on(&spec, &settings, &mut Unobserved, &mut problem)
    });
    let record = record.map_err(|e| value_error(e.to_string()))?;
    let reasons = record.verdict(&settings.survivor).reasons;
    let doc = serde_json::json!({ "record": record, "survivor_reasons": reasons, "budget": settings.budget_fpe() });
    Ok(doc.to_string())
}

/// The trials of a study store, opened read only, as JSON: a list of records with their
/// survivor reasons.
#[pyfunction]
fn read_store_json(py: Python<'_>, path: std::path::PathBuf) -> PyResult<String> {
    let doc = py.detach(|| -> Result<String, String> {
        let store = Store::open_read_only(&path).map_err(|e| e.to_string())?;
        let records = store.records().map_err(|e| e.to_string())?;
        let reasons = store.survivor_reasons().map_err(|e| e.to_string())?;
        let rows: Vec<serde_json::Value> = records
            .iter()
            .map(|r| {
                let key = spheropod::study::store::TrialKey::new(&r.environment, r.force_cap, r.seed);
                serde_json::json!({ "record": r, "survivor_reasons": reasons.get(&key).cloned().unwrap_or_default() })
            })
            .collect();
        Ok(serde_json::Value::Array(rows).to_string())
    });
    doc.map_err(value_error)
}

/// Run the command line with these arguments (the first names the program), in this process
/// (`spheropod::cli::run`, what the binary runs), each given to it as the OS's bytes (a str
/// encoded as `os.fsencode` does, undecodable bytes included). Returns its exit code (0, or 2
/// after its `error: ...` line), for the caller to exit with or not.
#[pyfunction]
fn main(py: Python<'_>, argv: Vec<std::ffi::OsString>) -> i32 {
    py.detach(|| spheropod::cli::run(argv))
}

#[pymodule]
fn _spheropod(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_function(wrap_pyfunction!(loss_and_grad, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(to_theta, m)?)?;
    m.add_function(wrap_pyfunction!(to_raw, m)?)?;
    m.add_function(wrap_pyfunction!(optimize_json, m)?)?;
    m.add_function(wrap_pyfunction!(read_store_json, m)?)?;
    m.add_function(wrap_pyfunction!(main, m)?)?;
    m.add_function(wrap_pyfunction!(rust_batch_seconds, m)?)?;
    m.add("PARAM_NAMES", PARAM_NAMES.to_vec())?;
    let bounds = PyDict::new(py);
    for j in 0..N_MORPHOLOGY {
        bounds.set_item(PARAM_NAMES[j], BOUNDS[j])?;
    }
    m.add("BOUNDS", bounds)?;
    let envs = PyDict::new(py);
    for e in ENVIRONMENTS {
        envs.set_item(e.name, e.gravity)?;
    }
    m.add("ENVIRONMENTS", envs)?;
    m.add("FORCE_CAPS", FORCE_CAPS.to_vec())?;
    m.add("LANE_WIDTH", lane_width())?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
