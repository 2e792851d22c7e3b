//! `spheropod._spheropod`: the PyO3 extension behind the Python package `spheropod`.
//!
//! The Python layer (`python/spheropod/__init__.py`) converts its inputs to contiguous float64
//! arrays and calls the functions here, which give every argument as text to the library's
//! checks of the Python boundary (`spheropod::arguments`: the command line's parsers, bounds
//! and messages), release the GIL and evaluate the designs in parallel over all cores (rayon,
//! in chunks of the lane width) through the chosen engine, exactly as `spheropod simulate` /
//! `grad` do.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyInt, PyList, PyString};
use spheropod::arguments::{self, ArgumentError, TrialArguments, Vectors, WorldArguments};
use spheropod::parallel::{in_chunks_until, in_lane_batches};
use spheropod::study::store::Store;
use spheropod_core::model::design::{BOUNDS, N_MORPHOLOGY, N_PARAMS, PARAM_NAMES};
use spheropod_core::model::environment::{DESTINATIONS, ENVIRONMENTS, FORCE_CAPS};
use spheropod_core::model::Design;
use spheropod_core::optimize::{SimProblem, Unobserved};
use spheropod_core::sim::batch::{evaluate_batch, loss_and_gradient_batch, Case};
use spheropod_core::sim::{lane_width, Engine, Scenario, SurvivorCriteria};

/// A `ValueError` with `message` as the command line prints it (control characters escaped:
/// the text of a setting may hold any).
fn value_error(message: impl std::fmt::Display) -> PyErr {
    refused(ArgumentError::new(message))
}

