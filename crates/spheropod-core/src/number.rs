//! How a message writes a number, and a user's text of one: short (and a number exact).
//!
//! Rust's `{}` writes an `f64` with the fewest digits that read back to it, but never with an
//! exponent, so `1e-300` comes out as 300 zeros and a one, and `f64::MAX` as 309 digits.
//! Every error type of the core and of the root crate writes its numbers through [`short`]:
//! as `{}` does from 1e-6 to below 1e21 in magnitude (`0.002`, `60`, `-30`, `100000`), in
//! exponent form beyond (`1e-300`, `1.7976931348623157e308`), and either way the shortest text
//! that reads back to the same number, so a message never has more than 25 characters for one.
//!
//! The text a user gave for a number or a name is shown as given, through [`shown`], up to
//! [`MAX_SHOWN`] characters; a longer one (a count of 400 digits, a name of a megabyte) by its
//! beginning and its length.

use std::fmt;

/// Characters of a user's text that a message shows as they are.
pub const MAX_SHOWN: usize = 64;

/// `x` as a message writes it (see the module's documentation); its `Display` is short and
/// exact: `short(x).to_string().parse::<f64>()` is `x` again (NaN aside).
pub fn short(x: f64) -> Short {
    Short(x)
}

/// A number written short and exact: see [`short`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Short(pub f64);

impl fmt::Display for Short {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || !a.is_finite() || (1e-6..1e21).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// A user's `text` as a message shows it: as it is up to [`MAX_SHOWN`] characters, else its
/// first [`MAX_SHOWN`] characters, `…` and its length (`999…9… (400 characters)`).
pub fn shown(text: &str) -> Shown<'_> {
    Shown(text)
}

/// A user's text as a message shows it: see [`shown`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shown<'a>(pub &'a str);

impl fmt::Display for Shown<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0.char_indices().nth(MAX_SHOWN) {
            None => f.write_str(self.0),
            Some((end, _)) => write!(f, "{}… ({} characters)", &self.0[..end], self.0.chars().count()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_written_short_and_exact() {
        let text = |x: f64| short(x).to_string();
        assert_eq!(text(1e-300), "1e-300");
        assert_eq!(text(-1e-300), "-1e-300");
        assert_eq!(text(5e-324), "5e-324");
        assert_eq!(text(f64::MAX), "1.7976931348623157e308");
        assert_eq!(text(1e21), "1e21");
        assert_eq!(text(1e20), "100000000000000000000");
        assert_eq!(text(1e-6), "0.000001");
        assert_eq!(text(9.9e-7), "9.9e-7");
        assert_eq!(text(0.00026041666666666666), "0.00026041666666666666");
        for (x, t) in [(60.0, "60"), (-30.0, "-30"), (0.0, "0"), (-0.0, "-0"), (0.1 + 0.2, "0.30000000000000004")] {
            assert_eq!(text(x), t);
        }
        assert_eq!((text(f64::NAN), text(f64::INFINITY), text(f64::NEG_INFINITY)), ("NaN".into(), "inf".into(), "-inf".into()));
        // `{}` alone wrote 1e-300 in 302 characters.
        assert_eq!(format!("{}", 1e-300).len(), 302);
    }

    #[test]
    fn every_number_reads_back_from_at_most_25_characters() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..200_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let x = f64::from_bits(state);
            let t = short(x).to_string();
            assert!(t.len() <= 25, "{x:?} as {t}");
            let back: f64 = t.parse().unwrap();
            assert!(back.to_bits() == x.to_bits() || (x.is_nan() && back.is_nan()), "{x:?} as {t}");
        }
    }

    #[test]
    fn long_texts_are_shown_by_their_beginning_and_length() {
        assert_eq!(shown("ten").to_string(), "ten");
        let digits = "9".repeat(MAX_SHOWN);
        assert_eq!(shown(&digits).to_string(), digits);
        let long = "9".repeat(400);
        assert_eq!(shown(&long).to_string(), format!("{}… (400 characters)", "9".repeat(MAX_SHOWN)));
        // Characters, not bytes: a cut never falls inside one.
        let wide = "é".repeat(MAX_SHOWN + 1);
        assert_eq!(shown(&wide).to_string(), format!("{}… ({} characters)", "é".repeat(MAX_SHOWN), MAX_SHOWN + 1));
    }
}
