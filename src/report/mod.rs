//! The report of a study (SPEC 10–12): figures as PNG and SVG, tables as CSV and Markdown, one
//! self-contained `index.html`, and animations of the best runs.
//!
//! - [`font`]: the embedded font every figure uses.
//! - [`figures`]: Fig. 2–5 and survival, body mass fraction and body radius versus gravity.

pub mod figures;
pub mod font;
