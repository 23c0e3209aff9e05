//! What the studies report with: figures ([`plot`], SVG and PNG; the heat maps of a sweep,
//! [`heat_map`]), and the accuracy study of the
//! reaction formulas ([`conditioning`], run by `mechgen stress`) with its double-double reference
//! ([`double_double`]; the linear algebra it runs in both precisions is `linalg.rs`).
pub mod conditioning;
pub mod double_double;
pub mod heat_map;
mod linalg;
pub mod plot;
