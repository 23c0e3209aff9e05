//! Figures and other report output of `mechgen paper`.
pub mod plot;
