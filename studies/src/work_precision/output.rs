//! What `mechgen work-precision` writes and prints: the CSV of the sweep and of the long runs,
//! the work-precision diagrams, and the table.

use super::plan::{Setting, WorkPrecisionArgs, REFERENCE_CHECK_TOL};
use super::runs::{LongSample, Measured, Measurements};
use crate::report::plot::{
    render_panels_png, render_panels_svg, render_png, render_svg, write_atomic, Figure, Series,
};
use mechgen_driver::text::{csv_number, stabilization_text};
use mechgen_driver::CliError;
use mechgen_runtime::Method;
use std::fmt::Write as _;
use std::path::PathBuf;

/// A CSV cell of a number, empty for `None`.
fn cell(x: Option<f64>) -> String {
    x.map_or_else(String::new, csv_number)
}

/// A CSV text cell: quoted (RFC 4180) when it has a comma or a quote; line breaks become spaces,
/// so every record is one line.
fn text_cell(s: &str) -> String {
    let s = s.replace(['\n', '\r'], " ");
    if s.contains([',', '"']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s
    }
}

/// Header of `<stem>.csv`.
pub const CSV_HEADER: &str =
    "method,tol,h,error,max_position_residual,max_velocity_residual,rhs_evals,steps,rejected,wall_median_s,status,message";

fn sweep_csv(m: &Measurements) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for row in &m.rows {
        let st = &row.setting;
        let head = format!("{},{},{}", st.method, cell(st.tol()), cell(st.h()));
        let _ = match &row.result {
            Ok(r) => writeln!(
                s,
                "{head},{},{},{},{},{},{},{},ok,",
                csv_number(r.error),
                csv_number(r.max_position_residual),
                csv_number(r.max_velocity_residual),
                r.rhs_evals,
                r.steps,
                r.rejected,
                csv_number(r.wall_median_s)
            ),
            Err(e) => writeln!(s, "{head},,,,,,,,failed,{}", text_cell(e)),
        };
    }
    s
}

fn long_csv(m: &Measurements) -> String {
    let mut s = String::from("method,tol,h,t,");
    if m.has_energy {
        s.push_str("energy_error,");
    }
    s.push_str("position_residual,velocity_residual\n");
    for trace in &m.long {
        let st = &trace.setting;
        for p in &trace.samples {
            let _ =
                write!(s, "{},{},{},{},", st.method, cell(st.tol()), cell(st.h()), csv_number(p.t));
            if m.has_energy {
                let _ = write!(s, "{},", csv_number(p.energy_error));
            }
            let _ = writeln!(
                s,
                "{},{}",
                csv_number(p.position_residual),
                csv_number(p.velocity_residual)
            );
        }
    }
    s
}

/// The methods of the rows, in order of first appearance.
fn methods_of<'a>(settings: impl Iterator<Item = &'a Setting>) -> Vec<Method> {
    let mut v = Vec::new();
    for s in settings {
        if !v.contains(&s.method) {
            v.push(s.method);
        }
    }
    v
}

/// The two work-precision diagrams: error against median wall time, and against evaluations.
fn sweep_figures(m: &Measurements, t_end: f64) -> (Figure, Figure) {
    let title =
        |what: &str| format!("{}, mode {}, t_end = {t_end}: error against {what}", m.model, m.mode);
    let y_label = "error at t_end (relative-or-absolute, max over q, u)";
    let mut wall =
        Figure::new(title("run time"), "median wall time of simulate, s", y_label).log_log();
    let mut evals =
        Figure::new(title("evaluations"), "right-hand side evaluations", y_label).log_log();
    for method in methods_of(m.rows.iter().map(|r| &r.setting)) {
        let ok: Vec<&Measured> = m
            .rows
            .iter()
            .filter(|r| r.setting.method == method)
            .filter_map(|r| r.result.as_ref().ok())
            .collect();
        wall.series.push(Series::line_points(
            method.name(),
            ok.iter().map(|r| (r.wall_median_s, r.error)).collect(),
        ));
        evals.series.push(Series::line_points(
            method.name(),
            ok.iter().map(|r| (r.rhs_evals as f64, r.error)).collect(),
        ));
    }
    (wall, evals)
}

