//! The configuration of a study (SPEC 9–10): which environments, force caps and seeds, which
//! optimiser and how long, the exploration noise and the survivor thresholds.
//!
//! The default is built in ([`StudyConfig::default`], SPEC's full study of 900 trials).
//! `spheropod study --print-config` prints it as TOML; a file passed back with `--config` may
//! give any subset of the keys (unknown keys are refused), and command-line flags override the
//! file. When the optimiser is changed and `iters` is not given, `K` is that optimiser's
//! default (300 for Adam, 1000 for SGD).

use crate::model::environment::{environment_named, environment_with_gravity, ENVIRONMENTS, FORCE_CAPS};
use crate::model::ModelError;
use crate::optimize::{OptimizerKind, SettingError, TrialSettings, TrialSpec};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt;
use std::str::FromStr;

/// One environment of a study.
///
/// In a file, an entry that gives only a name (`name = "europa"`, any case) is that named
/// environment of docs/MODEL.md §10.1, under its own name, gravity and seed count; `seeds`
/// may be given with it. An entry with any other name gives its gravity; its seeds are then
/// 20 unless given, as `--envs` gives a custom gravity. An entry with a gravity keeps its name
/// as written.
///
/// ```
/// use spheropod::study::{Overrides, StudyConfig};
///
/// let c = StudyConfig::resolve(Some("[[environments]]\nname = \"europa\"\n"), &Overrides::default()).unwrap();
/// assert_eq!((c.environments[0].name.as_str(), c.environments[0].gravity, c.environments[0].seeds), ("Europa", 1.315, 20));
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "EnvironmentEntry")]
pub struct EnvironmentConfig {
    /// Name (`Titan`, ..., `Earth`, a destination such as `Europa`, or a custom name).
    pub name: String,
    /// Gravity `g`, m/s².
    pub gravity: f64,
    /// Seeds per force cap.
    pub seeds: usize,
}

/// An environment as a file gives it: the name, and the gravity and seeds if given.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EnvironmentEntry {
    name: String,
    gravity: Option<f64>,
    seeds: Option<usize>,
}

impl TryFrom<EnvironmentEntry> for EnvironmentConfig {
    type Error = String;

    fn try_from(e: EnvironmentEntry) -> Result<Self, String> {
        match (e.gravity, environment_named(&e.name)) {
            (Some(gravity), _) => Ok(EnvironmentConfig { name: e.name, gravity, seeds: e.seeds.unwrap_or(CUSTOM_SEEDS) }),
            (None, Some(named)) => {
                Ok(EnvironmentConfig { name: named.name.to_string(), gravity: named.gravity, seeds: e.seeds.unwrap_or(named.seeds) })
            }
            (None, None) => Err(format!(
                "environment '{}' has no gravity and is no named environment (give its gravity in m/s², or name one of: {})",
                crate::number::shown(&e.name.escape_debug().to_string()),
                crate::model::environment::environment_list()
            )),
        }
    }
}

/// Seeds per force cap of an environment given by a gravity that is no named environment's.
const CUSTOM_SEEDS: usize = 20;

/// Everything that determines a study's numbers. Two runs into one store must agree on all of
/// it; `--jobs` and `--shard` are not part of it.
///
/// ```
/// use spheropod::study::{Overrides, StudyConfig};
///
/// // SPEC's study, then a file's keys, then the command line's overrides.
/// let overrides = Overrides { seeds: Some(2), ..Overrides::default() };
/// let c = StudyConfig::resolve(Some("iters = 5\nforce_caps = [60.0]\n"), &overrides).unwrap();
/// assert_eq!((c.trial.iters, c.trial_count()), (5, 9 * 2));
/// // Its TOML reads back to the same configuration.
/// assert_eq!(StudyConfig::resolve(Some(&c.to_toml()), &Overrides::default()).unwrap(), c);
/// // Errors name the field, as text and as data.
/// let e = StudyConfig::resolve(Some("iters = 0\n"), &Overrides::default()).unwrap_err();
/// assert_eq!(e.to_string(), "iters must be at least 1, got 0");
/// assert!(matches!(e, spheropod::ConfigError::Invalid { field, .. } if field == "iters"));
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudyConfig {
    /// How every trial is run: the method and its budget, `K`, `T`, the noise, clipping, the
    /// survivor thresholds and the friction time ([`TrialSettings`]); its keys sit at the top
    /// level of the TOML.
    #[serde(flatten)]
    pub trial: TrialSettings,
    /// Force caps `a_max`, N/kg.
    pub force_caps: Vec<f64>,
    /// The environments, each with its seed count per force cap.
    pub environments: Vec<EnvironmentConfig>,
}

