//! The seed's sphere over its initial spin and position for `mechgen paper`: when, and on which
//! line, it first leaves a line, as a function of `omega0` and `X0` (Figure 6, a heat map), from
//! a batch of runs ([`mechgen_runtime::batch`], as `mechgen sweep` runs them). The same figure
//! is `mechgen sweep sphere_skew_lines --grid omega0=-3:-0.5:40 --grid X0=1.5:3.5:40 --plot
//! event1.t` (docs/sweeps.md#heat-maps).

use std::fmt::Write as _;
use std::path::Path;

use mechgen_driver::heat_map::HeatMap;
use mechgen_driver::models::compiled_model;
use mechgen_driver::CliError;
use mechgen_models::sphere_skew_lines as sphere;
use mechgen_runtime::batch::{run_batch, BatchOptions, Case, CaseOutcome, StartMode};
use mechgen_runtime::{EventKind, SimOptions};

/// The grid: spins and positions about the paper's (`omega0 = -1.55`, `X0 = 2.5`).
const OMEGA0: (f64, f64) = (-3.0, -0.5);
const X0: (f64, f64) = (1.5, 3.5);
const COUNT: usize = 40;
const T_END: f64 = 10.0;

fn axis((a, b): (f64, f64)) -> Vec<f64> {
    (0..COUNT).map(|k| a + (b - a) * k as f64 / (COUNT - 1) as f64).collect()
}

/// Runs the grid in S2, writes `fig6_release_time` (.svg, .png) into `out`, returns the section
/// of `paper.md` (Markdown).
pub fn release_map(out: &Path) -> Result<String, CliError> {
    let model = (compiled_model(sphere::INFO.name)?.new)();
    let index = |name: &str| {
        sphere::INFO.parameters.iter().position(|p| p.name == name).expect("a parameter")
    };
    let (i_omega, i_x) = (index("omega0"), index("X0"));
    let (omegas, xs) = (axis(OMEGA0), axis(X0));
    let cases: Vec<Case> = omegas
        .iter()
        .flat_map(|&w| {
            xs.iter()
                .map(move |&x| Case { params: vec![(i_omega, w), (i_x, x)], ..Case::default() })
        })
        .collect();
    let sim = SimOptions {
        mode: sphere::INFO.mode_index("S2").expect("a declared mode"),
        t_end: T_END,
        ..SimOptions::default()
    };
    let options = BatchOptions { sim, start: StartMode::Given, jobs: 0 };
    // The first release: its time and line; `Err` for a run that failed.
    let first = run_batch(&*model, &cases, &options, |_, run| match run.outcome {
        CaseOutcome::Ran { summary, .. } => {
            Ok(summary.events.iter().find(|e| e.kind == EventKind::Release).map(|e| (e.t, e.name)))
        }
        CaseOutcome::Failed(e) => Err(e.to_string()),
        CaseOutcome::Panicked(m) => Err(m),
    })
    .map_err(|e| CliError::failure(format!("the release map: {e}")))?;
    if let Some((k, Err(e))) = first.iter().enumerate().find(|(_, r)| r.is_err()) {
        return Err(CliError::failure(format!("the release map, case {k}: {e}")));
    }
    let values: Vec<f64> = first
        .iter()
        .map(|r| r.as_ref().ok().and_then(|f| f.map(|(t, _)| t)).unwrap_or(f64::NAN))
        .collect();
    let map = HeatMap {
        x: "omega0".into(),
        y: "X0".into(),
        column: "first release t".into(),
        xs: omegas,
        ys: xs,
        values,
        stem: out.join("fig6_release_time"),
        title: "sphere in S2: the time of its first release".into(),
    };
    crate::report::heat_map::write_heat_map(&map)?;

    let released: Vec<(f64, &str)> =
        first.iter().filter_map(|r| r.clone().ok().flatten()).collect();
    let line = |name: &str| released.iter().filter(|(_, l)| *l == name).count();
    let (t_min, t_max) = released
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(t, _)| (a.min(t), b.max(t)));
    let mut s = String::new();
    let _ = writeln!(s, "\n## Figure 6: where the sphere first leaves a line\n");
    let _ = writeln!(
        s,
        "The sphere in S2 over a {COUNT} × {COUNT} grid of its initial spin omega0 in [{}, {}] and \
         position X0 in [{}, {}] (the paper's: -1.55 and 2.5), to t = {T_END}, at the default \
         tolerances: {} runs, {} with a release ({} first on line1, {} first on line2), the first \
         at t = {:.3} … {:.3}. `fig6_release_time` (.svg, .png): its time; grey, no release.",
        OMEGA0.0,
        OMEGA0.1,
        X0.0,
        X0.1,
        cases.len(),
        released.len(),
        line("line1"),
        line("line2"),
        t_min,
        t_max,
    );
    Ok(s)
}
