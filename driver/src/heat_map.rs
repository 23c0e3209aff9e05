//! [`HeatMap`]: a figure a sweep asks for (`mechgen sweep --plot COLUMN`) and the studies draw:
//! the values of one column of the table over the two axes of its grid.

use std::path::PathBuf;

/// A heat map to draw: `values[i * ys.len() + j]` at `(xs[i], ys[j])` (the grid's case order),
/// NaN where the case has no value.
#[derive(Clone, Debug)]
pub struct HeatMap {
    pub x: String,
    pub y: String,
    pub column: String,
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    pub values: Vec<f64>,
    /// The figure's files, without extension (`OUT-COLUMN`).
    pub stem: PathBuf,
    pub title: String,
}