impl Default for StudyConfig {
    /// SPEC 10's full study: 9 environments × 3 force caps, 20 or 50 seeds, 900 trials, by the
    /// optimiser league's winner, multi-start Adam, with the budget of `K = 300` Adam
    /// iterations (`300 × gradient_cost` forward-pass equivalents), `T = 2000`.
    fn default() -> Self {
        Self {
            trial: TrialSettings::spec(OptimizerKind::Multistart),
            force_caps: FORCE_CAPS.to_vec(),
            environments: ENVIRONMENTS
                .iter()
                .map(|e| EnvironmentConfig { name: e.name.to_string(), gravity: e.gravity, seeds: e.seeds })
                .collect(),
        }
    }
}

/// Command-line overrides of a configuration, applied over its file (each `None`, each key
/// left out, leaves the value as it is).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `--envs`: environment names or gravities.
    pub envs: Option<Vec<String>>,
    /// `--caps`: force caps.
    pub caps: Option<Vec<f64>>,
    /// `--seeds`: the seed count of every environment.
    pub seeds: Option<usize>,
    /// Trial settings under their keys in the configuration (`budget = 1350.0`,
    /// `model = "rigid"`): [`TrialSettings`]'s serde view, read over the file's keys as the
    /// file's are read over the default.
    pub trial: toml::Table,
}

impl Overrides {
    /// These overrides with the trial setting `key` (a field of [`TrialSettings`], as in the
    /// TOML) set to `value`. An unknown key or a value of the wrong type is refused by
    /// [`StudyConfig::resolve`]; a value TOML cannot hold (an integer beyond `i64`) panics.
    pub fn with(mut self, key: &str, value: impl Serialize) -> Self {
        self.trial.insert(key.to_string(), toml::Value::try_from(value).expect("a setting is a TOML value"));
        self
    }
}

/// One trial's settings (`spheropod optimize`, Python's `optimize`): the study's default
/// [`TrialSettings`] under `trial` (keys as in the TOML), read as [`StudyConfig::resolve`]
/// reads a study's overrides (unknown keys refused; `K` the optimiser's own unless `iters` is
/// given), then checked; the error names the field.
///
/// ```
/// use spheropod::optimize::OptimizerKind;
/// use spheropod::study::config::trial_settings;
///
/// let sgd = toml::toml! { optimizer = "sgd" };
/// assert_eq!(trial_settings(&sgd).unwrap().iters, OptimizerKind::Sgd.default_iters());
/// let e = trial_settings(&toml::toml! { steps = 0 }).unwrap_err();
/// assert_eq!(e.to_string(), "steps must be at least 1, got 0");
/// ```
pub fn trial_settings(trial: &toml::Table) -> Result<TrialSettings, ConfigError> {
    let settings = StudyConfig::default().with_trial(trial, &toml::Table::new())?.trial;
    settings.validate()?;
    Ok(settings)
}

/// `over`'s keys over `base`'s: a table given in both is merged key by key (so that a
/// `[bounds]` or `survivor` table given in part keeps the other entries), any other value
/// replaces `base`'s.
pub(crate) fn merge_over(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(under)), toml::Value::Table(over)) => merge_over(under, over),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// The canonical name of an environment given by gravity: the name of the named environment
/// with gravity `g` (SPEC 10's nine, the destinations: `Europa` for 1.315), else `g` followed by
/// the number (`g4.2`).
pub fn environment_name_for(gravity: f64) -> String {
    match environment_with_gravity(gravity) {
        Some(e) => e.name.to_string(),
        None => format!("g{gravity:?}"),
    }
}

impl StudyConfig {
    /// Build a configuration: the built-in default, then the TOML file `toml_text` if given,
    /// then the command-line overrides; then validate it.
    pub fn resolve(toml_text: Option<&str>, overrides: &Overrides) -> Result<StudyConfig, ConfigError> {
        let (mut c, given) = match toml_text {
            Some(text) => StudyConfig::read(text)?,
            None => (StudyConfig::default(), toml::Table::new()),
        };
        c = c.with_trial(&overrides.trial, &given)?;
        if let Some(v) = &overrides.caps {
            c.force_caps = v.clone();
        }
        if let Some(names) = &overrides.envs {
            let mut chosen = Vec::new();
            for name in names {
                chosen.push(c.environment_for(name).map_err(|source| ConfigError::Environment { name: name.trim().to_string(), source })?);
            }
            c.environments = chosen;
        }
        if let Some(n) = overrides.seeds {
            for e in c.environments.iter_mut() {
                e.seeds = n;
            }
        }
        c.validate()?;
        Ok(c)
    }