/// A refused argument as a `ValueError`.
fn refused(e: ArgumentError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The text a number given from Python is read from by its flag's parser: an int's decimal
/// digits, exactly (an int beyond every integer type still gets the flag's message); a str as
/// it is: the package gives an int of more than 4096 bits as the text of its sign, first
/// digits and length (`spheropod._whole`); a float's short and exact text
/// ([`arguments::number_text`]).
fn number_text(value: &Bound<'_, PyAny>) -> PyResult<String> {
    if value.is_instance_of::<PyInt>() || value.is_instance_of::<PyString>() {
        Ok(value.str()?.to_string())
    } else {
        Ok(arguments::number_text(value.extract::<f64>()?))
    }
}

/// A gravity's text: an environment name, or a number's text.
fn gravity_text(value: &Bound<'_, PyAny>) -> PyResult<String> {
    if value.is_instance_of::<PyString>() {
        value.extract::<String>()
    } else {
        number_text(value)
    }
}

fn optional_text(value: Option<&Bound<'_, PyAny>>) -> PyResult<Option<String>> {
    value.map(number_text).transpose()
}

/// A whole number's text: an int's digits, or a str as the package gives a long int
/// ([`number_text`]); anything else is a `TypeError` naming `name`.
fn whole_text(value: &Bound<'_, PyAny>, name: &str) -> PyResult<String> {
    if value.is_instance_of::<PyInt>() || value.is_instance_of::<PyString>() {
        Ok(value.str()?.to_string())
    } else {
        Err(PyTypeError::new_err(format!("{name} must be an integer, got {}", value.get_type().name()?)))
    }
}

/// A whole number's text ([`whole_text`]); `None`: `default`.
fn int_text(value: Option<&Bound<'_, PyAny>>, name: &str, default: u64) -> PyResult<String> {
    value.map_or_else(|| Ok(default.to_string()), |v| whole_text(v, name))
}

/// The world's keyword arguments as the package gives them: a dict of Python keywords
/// ([`spheropod_core::limits::WorldField::keyword`]: `slope`, `mu`, `total_mass`, ...) to
/// numbers; `None` or a keyword left out is SPEC's value.
type World<'a, 'py> = Option<&'a Bound<'py, PyDict>>;

/// The world's keywords and their values' texts ([`number_text`] each), in the dict's order.
fn world_texts(world: World<'_, '_>) -> PyResult<Vec<(String, String)>> {
    let Some(world) = world else { return Ok(Vec::new()) };
    world.iter().map(|(k, v)| Ok((k.extract::<String>()?, number_text(&v)?))).collect()
}

/// The bounds keyword as the package gives it: a dict of parameter names to `(lo, hi)`;
/// `None`: SPEC's bounds.
type BoundsArg<'a, 'py> = Option<&'a Bound<'py, PyDict>>;

/// The bounds given as `--bound` texts, `NAME=LO,HI` ([`number_text`] each end).
fn bound_texts(bounds: BoundsArg<'_, '_>) -> PyResult<Vec<String>> {
    let Some(bounds) = bounds else { return Ok(Vec::new()) };
    bounds
        .iter()
        .map(|(k, v)| {
            let (lo, hi): (Bound<'_, PyAny>, Bound<'_, PyAny>) = v.extract()?;
            Ok(format!("{}={},{}", k.extract::<String>()?, number_text(&lo)?, number_text(&hi)?))
        })
        .collect()
}

/// The world's and the bounds' texts as the arguments' reader takes them (an unknown keyword
/// refused there).
fn world_arguments<'a>(texts: &'a [(String, String)], bounds: &'a [String]) -> PyResult<WorldArguments<'a>> {
    let world = WorldArguments::by_keyword(texts.iter().map(|(k, v)| (k.as_str(), v.as_str()))).map_err(refused)?;
    Ok(world.with_bounds(bounds.iter().map(String::as_str)))
}

/// The bounds given (SPEC's where none is), read as `--bound` reads them.
fn bounds_of(bounds: BoundsArg<'_, '_>) -> PyResult<spheropod_core::model::Bounds> {
    let texts = bound_texts(bounds)?;
    world_arguments(&[], &texts)?.bounds().map_err(refused)
}

fn scenario_of(
    gravity: &Bound<'_, PyAny>,
    force_cap: &Bound<'_, PyAny>,
    steps: Option<&Bound<'_, PyAny>>,
    friction_time: Option<&Bound<'_, PyAny>>,
    (model, controller): (&str, &str),
    (world, bounds): (World<'_, '_>, BoundsArg<'_, '_>),
) -> PyResult<Scenario> {
    let friction_time = optional_text(friction_time)?;
    let (world, bounds) = (world_texts(world)?, bound_texts(bounds)?);
    arguments::scenario_in(
        &gravity_text(gravity)?,
        &number_text(force_cap)?,
        &int_text(steps, "steps", 2000)?,
        friction_time.as_deref(),
        model,
        controller,
        &world_arguments(&world, &bounds)?,
    )
    .map_err(refused)
}

/// The numbers of a float64 array, row-major (no copy when it is contiguous).
fn numbers<'a>(array: &'a PyReadonlyArrayDyn<'_, f64>) -> std::borrow::Cow<'a, [f64]> {
    match array.as_slice() {
        Ok(s) => std::borrow::Cow::Borrowed(s),
        Err(_) => std::borrow::Cow::Owned(array.as_array().iter().copied().collect()),
    }
}

/// The designs of a float64 array of shape (n, 11) or (11,), with the design files' messages
/// (a 1-D array is one design, as a file with one object; rows are "design k" as in an array);
/// the shape is checked before any number is copied.
fn designs_of(array: &PyReadonlyArrayDyn<'_, f64>, vectors: Vectors, bounds: &spheropod_core::model::Bounds) -> PyResult<Vec<Design>> {
    let batch = arguments::batch(array.shape(), vectors).map_err(refused)?;
    arguments::designs(batch, &numbers(array), vectors, bounds).map_err(refused)
}

/// The shape of a design array, checked as [`designs_of`] checks it ([`arguments::batch`]),
/// before the package converts the array to float64: a broadcast or strided view of 10⁷ rows
/// was copied (880 MB) before it was refused. `field`: `raw` or `theta`.
#[pyfunction]
fn check_shape(shape: Vec<usize>, field: &str) -> PyResult<()> {
    let vectors = if field == "theta" { Vectors::Theta } else { Vectors::Raw };
    arguments::batch(&shape, vectors).map(|_| ()).map_err(refused)
}

/// How often the calling thread looks at Python's signals while a batch runs.
const SIGNAL_POLL: std::time::Duration = std::time::Duration::from_millis(50);

/// `batch` applied to `designs` in chunks of `unit` (a lane width for the engines, one design
/// for the dual-number world gradient), over all cores, on a thread of its own without the
/// GIL, while the calling thread looks at Python's signals every [`SIGNAL_POLL`]. A pending
/// signal's Python handler runs there; if it raises (Ctrl-C: `KeyboardInterrupt`), the chunks
/// not yet started are skipped, and the call raises it once the running ones end: within one
/// chunk's work, whatever the batch's size or horizon (a check every 256 designs had held
/// Ctrl-C for 111 s on 512 designs of a long horizon). The outputs are those of one call
/// over all the designs.
fn in_interruptible_chunks<T: Send>(
    py: Python<'_>,
    designs: &[Design],
    unit: usize,
    batch: impl Fn(&[Design]) -> Vec<T> + Sync + Send,
) -> PyResult<Vec<T>> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let (stop, done) = (AtomicBool::new(false), AtomicBool::new(false));
    std::thread::scope(|scope| {
        let worker = scope.spawn(|| {
            let out = in_chunks_until(designs, unit, &stop, &batch);
            done.store(true, Ordering::Release);
            out
        });
        loop {
            // Up to SIGNAL_POLL without the GIL, waking each millisecond to see whether the
            // batch is done (a sleep, not a spin: nothing of the batch's cores is taken).
            let finished = py.detach(|| {
                let started = std::time::Instant::now();
                while !done.load(Ordering::Acquire) && started.elapsed() < SIGNAL_POLL {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                done.load(Ordering::Acquire)
            });
            if finished {
                break;
            }
            if let Err(raised) = py.check_signals() {
                stop.store(true, Ordering::Relaxed);
                py.detach(move || worker.join()).ok();
                return Err(raised);
            }
        }
        match py.detach(move || worker.join()) {
            Ok(Some(out)) => Ok(out),
            Ok(None) => unreachable!("the batch stops only when this thread asks"),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}

/// A `ValueError` for design `k` if one of its run's `numbers` is not finite, as the command
/// line refuses such a run ([`spheropod_core::sim::output::first_non_finite`]): a world inside
/// the bounds can make the explicit step unstable, and a NaN or an infinity is no answer.
fn refuse_non_finite(k: usize, numbers: impl IntoIterator<Item = (String, f64)>) -> PyResult<()> {
    match spheropod_core::sim::output::first_non_finite(numbers) {
        None => Ok(()),
        Some(what) => Err(value_error(format!("{} and none is returned", spheropod_core::sim::output::unstable_run(k, &what)))),
    }
}

/// The losses (n,) and the gradients (n, 11) of a batch.
type LossAndGrad<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// Loss and `dL/du` of each row of `designs` (float64, (n, 11)), without the GIL, over all
/// cores and lanes.
#[pyfunction]
#[pyo3(signature = (designs, gravity, force_cap, steps=None, friction_time=None, engine="lanes", model="spec", controller="cpg",
    world=None, bounds=None))]
#[allow(clippy::too_many_arguments)]
fn loss_and_grad<'py>(
    py: Python<'py>,
    designs: PyReadonlyArrayDyn<'py, f64>,
    gravity: &Bound<'py, PyAny>,
    force_cap: &Bound<'py, PyAny>,
    steps: Option<&Bound<'py, PyAny>>,
    friction_time: Option<&Bound<'py, PyAny>>,
    engine: &str,
    model: &str,
    controller: &str,
    world: Option<&Bound<'py, PyDict>>,
    bounds: Option<&Bound<'py, PyDict>>,
) -> PyResult<LossAndGrad<'py>> {
    let scenario = scenario_of(gravity, force_cap, steps, friction_time, (model, controller), (world, bounds))?;
    let engine = arguments::engine(engine).map_err(refused)?;
    let designs = designs_of(&designs, Vectors::Raw, &scenario.bounds)?;
    let n = designs.len();
    let results = in_interruptible_chunks(py, &designs, lane_width(), |chunk| {
        let cases: Vec<Case> = chunk.iter().map(|d| (*d, scenario)).collect();
        loss_and_gradient_batch(engine, &cases)
    })?;
    let loss: Vec<f64> = results.iter().map(|(t, _)| t.loss(&scenario.loss_weights())).collect();
    for (k, ((terms, g), &l)) in results.iter().zip(&loss).enumerate() {
        refuse_non_finite(k, std::iter::once(("the loss".to_string(), l)).chain(terms.numbers()).chain(g.numbers()))?;
    }
    let grad: Vec<f64> = results.iter().flat_map(|(_, g)| g.raw).collect();
    let grad = PyArray1::from_vec(py, grad).reshape([n, N_PARAMS])?;
    Ok((PyArray1::from_vec(py, loss), grad))
}

