//! The report's one font, embedded: DejaVu Sans (regular and bold, `assets/`, licence in
//! `assets/DejaVu-LICENSE.txt`), registered with plotters' `ab_glyph` support under the family
//! name `sans-serif`, so every PNG renders the same on every machine, with or without system
//! fonts.

use plotters::style::{register_font, FontStyle};
use std::sync::Once;

/// DejaVu Sans, regular.
pub static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
/// DejaVu Sans, bold.
pub static DEJAVU_SANS_BOLD: &[u8] = include_bytes!("../../assets/DejaVuSans-Bold.ttf");

/// The family name the figures use.
pub const FAMILY: &str = "sans-serif";

/// Register the embedded fonts with plotters (idempotent, thread-safe).
pub(crate) fn register() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font; a failure here is a build defect.
        if register_font(FAMILY, FontStyle::Normal, DEJAVU_SANS).is_err()
            || register_font(FAMILY, FontStyle::Bold, DEJAVU_SANS_BOLD).is_err()
        {
            panic!("the embedded DejaVu Sans font did not load");
        }
    });
}