    /// This configuration under the trial settings `trial` (keys as in the TOML, over this
    /// configuration's as a file's keys are over the default; unknown keys refused). `K` is
    /// the optimiser's own, and the gradient's price the model's measured one
    /// ([`crate::optimize::Cost::of`]), unless `trial` or the file's keys `given` give them.
    fn with_trial(self, trial: &toml::Table, given: &toml::Table) -> Result<StudyConfig, ConfigError> {
        let mut c = self;
        if !trial.is_empty() {
            let mut table = toml::Table::try_from(&c).expect("a study configuration is a TOML table");
            // `[bounds]` (or `survivor`) given in part keeps the configuration's other entries.
            merge_over(&mut table, trial.clone());
            c = table.try_into().map_err(|e: toml::de::Error| ConfigError::Toml {
                key: None,
                place: None,
                detail: one_line(e.message()),
            })?;
        }
        if !(given.contains_key("iters") || trial.contains_key("iters")) {
            c.trial.iters = c.trial.optimizer.default_iters();
        }
        if !(given.contains_key("gradient_cost") || trial.contains_key("gradient_cost")) {
            c.trial.gradient_cost = crate::optimize::Cost::of(c.trial.model).gradient;
        }
        Ok(c)
    }

    /// A configuration file: the built-in default under the file's keys, and the keys it
    /// gives. Every key left out keeps its default ([`StudyConfig`] and [`TrialSettings`]
    /// are read with serde's defaults); unknown keys are refused.
    fn read(text: &str) -> Result<(StudyConfig, toml::Table), ConfigError> {
        let fail = |e: toml::de::Error| toml_error(text, &e);
        let keys: toml::Table = toml::from_str(text).map_err(fail)?;
        // Within a StudyConfig the trial's keys are flattened, and serde reads them from a
        // buffer that has lost their places in the text: read them on their own first, so that
        // a value of the wrong type is reported at its line and column.
        toml::from_str::<TrialSettings>(text).map_err(fail)?;
        let mut c: StudyConfig = toml::from_str(text).map_err(fail)?;
        // Names are normalised once, here: " Moon" and "Moon" are one environment.
        for e in &mut c.environments {
            e.name = e.name.trim().to_string();
        }
        Ok((c, keys))
    }

    /// An environment named by a user: a name or a gravity, looked up first in this
    /// configuration, then among the named environments (SPEC 10's nine with their seeds, the
    /// destinations with 20); any other positive gravity is a custom environment with 20 seeds.
    fn environment_for(&self, text: &str) -> Result<EnvironmentConfig, ModelError> {
        let t = text.trim();
        if let Some(e) = self.environments.iter().find(|e| e.name.eq_ignore_ascii_case(t)) {
            return Ok(e.clone());
        }
        if let Some(e) = environment_named(t) {
            return Ok(EnvironmentConfig { name: e.name.to_string(), gravity: e.gravity, seeds: e.seeds });
        }
        let g = crate::model::environment::parse_gravity(t)?;
        if let Some(e) = self.environments.iter().find(|e| e.gravity == g) {
            return Ok(e.clone());
        }
        Ok(EnvironmentConfig { name: environment_name_for(g), gravity: g, seeds: CUSTOM_SEEDS })
    }

