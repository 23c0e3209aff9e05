//! The pieces of `REPORT.md` that every case of the suite writes with: a [`Section`] (its markdown
//! and its figures), tables, numbers and figure links in one style, and the one-line text of a
//! failed run. A file of its own so that the cases and the suite's driver (`stress/mod.rs`) both
//! import it, and no case imports from the driver.

use crate::report::plot::Figure;
use mechgen_runtime::SimError;

/// One section of the report: its markdown and the figures it refers to.
pub(crate) struct Section {
    pub markdown: String,
    pub figures: Vec<(Figure, String)>,
}

/// A markdown table.
pub(crate) fn table(headers: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = format!(
        "| {} |\n|{}\n",
        headers.join(" | "),
        headers.iter().map(|_| " ---: |").collect::<String>()
    );
    for r in rows {
        s.push_str(&format!("| {} |\n", r.join(" | ")));
    }
    s
}

/// `1.2e-5`, or `0` for zero, `—` for NaN.
pub(crate) fn e2(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.is_nan() {
        "—".into()
    } else {
        format!("{x:.1e}")
    }
}

/// A figure's file name as the report links it.
pub(crate) fn png(stem: &str) -> String {
    format!("![{stem}]({stem}.png) ([SVG]({stem}.svg))")
}

/// The error text of a failed run, shortened to its first line.
pub(crate) fn failure_text(e: &SimError) -> String {
    let s = e.to_string();
    s.lines().next().unwrap_or("").chars().take(160).collect()
}
