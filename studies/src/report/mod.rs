//! What the studies report with: figures ([`plot`], SVG and PNG), and the accuracy study of the
//! reaction formulas ([`conditioning`], run by `mechgen stress`) with its double-double reference
//! ([`double_double`]).
pub mod conditioning;
pub mod double_double;
pub mod plot;