    /// Check every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.check()
    }

    fn check(&self) -> Result<(), ConfigError> {
        use crate::limits::*;
        self.trial.validate()?;
        if self.force_caps.is_empty() {
            return Err(invalid("force_caps", "force_caps must not be empty"));
        }
        if self.force_caps.len() > MAX_FORCE_CAPS {
            return Err(invalid(
                "force_caps",
                format!("force_caps must hold at most {MAX_FORCE_CAPS} values, got {}", self.force_caps.len()),
            ));
        }
        for (i, &a) in self.force_caps.iter().enumerate() {
            check_force_cap(a).map_err(|e| invalid(format!("force_caps[{i}]"), format!("force_caps[{i}] {e}")))?;
            if self.force_caps[..i].contains(&a) {
                return Err(invalid("force_caps", format!("force cap {} is listed twice", crate::number::short(a))));
            }
        }
        if self.environments.is_empty() {
            return Err(invalid("environments", "environments must not be empty"));
        }
        if self.environments.len() > MAX_ENVIRONMENTS {
            return Err(invalid(
                "environments",
                format!("environments must hold at most {MAX_ENVIRONMENTS} entries, got {}", self.environments.len()),
            ));
        }
        for (i, e) in self.environments.iter().enumerate() {
            if e.name.trim().is_empty() {
                return Err(invalid(format!("environments[{i}].name"), format!("environments[{i}] has an empty name")));
            }
            check_name(&e.name).map_err(|why| invalid(format!("environments[{i}].name"), format!("environments[{i}].name {why}")))?;
            if e.name.trim() != e.name {
                return Err(invalid(format!("environments[{i}].name"), format!("environments[{i}].name has leading or trailing spaces")));
            }
            match check_gravity(e.gravity) {
                Ok(_) => {}
                Err(GravityError::NotPositive { value }) => {
                    return Err(invalid(
                        format!("environments[{i}].gravity"),
                        format!("environment {} must have a positive gravity, got {}", e.name, crate::number::short(value)),
                    ))
                }
                Err(GravityError::TooHigh { value, max }) => {
                    return Err(invalid(
                        format!("environments[{i}].gravity"),
                        format!(
                            "environment {} must have a gravity of at most {} m/s² (the simulator has no finite result far beyond), got {}",
                            e.name,
                            crate::number::short(max),
                            crate::number::short(value)
                        ),
                    ))
                }
            }
            if e.seeds == 0 {
                return Err(invalid(format!("environments[{i}].seeds"), format!("environment {} must have at least 1 seed", e.name)));
            }
            if e.seeds > MAX_SEEDS {
                return Err(invalid(
                    format!("environments[{i}].seeds"),
                    format!("environment {} must have at most {MAX_SEEDS} seeds, got {}", e.name, e.seeds),
                ));
            }
            if self.environments[..i].iter().any(|o| o.name.eq_ignore_ascii_case(&e.name)) {
                return Err(invalid(format!("environments[{i}].name"), format!("environment {} is listed twice", e.name)));
            }
        }
        // Every count is bounded above, so these products cannot overflow.
        let trials = self.trial_count();
        if trials > MAX_TRIALS {
            return Err(invalid("trials", format!("the study has {trials} trials, more than the limit of {MAX_TRIALS}")));
        }
        let work = self.work();
        if work > MAX_WORK {
            return Err(invalid("work", format!(
                "the study asks for {work:.3e} step-iterations (trials x iters, or budget / gradient_cost, x steps), more than the limit of {MAX_WORK:.1e} \
                 (100 times SPEC's full study); lower iters, budget, steps or seeds"
            )));
        }
        Ok(())
    }

    /// The study's work in step-iterations, what [`MAX_WORK`](crate::limits::MAX_WORK) bounds: its trials times each
    /// trial's loss + gradient evaluations (its iterations, or its budget's worth) times the
    /// control steps.
    pub fn work(&self) -> f64 {
        let per_trial = match self.trial.budget {
            Some(b) => b / self.trial.gradient_cost,
            None => self.trial.iters as f64,
        };
        self.trial_count() as f64 * per_trial * self.trial.steps as f64
    }

    /// The configuration as TOML, with a header saying how to use it.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).expect("a study configuration serialises to TOML");
        let mut out = String::from(
            "# spheropod study configuration (SPEC 9-10). Edit and pass back with --config FILE;\n\
             # any key may be left out (the built-in default is used) and flags override the file.\n\
             # optimizer: \"multistart\" (the default), \"adam\" (K = 300 by default), \"sgd\" (K = 1000\n\
             # by default), \"random\" or \"cmaes\"; budget = 1350.0 gives every method that many forward-pass\n\
             # equivalents per trial (a loss + gradient costs gradient_cost of them; absent: iters x gradient_cost).\n\
             # final_design: \"last\" (Adam's or SGD's last iterate, the paper's protocol) or \"best\".\n\
             # grad_clip = 1.0 would clip the gradient norm before each update (off by default).\n\n",
        );
        out.push_str(&body);
        out
    }

    /// Number of trials: the sum of the seed counts times the number of force caps.
    pub fn trial_count(&self) -> usize {
        self.environments.iter().map(|e| e.seeds).sum::<usize>() * self.force_caps.len()
    }

    /// Every trial in canonical order: environment (as listed), then force cap, then seed.
    pub fn trials(&self) -> Vec<TrialSpec> {
        let mut out = Vec::with_capacity(self.trial_count());
        for e in &self.environments {
            for &cap in &self.force_caps {
                for seed in 0..e.seeds as u64 {
                    out.push(TrialSpec { environment: e.name.clone(), gravity: e.gravity, force_cap: cap, seed });
                }
            }
        }
        out
    }

    /// The settings every trial of this study runs with.
    pub fn trial_settings(&self) -> TrialSettings {
        self.trial.clone()
    }

    /// The first field in which `other` differs from `self`, as `(field, self's value,
    /// other's value)`, or `None` if they are equal.
    /// The model is compared first: another model also changes the price of a gradient, and
    /// the model is the difference to name.
    pub fn first_difference(&self, other: &StudyConfig) -> Option<(String, String, String)> {
        if self.trial.model != other.trial.model {
            return Some(("model".into(), self.trial.model.name().into(), other.trial.model.name().into()));
        }
        let a = serde_json::to_value(self).expect("serialisable");
        let b = serde_json::to_value(other).expect("serialisable");
        diff(&a, &b, String::new())
    }
}

