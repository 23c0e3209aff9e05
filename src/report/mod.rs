//! Figures and other report output of `mechgen paper`.
pub mod conditioning;
pub mod double_double;
pub mod plot;
