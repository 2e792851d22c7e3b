//! Design files: one design `{"raw": [11 numbers]}` or `{"theta": [11 numbers]}`, or a JSON
//! array of them. Every problem is reported as one line naming the file and the field.
//!
//! See docs/CLI.md (design files).

use crate::model::design::{Bounds, Design, DesignError, N_PARAMS};
use crate::model::ModelError;
use serde_json::Value;
use std::path::Path;

/// What is wrong in the text of a design file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignFileProblem {
    /// The text is not JSON.
    #[error("not valid JSON ({detail}); NaN and infinity are not JSON numbers")]
    NotJson {
        /// The JSON parser's message.
        detail: String,
    },
    /// An empty array.
    #[error("the design array is empty")]
    Empty,
    /// More designs than [`crate::limits::MAX_DESIGNS`].
    #[error("{count} designs, more than the limit of {limit}")]
    TooMany {
        /// Designs in the file.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// The top level is neither an object nor an array.
    #[error("expected an object {{\"raw\": [...]}} or {{\"theta\": [...]}}, or an array of them")]
    NotDesigns,
    /// An array item that is not an object.
    #[error("expected an object with a field \"raw\" or \"theta\"")]
    NotAnObject,
    /// A field other than `raw` and `theta` (shown as a JSON string).
    #[error("unknown field {} (expected \"raw\" or \"theta\")", serde_json::to_string(.key).unwrap_or_default())]
    UnknownField {
        /// The field's name.
        key: String,
    },
    /// Both `raw` and `theta`.
    #[error("give either \"raw\" or \"theta\", not both")]
    Both,
    /// Neither `raw` nor `theta`.
    #[error("missing field \"raw\" or \"theta\"")]
    Missing,
    /// The field is not an array.
    #[error("field {field}: expected an array of {N_PARAMS} numbers")]
    NotAnArray {
        /// `raw` or `theta`.
        field: &'static str,
    },
    /// The array does not hold 11 numbers.
    #[error("field {field}: expected {N_PARAMS} numbers, found {found}")]
    WrongLength {
        /// `raw` or `theta`.
        field: &'static str,
        /// How many it holds.
        found: usize,
    },
    /// An entry that is not a number.
    #[error("field {field}[{index}]: expected a number, found {found}")]
    NotANumber {
        /// `raw` or `theta`.
        field: &'static str,
        /// The entry.
        index: usize,
        /// The entry as JSON.
        found: String,
    },
    /// The numbers are not an acceptable design.
    #[error(transparent)]
    Invalid(#[from] DesignError),
    /// A problem in one design of an array.
    #[error("design {index}: {problem}")]
    InDesign {
        /// The design's index in the array.
        index: usize,
        /// What is wrong with it.
        problem: Box<DesignFileProblem>,
    },
}

/// Read every design in a design file, in file order; a design given as `theta` is converted
/// to its raw vector within `bounds` (the run's).
pub fn load_designs(path: &Path, bounds: &Bounds) -> Result<Vec<Design>, ModelError> {
    let text = crate::files::read_text_limited(path, "the design file", crate::files::MAX_INPUT_BYTES)?;
    parse_design_text(&text, bounds).map_err(|problem| ModelError::DesignFile { path: path.to_path_buf(), problem })
}

/// Parse the text of a design file (`theta` within `bounds`).
pub fn parse_designs(text: &str, bounds: &Bounds) -> Result<Vec<Design>, ModelError> {
    Ok(parse_design_text(text, bounds)?)
}

fn parse_design_text(text: &str, bounds: &Bounds) -> Result<Vec<Design>, DesignFileProblem> {
    let value: Value = serde_json::from_str(text).map_err(|e| DesignFileProblem::NotJson { detail: e.to_string() })?;
    match value {
        Value::Array(items) => {
            if items.is_empty() {
                return Err(DesignFileProblem::Empty);
            }
            if items.len() > crate::limits::MAX_DESIGNS {
                return Err(DesignFileProblem::TooMany { count: items.len(), limit: crate::limits::MAX_DESIGNS });
            }
            items
                .iter()
                .enumerate()
                .map(|(index, item)| parse_one(item, bounds).map_err(|e| DesignFileProblem::InDesign { index, problem: Box::new(e) }))
                .collect()
        }
        Value::Object(_) => Ok(vec![parse_one(&value, bounds)?]),
        _ => Err(DesignFileProblem::NotDesigns),
    }
}

fn parse_one(value: &Value, bounds: &Bounds) -> Result<Design, DesignFileProblem> {
    let obj = value.as_object().ok_or(DesignFileProblem::NotAnObject)?;
    if let Some(key) = obj.keys().find(|k| *k != "raw" && *k != "theta") {
        return Err(DesignFileProblem::UnknownField { key: key.clone() });
    }
    match (obj.get("raw"), obj.get("theta")) {
        (Some(_), Some(_)) => Err(DesignFileProblem::Both),
        (Some(raw), None) => Ok(Design::from_raw(numbers(raw, "raw")?)?),
        (None, Some(theta)) => Ok(Design::from_theta(numbers(theta, "theta")?, bounds)?),
        (None, None) => Err(DesignFileProblem::Missing),
    }
}

fn numbers(value: &Value, field: &'static str) -> Result<[f64; N_PARAMS], DesignFileProblem> {
    let items = value.as_array().ok_or(DesignFileProblem::NotAnArray { field })?;
    if items.len() != N_PARAMS {
        return Err(DesignFileProblem::WrongLength { field, found: items.len() });
    }
    let mut out = [0.0; N_PARAMS];
    for (j, item) in items.iter().enumerate() {
        out[j] = item.as_f64().ok_or_else(|| DesignFileProblem::NotANumber { field, index: j, found: item.to_string() })?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_raw_theta_and_arrays() {
        let one = parse_designs(r#"{"raw": [0,0,0,0,0,0,0,0,3.14,3.14,0]}"#, &Bounds::SPEC).unwrap();
        assert_eq!(one.len(), 1);
        let two = parse_designs(r#"[{"raw": [0,0,0,0,0,0,0,0,1,2,3]}, {"theta": [0.1,0.1,0.1,0.1,0.2,0.2,0.2,0.1,1,2,3]}]"#, &Bounds::SPEC)
            .unwrap();
        assert_eq!(two.len(), 2);
        assert!((two[1].theta_spec()[4] - 0.2).abs() < 1e-14);
        // theta within other bounds is converted with them.
        let wide = Bounds::SPEC.with(crate::model::design::BODY_RADIUS, crate::model::Interval { lo: 0.15, hi: 0.6 });
        let t = r#"{"theta": [0.1,0.1,0.1,0.1,0.5,0.2,0.2,0.1,1,2,3]}"#;
        let d = parse_designs(t, &wide).unwrap();
        assert!((d[0].theta(&wide)[4] - 0.5).abs() < 1e-14);
        assert!(parse_designs(t, &Bounds::SPEC).unwrap_err().to_string().contains("r_b"));
    }

    #[test]
    fn errors_name_the_field() {
        let e = parse_designs(r#"{"raw": [0,0,0]}"#, &Bounds::SPEC).unwrap_err().to_string();
        assert!(e.contains("field raw") && e.contains("found 3"), "{e}");
        let e = parse_designs(r#"[{"raw": [0,0,0,0,0,0,0,0,1,2,3]}, {"raw": [0,0,"x",0,0,0,0,0,1,2,3]}]"#, &Bounds::SPEC)
            .unwrap_err()
            .to_string();
        assert!(e.contains("design 1") && e.contains("raw[2]"), "{e}");
        let e = parse_designs(r#"{"theta": [0.5,0.1,0.1,0.1,0.2,0.2,0.2,0.1,1,2,3]}"#, &Bounds::SPEC).unwrap_err().to_string();
        assert!(e.contains("theta[0]") && e.contains("r_FL"), "{e}");
        let e = parse_designs(r#"{"raw": [NaN,0,0,0,0,0,0,0,1,2,3]}"#, &Bounds::SPEC).unwrap_err().to_string();
        assert!(e.contains("not valid JSON"), "{e}");
        assert!(parse_designs("[]", &Bounds::SPEC).is_err());
        assert!(parse_designs(r#"{"rwa": []}"#, &Bounds::SPEC).unwrap_err().to_string().contains("unknown field \"rwa\""));
        assert!(!parse_designs(r#"{"a\nb": []}"#, &Bounds::SPEC).unwrap_err().to_string().contains('\n'), "one line");
        assert!(parse_designs(r#"{"raw": [1e999,0,0,0,0,0,0,0,1,2,3]}"#, &Bounds::SPEC).is_err());
    }
}
