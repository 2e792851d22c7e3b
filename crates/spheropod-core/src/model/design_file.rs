//! Design files: one design `{"raw": [11 numbers]}` or `{"theta": [11 numbers]}`, or a JSON
//! array of them. Every problem is reported as one line naming the file and the field.
//!
//! See docs/CLI.md (design files).

use crate::model::design::{Design, N_PARAMS};
use serde_json::Value;
use std::path::Path;

/// Read every design in a design file, in file order.
pub fn load_designs(path: &Path) -> Result<Vec<Design>, String> {
    let shown = path.display();
    let text = crate::files::read_text_limited(path, "the design file", crate::files::MAX_INPUT_BYTES)?;
    parse_designs(&text).map_err(|e| format!("{shown}: {e}"))
}

/// Parse the text of a design file.
pub fn parse_designs(text: &str) -> Result<Vec<Design>, String> {
    let value: Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON ({e}); NaN and infinity are not JSON numbers"))?;
    match value {
        Value::Array(items) => {
            if items.is_empty() {
                return Err("the design array is empty".into());
            }
            if items.len() > crate::limits::MAX_DESIGNS {
                return Err(format!("{} designs, more than the limit of {}", items.len(), crate::limits::MAX_DESIGNS));
            }
            items
                .iter()
                .enumerate()
                .map(|(k, item)| parse_one(item).map_err(|e| format!("design {k}: {e}")))
                .collect()
        }
        Value::Object(_) => Ok(vec![parse_one(&value)?]),
        _ => Err("expected an object {\"raw\": [...]} or {\"theta\": [...]}, or an array of them".into()),
    }
}

fn parse_one(value: &Value) -> Result<Design, String> {
    let obj = value.as_object().ok_or("expected an object with a field \"raw\" or \"theta\"")?;
    for key in obj.keys() {
        if key != "raw" && key != "theta" {
            // Shown as a JSON string: the key may hold line breaks or control characters.
            let shown = serde_json::to_string(key).unwrap_or_default();
            return Err(format!("unknown field {shown} (expected \"raw\" or \"theta\")"));
        }
    }
    match (obj.get("raw"), obj.get("theta")) {
        (Some(_), Some(_)) => Err("give either \"raw\" or \"theta\", not both".into()),
        (Some(raw), None) => Design::from_raw(numbers(raw, "raw")?).map_err(|e| e.to_string()),
        (None, Some(theta)) => Design::from_theta(numbers(theta, "theta")?).map_err(|e| e.to_string()),
        (None, None) => Err("missing field \"raw\" or \"theta\"".into()),
    }
}

fn numbers(value: &Value, field: &str) -> Result<[f64; N_PARAMS], String> {
    let items = value.as_array().ok_or_else(|| format!("field {field}: expected an array of {N_PARAMS} numbers"))?;
    if items.len() != N_PARAMS {
        return Err(format!("field {field}: expected {N_PARAMS} numbers, found {}", items.len()));
    }
    let mut out = [0.0; N_PARAMS];
    for (j, item) in items.iter().enumerate() {
        out[j] = item.as_f64().ok_or_else(|| format!("field {field}[{j}]: expected a number, found {item}"))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_raw_theta_and_arrays() {
        let one = parse_designs(r#"{"raw": [0,0,0,0,0,0,0,0,3.14,3.14,0]}"#).unwrap();
        assert_eq!(one.len(), 1);
        let two = parse_designs(
            r#"[{"raw": [0,0,0,0,0,0,0,0,1,2,3]}, {"theta": [0.1,0.1,0.1,0.1,0.2,0.2,0.2,0.1,1,2,3]}]"#,
        )
        .unwrap();
        assert_eq!(two.len(), 2);
        assert!((two[1].theta()[4] - 0.2).abs() < 1e-14);
    }

    #[test]
    fn errors_name_the_field() {
        let e = parse_designs(r#"{"raw": [0,0,0]}"#).unwrap_err();
        assert!(e.contains("field raw") && e.contains("found 3"), "{e}");
        let e = parse_designs(r#"[{"raw": [0,0,0,0,0,0,0,0,1,2,3]}, {"raw": [0,0,"x",0,0,0,0,0,1,2,3]}]"#).unwrap_err();
        assert!(e.contains("design 1") && e.contains("raw[2]"), "{e}");
        let e = parse_designs(r#"{"theta": [0.5,0.1,0.1,0.1,0.2,0.2,0.2,0.1,1,2,3]}"#).unwrap_err();
        assert!(e.contains("theta[0]") && e.contains("r_FL"), "{e}");
        let e = parse_designs(r#"{"raw": [NaN,0,0,0,0,0,0,0,1,2,3]}"#).unwrap_err();
        assert!(e.contains("not valid JSON"), "{e}");
        assert!(parse_designs("[]").is_err());
        assert!(parse_designs(r#"{"rwa": []}"#).unwrap_err().contains("unknown field \"rwa\""));
        assert!(!parse_designs(r#"{"a\nb": []}"#).unwrap_err().contains('\n'), "one line");
        assert!(parse_designs(r#"{"raw": [1e999,0,0,0,0,0,0,0,1,2,3]}"#).is_err());
    }
}
