//! Housner's rocking block (`models/rocking_block.toml`) for `mechgen paper`: the figure of its
//! angle and angular velocity against time through its impacts, and a table of the impacts
//! against the closed-form ratio `1 − (3/2) sin²α` (docs/design/variable-structure.md#impacts).

use std::fmt::Write as _;
use std::path::Path;

use mechgen_driver::models::compiled_model;
use mechgen_driver::CliError;
use mechgen_models::rocking_block as block;
use mechgen_runtime::{Control, EventKind, InitialOverrides, SimOptions};

use crate::report::plot::{write_panels, Figure, Series};

/// The run: tight tolerances, sampled finely enough to draw the ever faster rocking.
const TOL: f64 = 1e-11;
const SAMPLE: f64 = 0.001;
const T_END: f64 = 4.0;

/// Runs the block, writes `fig5_rocking_block` (.svg, .png) into `out`, returns the section of
/// `paper.md` (Markdown).
pub fn rocking_block(out: &Path) -> Result<String, CliError> {
    let model = (compiled_model(block::INFO.name)?.new)();
    let info = model.info();
    let param = |name: &str| {
        let i = info.parameters.iter().position(|p| p.name == name).expect("a parameter");
        model.param(i)
    };
    let (b, h, theta0) = (param("b"), param("h"), param("theta0"));
    let alpha = (b / h).atan();
    let ratio = 1.0 - 1.5 * alpha.sin().powi(2);
    let opts = SimOptions {
        mode: info.mode_index("on_A").expect("a declared mode"),
        t_end: T_END,
        rtol: TOL,
        atol: TOL,
        sample: Some(SAMPLE),
        ..Default::default()
    };
    let (mut theta, mut omega) = (Vec::new(), Vec::new());
    let mut observer = |t: f64, _: usize, q: &[f64], u: &[f64]| {
        theta.push((t, q[2]));
        omega.push((t, u[2]));
        Control::Continue
    };
    let summary = model
        .simulate(&opts, InitialOverrides::default(), &mut observer)
        .map_err(|e| CliError::failure(format!("rocking_block: {e}")))?;
    let impacts: Vec<_> = summary.events.iter().filter(|e| e.impact.is_some()).collect();

    let mut angle = Figure::new("Housner's rocking block: angle", "t", "θ");
    angle.series.push(Series::line("θ (θ > 0: on corner A, θ < 0: on B)", theta));
    angle.hlines.push(0.0);
    let mut rate = Figure::new("angular velocity, jumping at each impact", "t", "θ̇");
    rate.series.push(Series::line("θ̇", omega));
    rate.series.push(Series::points(
        "after each impact",
        impacts
            .iter()
            .map(|e| (e.t, e.impact.as_ref().map_or(f64::NAN, |i| i.u_after[2])))
            .collect(),
    ));
    rate.hlines.push(0.0);
    let io = |e: std::io::Error| {
        mechgen_driver::files::cli_error(&format!("writing into '{}'", out.display()), &e)
    };
    write_panels(&[angle, rate], out, "fig5_rocking_block").map_err(io)?;

    let mut s = String::new();
    let _ = writeln!(s, "\n## Beyond the paper: Housner's rocking block\n");
    let _ = writeln!(
        s,
        "A block 2b × 2h = {:.1} × {:.1} (α = atan(b/h) = {alpha:.4}), released from rest tilted by θ₀ = {theta0} on corner A, rocks on its \
         corners with plastic, sticking impacts (`models/rocking_block.toml`). Each impact multiplies θ̇ by 1 − (3/2) sin²α = {ratio:.6} \
         (Housner 1963). Dormand–Prince 5(4), rtol = atol = {TOL:e}, to t = {T_END}.\n",
        2.0 * b,
        2.0 * h
    );
    let _ = writeln!(s, "| impact | t | corner | θ̇ before | θ̇ after | ratio − closed form |\n|---|---|---|---|---|---|");
    for (k, e) in impacts.iter().enumerate().take(8) {
        let imp = e.impact.as_ref().expect("an impact");
        let (before, after) = (imp.u_before[2], imp.u_after[2]);
        let kind = if e.kind == EventKind::Capture { " (capture)" } else { "" };
        let _ = writeln!(
            s,
            "| {} | {:.6} | {}{kind} | {before:.6} | {after:.6} | {:.1e} |",
            k + 1,
            e.t,
            e.name,
            after / before - ratio
        );
    }
    let capture = impacts.iter().find(|e| e.kind == EventKind::Capture);
    let _ = writeln!(
        s,
        "\n{} impacts in all; {} The block then rests on both corners (mode `{}`, 4 rows of rank 3) to t = {}.\n\nFigure: `fig5_rocking_block` (.svg, .png).",
        impacts.len(),
        capture.map_or("no capture.".to_string(), |c| format!(
            "the rocking is captured at t = {:.6}, its rebound too small to resolve.",
            c.t
        )),
        summary.final_mode_name,
        summary.t
    );
    Ok(s)
}