/// Loss, its terms, the masses, the SPEC 10 metrics and the survivor verdict of each row of
/// `designs`, as a dict of numpy arrays.
#[pyfunction]
#[pyo3(signature = (designs, gravity, force_cap, steps=None, friction_time=None, engine="lanes", model="spec", controller="cpg",
    world=None, bounds=None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    designs: PyReadonlyArrayDyn<'py, f64>,
    gravity: &Bound<'py, PyAny>,
    force_cap: &Bound<'py, PyAny>,
    steps: Option<&Bound<'py, PyAny>>,
    friction_time: Option<&Bound<'py, PyAny>>,
    engine: &str,
    model: &str,
    controller: &str,
    world: Option<&Bound<'py, PyDict>>,
    bounds: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario_of(gravity, force_cap, steps, friction_time, (model, controller), (world, bounds))?;
    let engine = arguments::engine(engine).map_err(refused)?;
    let designs = designs_of(&designs, Vectors::Raw, &scenario.bounds)?;
    let n = designs.len();
    let evaluations = in_interruptible_chunks(py, &designs, lane_width(), |chunk| {
        let cases: Vec<Case> = chunk.iter().map(|d| (*d, scenario)).collect();
        evaluate_batch(engine, &cases)
    })?;
    for (k, e) in evaluations.iter().enumerate() {
        refuse_non_finite(k, e.numbers())?;
    }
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

