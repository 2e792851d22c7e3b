//! A world file (`--world FILE`, issue 20): the world, the robot and the task as TOML, in three
//! tables whose keys are the study configuration's.
//!
//! ```toml
//! [world]
//! gravity = "europa"      # a name or m/s²; a study's environment when it names none
//! slope_deg = 12.0
//! mu = 0.6
//!
//! [robot]
//! total_mass = 20.0
//! force_cap = 60.0        # N/kg; a study's force cap when it names none
//!
//! [robot.bounds]
//! r_b = [0.15, 0.35]      # a parameter's (lo, hi), m; the others SPEC's
//!
//! [task]
//! steps = 2000
//! [task.survivor]
//! min_d_x = 0.5
//! ```
//!
//! Every key is optional and keeps its default (SPEC's) when left out; `spheropod world` prints
//! every key with its value. Apart from `gravity` and `force_cap`, a key is a trial setting of
//! the study configuration under the same name ([`crate::optimize::TrialSettings`]), read and
//! bounded by the same code: a world file is a study configuration's world, robot and task
//! sorted into tables. The command line's flags override the file's keys, and the file's keys
//! a `--config` file's.

use crate::limits::WorldField;
use crate::optimize::TrialSettings;
use crate::study::config::{trial_settings, ConfigError};

/// The three tables of a world file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    /// `[world]`: where the robot is (gravity, slope, the ground's friction and contact).
    World,
    /// `[robot]`: what the robot is (mass budget, gains, clock, force cap).
    Robot,
    /// `[task]`: what it is asked and how it is judged (horizon, loss weights, survivor
    /// thresholds).
    Task,
}

impl Section {
    /// The tables, in the file's order.
    pub const ALL: [Section; 3] = [Section::World, Section::Robot, Section::Task];

    /// The table's name, as in `[world]`.
    pub fn name(self) -> &'static str {
        match self {
            Section::World => "world",
            Section::Robot => "robot",
            Section::Task => "task",
        }
    }

    /// The table a trial setting of the world sits in: the one owner of that fact.
    fn of(field: WorldField) -> Section {
        match field {
            WorldField::Slope | WorldField::Mu | WorldField::ContactStiffness | WorldField::ContactDamping => Section::World,
            WorldField::TotalMass
            | WorldField::DensityRatio
            | WorldField::Kp
            | WorldField::Kd
            | WorldField::CpgFrequency
            | WorldField::HRef => Section::Robot,
            WorldField::WeightHeight | WorldField::WeightPosture | WorldField::WeightBounce | WorldField::WeightEnergy => Section::Task,
        }
    }

    /// This table's keys, in the order `spheropod world` prints them.
    pub fn keys(self) -> Vec<&'static str> {
        keys().into_iter().filter(|&(_, s)| s == self).map(|(k, _)| k).collect()
    }
}

impl std::fmt::Display for Section {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}]", self.name())
    }
}

/// The key of the gravity, in `[world]`: not a trial setting (a study's gravities are its
/// environments).
const GRAVITY: &str = "gravity";
/// The key of the force cap, in `[robot]`: not a trial setting (a study's caps are its cells).
const FORCE_CAP: &str = "force_cap";

/// Every key of a world file with its table: the gravity and the force cap, the world's fields
/// ([`WorldField::ALL`]), then the trial settings of the world and the task that are not
/// world fields.
fn keys() -> Vec<(&'static str, Section)> {
    let mut keys = vec![(GRAVITY, Section::World), (FORCE_CAP, Section::Robot)];
    keys.extend(WorldField::ALL.map(|f| (f.key(), Section::of(f))));
    keys.extend([("friction_time", Section::World), ("bounds", Section::Robot), ("steps", Section::Task), ("survivor", Section::Task)]);
    keys
}

/// A world file, read and checked: its gravity and force cap if it gives them, and its other
/// keys as trial settings under the study configuration's keys.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WorldFile {
    /// `[world] gravity`, m/s² (a name is read as `--gravity` reads it).
    pub gravity: Option<f64>,
    /// `[robot] force_cap`, N/kg.
    pub force_cap: Option<f64>,
    /// The other keys, as trial settings: an override of the study configuration
    /// ([`crate::study::Overrides::trial`]) that [`trial_settings`] accepts.
    pub settings: toml::Table,
}