/// Why a study configuration is refused: the study configuration's error type. Every message
/// is one line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The TOML text does not read: where, then what (`line 3, column 9: invalid type: ...`).
    #[error("{}", toml_message(.key.as_deref(), *.place, .detail))]
    Toml {
        /// The key of the line, when the line is `key = value`.
        key: Option<String>,
        /// Line and column, from 1, when the parser knows them.
        place: Option<(usize, usize)>,
        /// The parser's message, on one line.
        detail: String,
    },
    /// An environment given on the command line (`--envs`) that is neither a name nor a gravity.
    #[error("--envs {}: {source}", .name.escape_debug())]
    Environment {
        /// The text given (trimmed).
        name: String,
        /// Why it is not one.
        source: ModelError,
    },
    /// A value out of its range; the message names the field.
    #[error("{message}")]
    Invalid {
        /// The key, as in the TOML (`iters`, `force_caps[1]`, `environments[0].seeds`,
        /// `survivor.min_d_x`), or `trials` and `work` for the study's size.
        field: String,
        /// What is wrong, naming the field (`iters must be at least 1`).
        message: String,
    },
    /// A shard that is not `K/N` with `1 <= K <= N`.
    #[error("shard must be K/N with 1 <= K <= N, got '{text}'")]
    Shard {
        /// The text given.
        text: String,
    },
    /// More shards than [`crate::limits::MAX_SHARDS`].
    #[error("shard count must be at most {max}, got '{text}'")]
    ShardCount {
        /// The text given.
        text: String,
        /// The limit.
        max: usize,
    },
}

impl From<SettingError> for ConfigError {
    /// A trial setting out of its range, under its field (`iters`, `multistart.chains`).
    fn from(e: SettingError) -> Self {
        invalid(e.field(), e.to_string())
    }
}

/// A value out of its range, `field` naming it and `message` saying what is wrong.
pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> ConfigError {
    let (field, message) = (field.into(), message.into());
    // Never an empty line: a message without words names its field.
    let message = if message.trim().is_empty() { format!("{field} is out of range") } else { message };
    ConfigError::Invalid { field, message }
}

fn toml_message(key: Option<&str>, place: Option<(usize, usize)>, detail: &str) -> String {
    match (key, place) {
        (Some(key), Some((line, column))) => format!("field {key} (line {line}, column {column}): {detail}"),
        (None, Some((line, column))) => format!("line {line}, column {column}: {detail}"),
        // Never an empty line: a parser error without a message still says what failed.
        _ if detail.trim().is_empty() => "the text is not a valid TOML configuration".to_string(),
        _ => detail.to_string(),
    }
}

