//! Text from a configuration or a store (environment names, paths, reasons) made safe for each
//! output format: file names, Markdown, CSV cells, JSON inside `<script>`, and text for SVG/XML.
//! HTML itself is escaped by construction (`maud`); CSV quoting is the `csv` crate's.

/// `s` with every control character (C0, DEL, C1) and the XML non-characters U+FFFE, U+FFFF
/// replaced by U+FFFD, so that it is valid in XML 1.0 (SVG), prints on one line and cannot
/// move a terminal's cursor. Names are normalised (trimmed) when a configuration is read; this
/// guards text that comes from a store written by something else.
pub fn clean(s: &str) -> String {
    s.chars().map(|c| if c.is_control() || c == '\u{FFFE}' || c == '\u{FFFF}' { '\u{FFFD}' } else { c }).collect()
}

/// Escape text for Markdown: the characters that start emphasis, code, links, HTML, table
/// cells or strikethrough get a backslash; line breaks become spaces.
pub(crate) fn markdown(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in clean(s).chars() {
        if matches!(c, '\\' | '`' | '*' | '_' | '[' | ']' | '<' | '>' | '|' | '~' | '&' | '#' | '!') {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

/// A CSV text cell guarded against formula injection: a spreadsheet runs a cell that begins
/// with `=`, `+`, `-`, `@`, a tab or a carriage return, so such text gets a leading `'`
/// (OWASP's advice). Only text cells pass through here: numbers stay numbers.
pub fn csv_text(s: &str) -> String {
    match s.chars().next() {
        Some('=' | '+' | '-' | '@' | '\t' | '\r') => format!("'{s}"),
        _ => s.to_string(),
    }
}

/// JSON text safe inside `<script type="application/json">`: `<`, `>` and `&` (which could
/// close the element or open `<!--`) and U+2028/U+2029 are written as `\uXXXX` escapes. They
/// can only occur inside JSON strings, where the escape means the same character.
pub fn script_json(json: &str) -> String {
    let mut out = String::with_capacity(json.len());
    for c in json.chars() {
        match c {
            '<' => out.push_str("\\u003c"),
            '>' => out.push_str("\\u003e"),
            '&' => out.push_str("\\u0026"),
            '\u{2028}' => out.push_str("\\u2028"),
            '\u{2029}' => out.push_str("\\u2029"),
            c => out.push(c),
        }
    }
    out
}

/// 64-bit FNV-1a of `bytes`. Hand-written: eight lines, fixed by its definition (so file
/// names are the same on every platform and Rust version, which `std`'s hasher does not
/// promise); it separates names, it is not a security boundary.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The longest environment name kept whole in a file name.
const MAX_PLAIN: usize = 40;

/// The file-name stem of (environment, force cap): `Moon-60` for a plain name (ASCII letters,
/// digits and `.`, at most 40 characters, not starting with `.`), else a slug of the name cut
/// to 40 characters, `~` and a hash of the whole name (`a_b~1f0c…-60`). Plain names never
/// contain `_` or `~`, so a plain stem never equals a hashed one; two different names map to
/// different stems (up to a 64-bit hash collision), and every stem is short (under 100 bytes).
pub fn file_stem(environment: &str, force_cap: f64) -> String {
    let plain = !environment.is_empty()
        && environment.len() <= MAX_PLAIN
        && !environment.starts_with('.')
        && environment.chars().all(|c| c.is_ascii_alphanumeric() || c == '.');
    let cap = format!("{force_cap}");
    let cap = if cap.len() <= 16 { cap } else { format!("{force_cap:e}") };
    if plain {
        return format!("{environment}-{cap}");
    }
    let slug: String = environment
        .chars()
        .take(MAX_PLAIN)
        .enumerate()
        .map(|(i, c)| if c.is_ascii_alphanumeric() || (c == '.' && i > 0) { c } else { '_' })
        .collect();
    format!("{slug}~{:016x}-{cap}", fnv1a(environment.as_bytes()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_stems_are_injective_short_and_safe() {
        assert_eq!(file_stem("Moon", 60.0), "Moon-60");
        assert_eq!(file_stem("g2.5", 120.0), "g2.5-120");
        let names = ["a b", "a_b", "a/b", "a\u{0}b", "..", ".hidden", "a~b", "", &"x".repeat(300), &"x".repeat(301)];
        let stems: Vec<String> = names.iter().map(|n| file_stem(n, 60.0)).collect();
        let mut unique = stems.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), stems.len(), "{stems:?}");
        for s in &stems {
            assert!(s.len() < 100, "{s}");
            assert!(s.chars().all(|c| c.is_ascii_alphanumeric() || "._~-".contains(c)), "{s}");
            assert!(!s.starts_with('.'), "{s}");
        }
        assert!(file_stem("Moon", 1e300).len() < 40);
    }

    #[test]
    fn formats_are_escaped() {
        assert_eq!(markdown("a|b *c* [x](y) <b>"), "a\\|b \\*c\\* \\[x\\](y) \\<b\\>");
        assert_eq!(csv_text("=HYPERLINK(1)"), "'=HYPERLINK(1)");
        assert_eq!(csv_text("-1+1"), "'-1+1");
        assert_eq!(csv_text("Moon"), "Moon");
        assert_eq!(script_json("{\"a\":\"</script><!--\"}"), "{\"a\":\"\\u003c/script\\u003e\\u003c!--\"}");
        assert_eq!(clean("a\u{1b}[31mb\u{FFFF}"), "a\u{FFFD}[31mb\u{FFFD}");
    }
}