/// Why a world file is refused. Each message is one line naming the table and the key; the
/// command line puts the file's name before it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldFileError {
    /// The text is not TOML, or a value has the wrong type.
    #[error("{0}")]
    Toml(ConfigError),
    /// A table other than the three.
    #[error("unknown table [{}] (a world file has the tables [world], [robot] and [task])", crate::number::shown(.0))]
    UnknownTable(String),
    /// A key outside every table.
    #[error("{key} must sit in a table: {}", match .owner { Some(s) => format!("put it under {s}"), None => "a world file has the tables [world], [robot] and [task]".to_string() })]
    TopLevel {
        /// The key.
        key: String,
        /// Its table, if it is a key of one.
        owner: Option<Section>,
    },
    /// A key no table has.
    #[error("{section} {}: unknown key (the keys of {section} are {})", crate::number::shown(.key), .section.keys().join(", "))]
    UnknownKey {
        /// The table it was found in.
        section: Section,
        /// The key.
        key: String,
    },
    /// A key of another table.
    #[error("{section} {key}: this key belongs under {owner}")]
    Misplaced {
        /// The table it was found in.
        section: Section,
        /// The key.
        key: String,
        /// Its table.
        owner: Section,
    },
    /// `gravity` or `force_cap` not a valid value.
    #[error("{section} {key}: {why}")]
    Condition {
        /// Its table.
        section: Section,
        /// `gravity` or `force_cap`.
        key: &'static str,
        /// Why, as the flag's parser says it.
        why: String,
    },
    /// A trial setting out of its range (the message names it, as the study configuration's).
    #[error("{section} {error}")]
    Invalid {
        /// Its table.
        section: Section,
        /// The setting's refusal.
        error: ConfigError,
    },
}

impl WorldFile {
    /// Read a world file's text: its tables and keys checked, each value read and bounded as
    /// the study configuration reads it (and `gravity` and `force_cap` as their flags do).
    pub fn parse(text: &str) -> Result<WorldFile, WorldFileError> {
        let doc: toml::Table = toml::from_str(text).map_err(|e| WorldFileError::Toml(crate::study::config::toml_error(text, &e)))?;
        let owner = |key: &str| keys().into_iter().find(|&(k, _)| k == key).map(|(_, s)| s);
        let mut file = WorldFile::default();
        for (name, value) in doc {
            let Some(section) = Section::ALL.into_iter().find(|s| s.name() == name) else {
                return Err(match value {
                    toml::Value::Table(_) => WorldFileError::UnknownTable(name),
                    _ => WorldFileError::TopLevel { owner: owner(&name), key: name },
                });
            };
            let toml::Value::Table(table) = value else {
                return Err(WorldFileError::TopLevel { owner: owner(&name), key: name });
            };
            for (key, value) in table {
                match owner(&key) {
                    None => return Err(WorldFileError::UnknownKey { section, key }),
                    Some(o) if o != section => return Err(WorldFileError::Misplaced { section, key, owner: o }),
                    Some(_) => {}
                }
                match key.as_str() {
                    GRAVITY => file.gravity = Some(condition(section, GRAVITY, &value, crate::parse::gravity)?),
                    FORCE_CAP => file.force_cap = Some(condition(section, FORCE_CAP, &value, crate::parse::force_cap)?),
                    _ => {
                        // Each key checked on its own, so that its refusal names its table.
                        let one = toml::Table::from_iter([(key.clone(), value.clone())]);
                        trial_settings(&one)
                            .map_err(|error| WorldFileError::Invalid { section, error: placed(text, section, &key, &value, error) })?;
                        file.settings.insert(key, value);
                    }
                }
            }
        }
        // And together (a setting may be checked against another).
        trial_settings(&file.settings).map_err(|error| WorldFileError::Invalid { section: Section::World, error })?;
        Ok(file)
    }