/// The loss of each row of `designs` and its gradient with respect to the world, `dL/dg`,
/// `dL/d(slope in degrees)` and `dL/dmu`, as `grad --json`'s `grad_world` gives them (dual
/// numbers over the model's forward code, [`spheropod_core::sim::world_gradient`]): a dict of
/// arrays (n,) `loss`, `gravity`, `slope_deg`, `mu`.
#[pyfunction]
#[pyo3(signature = (designs, gravity, force_cap, steps=None, friction_time=None, model="spec", controller="cpg", world=None, bounds=None))]
#[allow(clippy::too_many_arguments)]
fn grad_world<'py>(
    py: Python<'py>,
    designs: PyReadonlyArrayDyn<'py, f64>,
    gravity: &Bound<'py, PyAny>,
    force_cap: &Bound<'py, PyAny>,
    steps: Option<&Bound<'py, PyAny>>,
    friction_time: Option<&Bound<'py, PyAny>>,
    model: &str,
    controller: &str,
    world: Option<&Bound<'py, PyDict>>,
    bounds: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario_of(gravity, force_cap, steps, friction_time, (model, controller), (world, bounds))?;
    let designs = designs_of(&designs, Vectors::Raw, &scenario.bounds)?;
    // The loss from the engines' forward pass, as `loss_and_grad` and `simulate` give it:
    // the dual numbers' real part differs from it in the last bits (num-dual divides by a
    // reciprocal), up to 7.6e-15 under the rigid model with `posture`. One forward pass in
    // lanes, a sixth of the dual-number pass's work.
    let evaluations = in_interruptible_chunks(py, &designs, lane_width(), |chunk| {
        let cases: Vec<Case> = chunk.iter().map(|d| (*d, scenario)).collect();
        evaluate_batch(Engine::Lanes, &cases)
    })?;
    let world = in_interruptible_chunks(py, &designs, 1, |chunk| {
        chunk.iter().map(|d| spheropod_core::sim::world_gradient(d, &scenario).1).collect()
    })?;
    for (k, (e, w)) in evaluations.iter().zip(&world).enumerate() {
        refuse_non_finite(k, e.numbers().chain(w.numbers()))?;
    }
    let out = PyDict::new(py);
    let column = |values: Vec<f64>| PyArray1::from_vec(py, values);
    out.set_item("loss", column(evaluations.iter().map(|e| e.loss).collect()))?;
    out.set_item("gravity", column(world.iter().map(|w| w.gravity).collect()))?;
    out.set_item("slope_deg", column(world.iter().map(|w| w.slope_deg).collect()))?;
    out.set_item("mu", column(world.iter().map(|w| w.mu).collect()))?;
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
    force_cap: &Bound<'_, PyAny>,
    steps: Option<&Bound<'_, PyAny>>,
    repeats: usize,
) -> PyResult<Vec<f64>> {
    let scenario = scenario_of(gravity, force_cap, steps, None, ("spec", "cpg"), (None, None))?;
    let designs = designs_of(&designs, Vectors::Raw, &scenario.bounds)?;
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

/// Physical values `theta` of raw vectors (same shape); every entry must be finite, as a
/// design's.
#[pyfunction]
#[pyo3(signature = (raw, bounds=None))]
fn to_theta<'py>(py: Python<'py>, raw: PyReadonlyArrayDyn<'py, f64>, bounds: BoundsArg<'_, 'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let bounds = bounds_of(bounds)?;
    let designs = designs_of(&raw, Vectors::Raw, &bounds)?;
    let n = designs.len();
    let flat: Vec<f64> = designs.iter().flat_map(|d| d.theta(&bounds)).collect();
    PyArray1::from_vec(py, flat).reshape([n, N_PARAMS])
}