/// The panels of the `--long` diagram: energy error (if the model has an energy) and the
/// residuals (if the mode has constraints) against t, log y.
fn long_panels(m: &Measurements, t_long: f64) -> Vec<Figure> {
    let mut panels = Vec::new();
    let trace = |f: &dyn Fn(&LongSample) -> f64| -> Vec<Series> {
        m.long
            .iter()
            .map(|tr| {
                Series::line(
                    format!("{} {}", tr.setting.method, tr.setting.accuracy_text()),
                    tr.samples.iter().map(|p| (p.t, f(p))).collect(),
                )
            })
            .collect()
    };
    if m.has_energy {
        let mut f = Figure::new("energy error", "t", "|E(t) - E(0)|").log_y();
        f.series = trace(&|p| p.energy_error);
        panels.push(f);
    }
    if m.mode_rows > 0 {
        let mut f = Figure::new("position residual (drift)", "t", "max |phi|").log_y();
        f.series = trace(&|p| p.position_residual);
        panels.push(f);
        let mut f = Figure::new("velocity residual (drift)", "t", "max |r|").log_y();
        f.series = trace(&|p| p.velocity_residual);
        panels.push(f);
    }
    // The first panel names the run; the others only what they show.
    if let Some(first) = panels.first_mut() {
        first.title = format!("{}, mode {}, to t = {t_long}: {}", m.model, m.mode, first.title);
    }
    panels
}

/// Renders every file in memory, then writes each atomically; returns the paths written.
pub(super) fn write_outputs(m: &Measurements) -> Result<Vec<PathBuf>, CliError> {
    let render = |e: std::io::Error| CliError::failure(format!("drawing the figures: {e}"));
    let mut files: Vec<(String, Vec<u8>)> =
        vec![(format!("{}.csv", m.stem), sweep_csv(m).into_bytes())];
    let (wall, evals) = sweep_figures(m, m.t_end);
    for (suffix, fig) in [("", wall), ("-evals", evals)] {
        files.push((
            format!("{}{suffix}.svg", m.stem),
            render_svg(&fig).map_err(render)?.into_bytes(),
        ));
        files.push((format!("{}{suffix}.png", m.stem), render_png(&fig).map_err(render)?));
    }
    if let Some(t_long) = m.t_long {
        files.push((format!("{}-long.csv", m.stem), long_csv(m).into_bytes()));
        let panels = long_panels(m, t_long);
        if !panels.is_empty() {
            files.push((
                format!("{}-long.svg", m.stem),
                render_panels_svg(&panels).map_err(render)?.into_bytes(),
            ));
            files.push((
                format!("{}-long.png", m.stem),
                render_panels_png(&panels).map_err(render)?,
            ));
        }
    }
    let mut written = Vec::with_capacity(files.len());
    for (name, bytes) in files {
        let path = m.dir.join(&name);
        write_atomic(&m.dir, &name, &bytes).map_err(|e| {
            mechgen_driver::files::cli_error(&format!("writing '{}'", path.display()), &e)
        })?;
        written.push(path);
    }
    Ok(written)
}

/// 3 significant digits, scientific; an exact 0 (a model without constraints) as `0`.
fn sci(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.2e}")
    }
}

/// A failure message cut to one screen line for the table (the CSV has all of it).
fn abridged(e: &str) -> String {
    const MAX: usize = 100;
    match e.char_indices().nth(MAX) {
        Some((i, _)) => format!("{} ... (all of it in the CSV)", &e[..i]),
        None => e.to_string(),
    }
}