    /// The world file of `settings` and the conditions given: every key of every table with its
    /// value (SPEC's where `settings` keep the default), as `spheropod world` prints it. It
    /// reads back to the same settings.
    pub fn to_toml(settings: &TrialSettings, gravity: Option<f64>, force_cap: Option<f64>) -> String {
        let given = toml::Table::try_from(settings).expect("trial settings are a TOML table");
        let value = |key: &str| -> Option<toml::Value> {
            match key {
                GRAVITY => gravity.map(toml::Value::Float),
                FORCE_CAP => force_cap.map(toml::Value::Float),
                "friction_time" => Some(toml::Value::Float(settings.friction_time)),
                "bounds" => Some(toml::Value::try_from(settings.bounds).expect("bounds are a TOML table")),
                _ => match WorldField::ALL.into_iter().find(|f| f.key() == key) {
                    Some(field) => Some(toml::Value::Float(settings.world(field))),
                    None => given.get(key).cloned(),
                },
            }
        };
        // Written line by line, in the tables' and the keys' order (a `toml::Table` sorts its
        // keys); a value that is a table is written inline (`survivor = { min_d_x = 0.5, ... }`).
        let mut text = String::from("# A spheropod world file (--world FILE): every key is optional, SPEC's value when left out.\n");
        for section in Section::ALL {
            text += &format!("\n{section}\n");
            for key in section.keys() {
                if let Some(v) = value(key) {
                    text += &format!("{key} = {v}\n");
                }
            }
        }
        text
    }
}

/// A key's refusal with the key named, and its line and column, where the value does not read
/// (a type error: `[world] field mu (line 3, column 6): invalid type: string "0.5", expected
/// f64`, as `--config` names field, line and column). A key whose value is a table
/// (`survivor`, `bounds`) is named by the entry that does not read (`survivor.min_d_x`).
fn placed(text: &str, section: Section, key: &str, value: &toml::Value, error: ConfigError) -> ConfigError {
    let ConfigError::Toml { detail, .. } = error else { return error };
    let mut path = vec![key.to_string()];
    if let toml::Value::Table(entries) = value {
        let bad = entries.iter().find(|(name, v)| {
            let one =
                toml::Table::from_iter([(key.to_string(), toml::Value::Table(toml::Table::from_iter([((*name).clone(), (*v).clone())])))]);
            matches!(trial_settings(&one), Err(ConfigError::Toml { .. }))
        });
        if let Some((name, _)) = bad {
            path.push(name.clone());
        }
    }
    let shown = path.iter().map(|k| crate::number::shown(&k.escape_debug().to_string()).to_string()).collect::<Vec<_>>().join(".");
    ConfigError::Toml { key: Some(shown), place: place_of(text, section.name(), &path), detail }
}

/// The line and column (from 1) of the value of `section`'s key `path` in a world file's
/// text: under the header `[section]` (or `[section.a]` for `path` `[a, b]`) on the line
/// `key = value`, a dotted `a.b = value`, or in an inline table `a = { b = value }`. `None`
/// where the text writes it otherwise (quoted keys): the refusal then names the key alone.
fn place_of(text: &str, section: &str, path: &[String]) -> Option<(usize, usize)> {
    let bare = |k: &str| k.split('.').map(|p| p.trim().trim_matches('"').trim_matches('\'').to_string()).collect::<Vec<_>>();
    let mut header: Vec<String> = Vec::new();
    let want: Vec<String> = std::iter::once(section.to_string()).chain(path.iter().cloned()).collect();
    for (n, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if let Some(rest) = trimmed.strip_prefix('[') {
            header = bare(rest.split(']').next().unwrap_or(""));
            continue;
        }
        let Some((k, _)) = line.split_once('=') else { continue };
        let at: Vec<String> = header.iter().cloned().chain(bare(k)).collect();
        // The column of the value after the `=` at byte `eq` of the line.
        let value_column = |eq: usize| {
            let after = &line[eq + 1..];
            eq + 1 + (after.len() - after.trim_start().len()) + 1
        };
        if at == want {
            return Some((n + 1, value_column(k.len())));
        }
        // An inline table: `survivor = { min_d_x = "far" }`.
        if want.len() == at.len() + 1 && want.starts_with(&at) {
            let last = &want[want.len() - 1];
            let mut from = k.len() + 1;
            while let Some(i) = line[from..].find(last.as_str()) {
                let end = from + i + last.len();
                let tail = &line[end..];
                if tail.trim_start().starts_with('=') {
                    return Some((n + 1, value_column(end + (tail.len() - tail.trim_start().len()))));
                }
                from = end;
            }
        }
    }
    None
}