/// Raw vectors of physical values `theta`; each bounded entry must lie strictly inside its bounds.
#[pyfunction]
#[pyo3(signature = (theta, bounds=None))]
fn to_raw<'py>(py: Python<'py>, theta: PyReadonlyArrayDyn<'py, f64>, bounds: BoundsArg<'_, 'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let designs = designs_of(&theta, Vectors::Theta, &bounds_of(bounds)?)?;
    let n = designs.len();
    let flat: Vec<f64> = designs.iter().flat_map(|d| d.raw).collect();
    PyArray1::from_vec(py, flat).reshape([n, N_PARAMS])
}

/// What a trial ran under besides its environment, force cap and seed, as JSON fields for the
/// package to add to each record: `model`, `controller`, `world` (every field of
/// [`spheropod_core::limits::WorldField`] by its Python keyword, gravity and force cap
/// excepted: the record has them) and `bounds` (each morphology parameter's `[lo, hi]`). The
/// command line's JSON gives the same settings where they are not SPEC's; here every one is
/// given, so that the rows of stores of different worlds have the same columns.
fn setup_json(settings: &spheropod::TrialSettings) -> serde_json::Value {
    let world: serde_json::Map<String, serde_json::Value> = spheropod_core::limits::WorldField::ALL
        .iter()
        .map(|&field| (field.keyword().to_string(), serde_json::json!(settings.world(field))))
        .collect();
    serde_json::json!({
        "model": settings.model.name(),
        "controller": settings.controller.name(),
        "world": world,
        "bounds": settings.bounds,
    })
}

/// One trial of co-optimisation with any method, as `spheropod optimize` runs it: every
/// setting read by the flag's parser, then checked as the trial settings are, before any
/// work. The record (and the survivor reasons) as JSON.
#[pyfunction]
#[pyo3(signature = (gravity, force_cap, seed, method="multistart", iters=None, steps=None, budget=None,
    final_design="last", grad_clip=None, study_seed=None, friction_time=None, engine="lanes", model="spec", controller="cpg",
    world=None, bounds=None))]