/// A TOML error as data: the key, line and column, and the parser's message on one line.
pub(crate) fn toml_error(text: &str, e: &toml::de::Error) -> ConfigError {
    match e.span() {
        // An error of the flattened keys (an unknown key) spans the whole text: no place.
        Some(span) if !(span.start == 0 && span.end >= text.trim_end().len()) => {
            let before = text.get(..span.start.min(text.len())).unwrap_or(text);
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            // Name the key when the line is `key = value`.
            let line_text = text.lines().nth(line - 1).unwrap_or("");
            // Shown escaped and cut short: the key is the file's text, which may hold anything.
            let key = line_text.split_once('=').map(|(k, _)| k.trim()).filter(|k| !k.is_empty() && !k.contains(' ')).map(|k| {
                k.chars()
                    .take(64)
                    .flat_map(|c| if c.is_control() { c.escape_debug().collect::<Vec<_>>() } else { vec![c] })
                    .collect::<String>()
            });
            ConfigError::Toml { key, place: Some((line, column)), detail: one_line(e.message()) }
        }
        _ => ConfigError::Toml { key: None, place: None, detail: one_line(e.message()) },
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn show(v: &Value) -> String {
    match v {
        Value::Null => "absent".to_string(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn diff(a: &Value, b: &Value, path: String) -> Option<(String, String, String)> {
    let join = |key: &str| if path.is_empty() { key.to_string() } else { format!("{path}.{key}") };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys = x.keys().chain(y.keys().filter(|k| !x.contains_key(*k)));
            for k in keys {
                let null = Value::Null;
                let (va, vb) = (x.get(k).unwrap_or(&null), y.get(k).unwrap_or(&null));
                if let Some(d) = diff(va, vb, join(k)) {
                    return Some(d);
                }
            }
            None
        }
        (Value::Array(x), Value::Array(y)) => {
            let named = |v: &Value| v.get("name").and_then(|n| n.as_str()).map(str::to_string);
            if x.len() != y.len() {
                let list = |v: &Vec<Value>| v.iter().map(|e| named(e).unwrap_or_else(|| show(e))).collect::<Vec<_>>().join(",");
                return Some((path, format!("[{}]", list(x)), format!("[{}]", list(y))));
            }
            for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                let label = match (named(va), named(vb)) {
                    (Some(n), Some(m)) if n == m => format!("{path}.{n}"),
                    _ => format!("{path}[{i}]"),
                };
                if let Some(d) = diff(va, vb, label) {
                    return Some(d);
                }
            }
            None
        }
        _ if a == b => None,
        _ => Some((path, show(a), show(b))),
    }
}

/// One of `N` deterministic parts of a study (`--shard K/N`, `K` from 1): trial number `i` of
/// the canonical order belongs to shard `i mod N + 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Shard {
    /// `K`, from 1 to `count`.
    pub index: usize,
    /// `N`.
    pub count: usize,
}

impl Shard {
    /// Whether trial number `i` (canonical order) belongs to this shard.
    pub fn contains(&self, i: usize) -> bool {
        i % self.count + 1 == self.index
    }
    /// This shard's trials, in canonical order.
    pub fn select(&self, trials: Vec<TrialSpec>) -> Vec<TrialSpec> {
        trials.into_iter().enumerate().filter(|(i, _)| self.contains(*i)).map(|(_, t)| t).collect()
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, ConfigError> {
        let bad = || ConfigError::Shard { text: s.to_string() };
        let (k, n) = s.trim().split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || k == 0 || k > n {
            return Err(bad());
        }
        if n > crate::limits::MAX_SHARDS {
            return Err(ConfigError::ShardCount { text: s.to_string(), max: crate::limits::MAX_SHARDS });
        }
        Ok(Shard { index: k, count: n })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::SurvivorCriteria;

    #[test]
    fn friction_time_is_specs_unless_asked_and_then_recorded() {
        let spec = StudyConfig::default();
        assert_eq!(spec.trial.friction_time, crate::model::constants::FRICTION_TIME);
        assert!(!spec.to_toml().contains("friction_time"), "SPEC's value stays out of the text");
        let h = crate::model::constants::H;
        let c = StudyConfig::resolve(Some(&format!("friction_time = {h}")), &Overrides::default()).unwrap();
        assert_eq!(c.trial.friction_time, h);
        assert!(c.to_toml().contains("friction_time"));
        assert_eq!(c.trial_settings().friction_time, h);
        assert_eq!(spec.first_difference(&c).unwrap().0, "friction_time");
        let o = Overrides::default().with("friction_time", 1e-5);
        assert!(StudyConfig::resolve(None, &o).unwrap_err().to_string().contains("friction_time"));
    }

    #[test]
    fn default_is_specs_full_study() {
        let c = StudyConfig::default();
        assert_eq!(c.trial_count(), 900);
        assert_eq!(c.trials().len(), 900);
        assert_eq!(c.trial.iters, 300);
        assert_eq!(c.trial.optimizer, OptimizerKind::Multistart);
        assert_eq!(c.trial_settings().budget_fpe(), 300.0 * crate::optimize::Cost::GRADIENT);
        c.validate().unwrap();
    }

    #[test]
    fn printed_config_reads_back_equal() {
        let c = StudyConfig::default();
        let back = StudyConfig::resolve(Some(&c.to_toml()), &Overrides::default()).unwrap();
        assert_eq!(back, c);
        let clipped = StudyConfig { trial: TrialSettings { grad_clip: Some(2.0), ..c.trial }, ..c };
        assert_eq!(StudyConfig::resolve(Some(&clipped.to_toml()), &Overrides::default()).unwrap(), clipped);
    }

    /// A tiny gravity or force cap is written short, not in its hundreds of digits.
    #[test]
    fn messages_write_numbers_short() {
        let gravity = "[[environments]]\nname = \"X\"\ngravity = -1e-300\nseeds = 1\n";
        let e = StudyConfig::resolve(Some(gravity), &Overrides::default()).unwrap_err().to_string();
        assert!(e.ends_with("got -1e-300") && e.len() < 120, "{e}");
        let e =
            StudyConfig::resolve(None, &Overrides { caps: Some(vec![1e-300, 1e-300]), ..Overrides::default() }).unwrap_err().to_string();
        assert!(e.len() < 120, "{e}");
    }

    /// A gradient costs what the study's model measured, unless the configuration says
    /// otherwise: from the file, a flag or neither.
    #[test]
    fn the_gradient_costs_the_models_price_unless_given() {
        use crate::optimize::Cost;
        let rigid = |text: Option<&str>, o: Overrides| StudyConfig::resolve(text, &o).unwrap().trial.gradient_cost;
        assert_eq!(rigid(None, Overrides::default()), Cost::GRADIENT);
        assert_eq!(rigid(Some("model = \"rigid\"\n"), Overrides::default()), Cost::RIGID_GRADIENT);
        assert_eq!(rigid(None, Overrides::default().with("model", "rigid")), Cost::RIGID_GRADIENT);
        assert_eq!(rigid(Some("model = \"rigid\"\ngradient_cost = 7.0\n"), Overrides::default()), 7.0);
        assert_eq!(rigid(None, Overrides::default().with("model", "rigid").with("gradient_cost", 2.5)), 2.5);
        assert_eq!(rigid(Some("gradient_cost = 2.5\n"), Overrides::default().with("model", "rigid")), 2.5);
        assert_ne!(Cost::RIGID_GRADIENT, Cost::GRADIENT);
    }

    #[test]
    fn unknown_keys_are_refused() {
        let e = StudyConfig::resolve(Some("iterations = 5\n"), &Overrides::default()).unwrap_err().to_string();
        assert!(e.contains("iterations"), "{e}");
        let e = StudyConfig::resolve(Some("[survivor]\nmin_dx = 1.0\n"), &Overrides::default()).unwrap_err().to_string();
        assert!(e.contains("min_dx"), "{e}");
    }

    #[test]
    fn an_environments_gravity_is_held_to_the_bound_of_a_typed_one() {
        let file = |g: &str| format!("[[environments]]\nname = \"X\"\ngravity = {g}\nseeds = 1\n");
        let e = |g: &str| StudyConfig::resolve(Some(&file(g)), &Overrides::default()).unwrap_err().to_string();
        assert_eq!(e("0.0"), "environment X must have a positive gravity, got 0");
        assert_eq!(e("nan"), "environment X must have a positive gravity, got NaN");
        // Infinity is too high, as `--gravity inf` is.
        for g in ["inf", "100.5"] {
            assert!(e(g).starts_with("environment X must have a gravity of at most 100 m/s²"), "{}", e(g));
        }
        assert!(StudyConfig::resolve(Some(&file("100.0")), &Overrides::default()).is_ok());
    }

    #[test]
    fn a_file_and_the_overrides_are_views_of_the_trial_settings() {
        // Any subset of a table keeps the other values' defaults.
        let c = StudyConfig::resolve(Some("[survivor]\nmin_d_x = 0.25\n[multistart]\nchains = 3\n"), &Overrides::default()).unwrap();
        assert_eq!(c.trial.survivor, SurvivorCriteria { min_d_x: 0.25, ..SurvivorCriteria::default() });
        assert_eq!(c.trial.multistart.chains, 3);
        assert_eq!(c.trial.gradient_cost, crate::optimize::Cost::GRADIENT, "a file without it gets today's price");
        // A type error is reported at its place, an unknown key by name, from the file or a flag.
        let e = StudyConfig::resolve(Some("iters = 3\nsteps = \"many\"\n"), &Overrides::default()).unwrap_err().to_string();
        assert!(e.starts_with("field steps (line 2, column 9)"), "{e}");
        let e = StudyConfig::resolve(Some("itrs = 3\n"), &Overrides::default()).unwrap_err().to_string();
        assert!(e.contains("unknown field `itrs`"), "{e}");
        let e = StudyConfig::resolve(None, &Overrides::default().with("itrs", 3)).unwrap_err().to_string();
        assert!(e.contains("unknown field `itrs`"), "{e}");
        // A flag overrides the file's key, and the file's iters stays with another optimizer.
        let o = Overrides::default().with("budget", 90.0).with("optimizer", OptimizerKind::Random);
        let c = StudyConfig::resolve(Some("budget = 45.0\niters = 7\n"), &o).unwrap();
        assert_eq!((c.trial.budget, c.trial.optimizer, c.trial.iters), (Some(90.0), OptimizerKind::Random, 7));
    }

    #[test]
    fn overrides_select_and_resize() {
        let o = Overrides {
            envs: Some(vec!["moon".into(), "9.81".into(), "4.2".into()]),
            caps: Some(vec![60.0]),
            seeds: Some(2),
            ..Overrides::default().with("optimizer", OptimizerKind::Sgd)
        };
        let c = StudyConfig::resolve(None, &o).unwrap();
        let names: Vec<&str> = c.environments.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names, ["Moon", "Earth", "g4.2"]);
        assert_eq!(c.trial_count(), 6);
        assert_eq!(c.trial.iters, 1000, "SGD's own default K");
        let file = StudyConfig::resolve(Some("optimizer = \"sgd\"\niters = 7\n"), &Overrides::default()).unwrap();
        assert_eq!(file.trial.iters, 7);
    }

    #[test]
    fn differences_name_the_field() {
        let a = StudyConfig::default();
        let mut b = a.clone();
        b.environments[3].seeds = 2;
        let (field, x, y) = a.first_difference(&b).unwrap();
        assert_eq!((field.as_str(), x.as_str(), y.as_str()), ("environments.Mars.seeds", "20", "2"));
        b = StudyConfig { trial: TrialSettings { iters: 5, ..a.clone().trial }, ..a.clone() };
        assert_eq!(a.first_difference(&b).unwrap().0, "iters");
        assert!(a.first_difference(&a.clone()).is_none());
    }

    #[test]
    fn shards_partition_the_trials() {
        let c = StudyConfig::default();
        let n = 7;
        let mut total = 0;
        for k in 1..=n {
            total += Shard { index: k, count: n }.select(c.trials()).len();
        }
        assert_eq!(total, 900);
        assert!("0/3".parse::<Shard>().is_err());
        assert!("4/3".parse::<Shard>().is_err());
        assert_eq!("2/3".parse::<Shard>().unwrap(), Shard { index: 2, count: 3 });
    }

    #[test]
    fn the_default_study_is_the_nine_and_destinations_are_named_gravities() {
        let nine: Vec<EnvironmentConfig> =
            ENVIRONMENTS.iter().map(|e| EnvironmentConfig { name: e.name.to_string(), gravity: e.gravity, seeds: e.seeds }).collect();
        assert_eq!(StudyConfig::default().environments, nine);
        let o =
            Overrides { envs: Some(["europa", "Moon", "1.796", " PLUTO ", "0.113"].map(String::from).to_vec()), ..Overrides::default() };
        let c = StudyConfig::resolve(None, &o).unwrap();
        let got: Vec<(&str, f64, usize)> = c.environments.iter().map(|e| (e.name.as_str(), e.gravity, e.seeds)).collect();
        assert_eq!(got, [("Europa", 1.315, 20), ("Moon", 1.62, 20), ("Io", 1.796, 20), ("Pluto", 0.62, 20), ("Enceladus", 0.113, 20)]);
        assert_eq!(environment_name_for(3.70), "Mercury");
        assert_eq!(environment_name_for(3.71), "Mars");
        assert_eq!(environment_name_for(4.2), "g4.2");
        let e = StudyConfig::resolve(None, &Overrides { envs: Some(vec!["vulcan".into()]), ..Overrides::default() }).unwrap_err();
        assert!(
            e.to_string().starts_with("--envs vulcan: unknown environment 'vulcan'") && e.to_string().contains("europa, io, mercury)"),
            "{e}"
        );
    }

    #[test]
    fn a_files_environment_may_be_given_by_name() {
        let one = |text: &str| {
            StudyConfig::resolve(Some(text), &Overrides::default()).map(|c| {
                let e = &c.environments[0];
                (e.name.clone(), e.gravity, e.seeds)
            })
        };
        assert_eq!(one("[[environments]]\nname = \"callisto\"\n").unwrap(), ("Callisto".into(), 1.235, 20));
        assert_eq!(one("[[environments]]\nname = \" Earth \"\n").unwrap(), ("Earth".into(), 9.81, 50));
        assert_eq!(one("[[environments]]\nname = \"ceres\"\nseeds = 3\n").unwrap(), ("Ceres".into(), 0.28, 3));
        // With a gravity, an entry is as written, as before.
        assert_eq!(one("[[environments]]\nname = \"europa\"\ngravity = 1.3\nseeds = 2\n").unwrap(), ("europa".into(), 1.3, 2));
        assert_eq!(one("[[environments]]\nname = \"lab\"\ngravity = 4.0\n").unwrap(), ("lab".into(), 4.0, 20));
        let e = one("[[environments]]\nname = \"vulcan\"\n").unwrap_err().to_string();
        assert!(e.contains("environment 'vulcan' has no gravity") && e.contains("europa, io, mercury") && !e.contains('\n'), "{e}");
        // A printed configuration of destinations reads back equal.
        let o = Overrides { envs: Some(vec!["io".into(), "mercury".into()]), ..Overrides::default() };
        let c = StudyConfig::resolve(None, &o).unwrap();
        assert_eq!(StudyConfig::resolve(Some(&c.to_toml()), &Overrides::default()).unwrap(), c);
    }
}