/// `gravity` or `force_cap`: a number, or for the gravity a name, read by its flag's parser.
fn condition<E: std::fmt::Display>(
    section: Section,
    key: &'static str,
    value: &toml::Value,
    parse: impl Fn(&str) -> Result<f64, E>,
) -> Result<f64, WorldFileError> {
    let fail = |why: String| WorldFileError::Condition { section, key, why };
    let text = match value {
        toml::Value::Float(x) => crate::number::short(*x).to_string(),
        toml::Value::Integer(n) => n.to_string(),
        toml::Value::String(s) if key == GRAVITY => s.clone(),
        other => return Err(fail(format!("must be a number{}, got {}", if key == GRAVITY { " or a name" } else { "" }, other.type_str()))),
    };
    parse(&text).map_err(|e| fail(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_world_file_reads_into_the_study_configurations_settings() {
        let f = WorldFile::parse(
            "[world]\ngravity = \"europa\"\nslope_deg = 12\nmu = 0.6\n[robot]\ntotal_mass = 20.0\nforce_cap = 60\n[task]\nsteps = 500\n[task.survivor]\nmin_d_x = 0.25\n",
        )
        .unwrap();
        assert_eq!((f.gravity, f.force_cap), (Some(1.315), Some(60.0)));
        let s = trial_settings(&f.settings).unwrap();
        assert_eq!((s.slope_deg, s.mu, s.total_mass, s.steps, s.survivor.min_d_x), (12.0, 0.6, 20.0, 500, 0.25));
        // Unchanged thresholds keep their defaults.
        assert_eq!(s.survivor.max_leg_overlap, TrialSettings::default().survivor.max_leg_overlap);
    }

    #[test]
    fn an_empty_world_file_is_specs_world() {
        let f = WorldFile::parse("").unwrap();
        assert_eq!(f, WorldFile::default());
        assert_eq!(trial_settings(&f.settings).unwrap(), TrialSettings::default());
    }

    #[test]
    fn the_printed_world_reads_back_to_the_same_settings() {
        let s = TrialSettings { slope_deg: 10.0, kp: 2000.0, steps: 700, ..TrialSettings::default() };
        let text = WorldFile::to_toml(&s, Some(3.71), Some(120.0));
        for section in Section::ALL {
            assert!(text.contains(&format!("{section}\n")), "{text}");
        }
        assert!(text.contains("slope_deg = 10.0") && text.contains("mu = 0.9"), "{text}");
        let f = WorldFile::parse(&text).unwrap();
        assert_eq!((f.gravity, f.force_cap), (Some(3.71), Some(120.0)));
        assert_eq!(trial_settings(&f.settings).unwrap(), s);
        // SPEC's world prints every key, and reads back to SPEC's.
        let spec = WorldFile::parse(&WorldFile::to_toml(&TrialSettings::default(), None, None)).unwrap();
        assert_eq!(trial_settings(&spec.settings).unwrap(), TrialSettings::default());
    }

    #[test]
    fn every_key_has_one_table() {
        let all = keys();
        for (i, (k, _)) in all.iter().enumerate() {
            assert!(!all[..i].iter().any(|(j, _)| j == k), "{k} twice");
        }
        assert_eq!(Section::ALL.iter().map(|s| s.keys().len()).sum::<usize>(), all.len());
    }

    #[test]
    fn bad_world_files_are_refused_with_one_line_naming_table_and_key() {
        for (text, message) in [
            ("[wrld]\nmu = 1\n", "unknown table [wrld] (a world file has the tables [world], [robot] and [task])"),
            ("mu = 1\n", "mu must sit in a table: put it under [world]"),
            ("x = 1\n", "x must sit in a table: a world file has the tables [world], [robot] and [task]"),
            ("[task]\nslope_deg = 10\n", "[task] slope_deg: this key belongs under [world]"),
            ("[world]\nslop = 10\n", "[world] slop: unknown key (the keys of [world] are gravity, slope_deg, mu, contact_stiffness, contact_damping, friction_time)"),
            ("[world]\nslope_deg = 90\n", "[world] slope_deg must be a finite angle in degrees strictly between -90 and 90, got 90"),
            ("[robot]\ntotal_mass = -1\n", "[robot] total_mass must be a finite number of kg from 0.001 to 1000, got -1"),
            ("[world]\ngravity = \"vulcan\"\n", "[world] gravity: unknown environment 'vulcan'"),
            ("[world]\ngravity = -3\n", "[world] gravity: "),
            ("[robot]\nforce_cap = true\n", "[robot] force_cap: must be a number, got boolean"),
            ("[task]\nsteps = 0\n", "[task] steps must be at least 1, got 0"),
            ("[world]\nmu = \"high\"\n", "[world] "),
            ("[world\n", "line 1"),
        ] {
            let e = WorldFile::parse(text).unwrap_err().to_string();
            assert!(e.starts_with(message), "{text:?}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
    }
}