/// What the command prints: the setting, the table, the long runs, the files.
pub(super) fn table(args: &WorkPrecisionArgs, m: &Measurements, written: &[PathBuf]) -> String {
    let mut s = String::new();
    let stab = stabilization_text(&args.stabilization);
    let repeats = if args.repeats == 1 {
        "1 timed run".to_string()
    } else {
        format!("median of {} timed runs", args.repeats)
    };
    let _ = writeln!(
        s,
        "work-precision: {}, mode {} ({} backend), t = 0 .. {}, stabilization {stab}, {repeats}",
        m.model, m.mode, m.backend, args.t_end
    );
    let r = &m.reference;
    if r.steps > 0 {
        let _ = writeln!(
            s,
            "reference: {} ({} steps, {} rhs evaluations, {:.3} s)",
            r.what, r.steps, r.rhs_evals, r.wall_s
        );
    } else {
        let _ = writeln!(s, "reference: {}", r.what);
    }
    let _ = match &r.check {
        None => Ok(()),
        Some(Ok(d)) => writeln!(
            s,
            "reference check: dop853 at {REFERENCE_CHECK_TOL:e} differs by {} (the reference's own error is likely smaller; errors near it are not resolved)",
            sci(*d)
        ),
        Some(Err(e)) => writeln!(s, "reference check: dop853 at {REFERENCE_CHECK_TOL:e} failed: {}", abridged(e)),
    };
    let _ = writeln!(s, "error: max over (q, u) at t_end of |x - x_ref| / max(1, |x_ref|)\n");
    let _ = writeln!(
        s,
        "{:<8}{:<13}{:>10}  {:>10}  {:>10}  {:>10}  {:>10}",
        "method", "tol / h", "error", "wall (s)", "rhs evals", "max |phi|", "max |r|"
    );
    for row in &m.rows {
        let st = &row.setting;
        let _ = match &row.result {
            Ok(x) => writeln!(
                s,
                "{:<8}{:<13}{:>10}  {:>10}  {:>10}  {:>10}  {:>10}",
                st.method.name(),
                st.accuracy_text(),
                sci(x.error),
                sci(x.wall_median_s),
                x.rhs_evals,
                sci(x.max_position_residual),
                sci(x.max_velocity_residual)
            ),
            Err(e) => writeln!(
                s,
                "{:<8}{:<13}failed: {}",
                st.method.name(),
                st.accuracy_text(),
                abridged(e)
            ),
        };
    }
    if let Some(t_long) = args.long {
        let _ = writeln!(
            s,
            "\nlong runs to t = {t_long} (every method at its middle tolerance or step size):"
        );
        if !m.has_energy {
            let _ = writeln!(s, "  (the model has no output 'energy': no energy error)");
        }
        if m.mode_rows == 0 {
            let _ = writeln!(s, "  (mode {} has no constraints: no residuals to plot)", m.mode);
        }
        for tr in &m.long {
            let max = |f: fn(&LongSample) -> f64| tr.samples.iter().map(f).fold(0.0, f64::max);
            let mut parts = Vec::new();
            if m.has_energy {
                parts.push(format!("max |E - E0| {}", sci(max(|p| p.energy_error))));
            }
            if m.mode_rows > 0 {
                parts.push(format!(
                    "max |phi| {}, max |r| {}",
                    sci(max(|p| p.position_residual)),
                    sci(max(|p| p.velocity_residual))
                ));
            }
            if let Some(e) = &tr.failure {
                let t = tr.samples.last().map_or(0.0, |p| p.t);
                parts.push(format!("failed after t = {t}: {}", abridged(e)));
            }
            let _ = writeln!(
                s,
                "  {:<8}{:<13}{}",
                tr.setting.method.name(),
                tr.setting.accuracy_text(),
                parts.join(", ")
            );
        }
    }
    let _ = writeln!(s, "\nwritten:");
    for p in written {
        let _ = writeln!(s, "  {}", p.display());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_text_cells_are_quoted() {
        assert_eq!(text_cell("plain"), "plain");
        assert_eq!(text_cell("a, b"), "\"a, b\"");
        assert_eq!(text_cell("say \"x\"\nnext"), "\"say \"\"x\"\" next\"");
    }
}