#[allow(clippy::too_many_arguments)]
fn optimize_json(
    py: Python<'_>,
    gravity: &Bound<'_, PyAny>,
    force_cap: &Bound<'_, PyAny>,
    seed: &Bound<'_, PyAny>,
    method: &str,
    iters: Option<&Bound<'_, PyAny>>,
    steps: Option<&Bound<'_, PyAny>>,
    budget: Option<&Bound<'_, PyAny>>,
    final_design: &str,
    grad_clip: Option<&Bound<'_, PyAny>>,
    study_seed: Option<&Bound<'_, PyAny>>,
    friction_time: Option<&Bound<'_, PyAny>>,
    engine: &str,
    model: &str,
    controller: &str,
    world: Option<&Bound<'_, PyDict>>,
    bounds: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let (gravity, force_cap, seed) = (gravity_text(gravity)?, number_text(force_cap)?, whole_text(seed, "seed")?);
    let iters = iters.map(|k| whole_text(k, "iters")).transpose()?;
    let (steps, study_seed) = (int_text(steps, "steps", 2000)?, int_text(study_seed, "study_seed", 0)?);
    let (budget, grad_clip, friction_time) = (optional_text(budget)?, optional_text(grad_clip)?, optional_text(friction_time)?);
    let (world, bounds) = (world_texts(world)?, bound_texts(bounds)?);
    let trial = arguments::trial_in(
        &TrialArguments {
            gravity: &gravity,
            force_cap: &force_cap,
            seed: &seed,
            method,
            iters: iters.as_deref(),
            steps: &steps,
            budget: budget.as_deref(),
            final_design,
            grad_clip: grad_clip.as_deref(),
            study_seed: &study_seed,
            friction_time: friction_time.as_deref(),
            engine,
            model,
            controller,
        },
        &world_arguments(&world, &bounds)?,
    )
    .map_err(refused)?;
    let (spec, settings) = (trial.spec, trial.settings);
    let record = py.detach(|| {
        let mut problem = SimProblem::with_engine(spec.scenario(&settings), trial.engine);
        spheropod_core::optimize::trial::run_trial_on(&spec, &settings, &mut Unobserved, &mut problem)
    });
    let record = record.map_err(value_error)?;
    let reasons = record.verdict(&settings.survivor).reasons;
    let doc = serde_json::json!({
        "record": record,
        "survivor_reasons": reasons,
        "budget": settings.budget_fpe(),
        "setup": setup_json(&settings),
    });
    Ok(doc.to_string())
}

/// The trials of a study store, opened read only, as JSON: a list of records with their
/// survivor reasons and the store's setup ([`setup_json`]: one study, one setup).
#[pyfunction]
fn read_store_json(py: Python<'_>, path: std::path::PathBuf) -> PyResult<String> {
    let doc = py.detach(|| -> Result<String, String> {
        let store = Store::open_read_only(&path).map_err(|e| e.to_string())?;
        let records = store.records().map_err(|e| e.to_string())?;
        let reasons = store.survivor_reasons().map_err(|e| e.to_string())?;
        let setup = setup_json(&store.config().trial);
        let rows: Vec<serde_json::Value> = records
            .iter()
            .map(|r| {
                let key = spheropod::study::store::TrialKey::new(&r.environment, r.force_cap, r.seed);
                serde_json::json!({ "record": r, "survivor_reasons": reasons.get(&key).cloned().unwrap_or_default(), "setup": setup })
            })
            .collect();
        Ok(serde_json::Value::Array(rows).to_string())
    });
    doc.map_err(value_error)
}

/// Run the lanes of this process at `width` from now on (1, 2, 4 or 8, one this CPU runs), or
/// at the CPU's widest (`None`); returns the choice it replaced. No number depends on it
/// ([`spheropod::simd::choose_lane_width`]).
#[pyfunction]
#[pyo3(signature = (width=None))]
fn set_lanes(width: Option<usize>) -> PyResult<Option<usize>> {
    spheropod::simd::choose_lane_width(width).map_err(|e| value_error(format!("lanes: {e}")))
}

/// The lane width the lanes engine runs now ([`set_lanes`], by default the CPU's widest).
#[pyfunction]
fn lanes() -> usize {
    lane_width()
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
    m.add_function(wrap_pyfunction!(check_shape, m)?)?;
    m.add_function(wrap_pyfunction!(grad_world, m)?)?;
    m.add_function(wrap_pyfunction!(set_lanes, m)?)?;
    m.add_function(wrap_pyfunction!(lanes, m)?)?;
    let world = PyDict::new(py);
    for field in spheropod_core::limits::WorldField::ALL {
        world.set_item(field.keyword(), field.spec())?;
    }
    m.add("WORLD_FIELDS", world)?;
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
    let destinations = PyDict::new(py);
    for e in DESTINATIONS {
        destinations.set_item(e.name, e.gravity)?;
    }
    m.add("DESTINATIONS", destinations)?;
    m.add("FORCE_CAPS", FORCE_CAPS.to_vec())?;
    m.add("LANE_WIDTH", lane_width())?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_SHOWN", spheropod::number::MAX_SHOWN)?;
    Ok(())
}
