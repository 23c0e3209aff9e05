//! A pendulum with a stiff spring (`models/stiff_spring_pendulum.toml`): a bob on a rod (a
//! holonomic constraint, so the reaction formula is in the loop) and a second bob on a spring of
//! stiffness `k` below it. The spring's frequency `√(k/m)` is the stiff eigenvalue; it is barely
//! excited (the start is at the static stretch), so the motion that matters is the slow swing,
//! and an explicit method's step is bounded by stability, not accuracy. The cost is counted in
//! right-hand-side evaluations (for Radau IIA including the finite-difference Jacobians) at a
//! given error of the positions at `t_end`.

use super::by_name::{model, set_param};
use super::markdown::{e2, failure_text, png, table, Section};
use crate::report::plot::{Figure, Series};
use mechgen_driver::CliError;
use mechgen_runtime::{Control, DynModel, InitialOverrides, Method, RunSummary, SimOptions};
use std::time::Instant;

/// One stiff model of the sweep.
struct Case {
    /// The compiled model.
    model: &'static str,
    /// Stem of the figure files.
    stem: &'static str,
    /// The mass the spring acts on, for ω = √(k/m) and the damping c = 2ζ√(k m).
    mass: f64,
}

const ROTATING: Case = Case { model: "stiff_spring_pendulum", stem: "stiff-spring", mass: 1.0 };
const FIXED: Case = Case { model: "spring_mounted_pendulum", stem: "spring-mount", mass: 3.0 };

/// The error of the positions at `t_end` that both methods are asked to reach (metres; the rod is
/// 1 m long). Above the fast mode's amplitude (≈ m₂g/k) for every stiffness, which the implicit
/// method damps and the reference resolves.
const TARGET: f64 = 1e-6;

/// One run of a sweep.
struct Run {
    method: Method,
    tol: f64,
    /// `None` if the run failed.
    error: Option<f64>,
    rhs_evals: usize,
    jacobians: usize,
    steps: usize,
    wall_s: f64,
}

fn simulate(
    model: &dyn DynModel,
    method: Method,
    tol: f64,
    t_end: f64,
) -> Result<(RunSummary, f64), String> {
    let opts = SimOptions {
        t_end,
        rtol: tol,
        atol: tol,
        method,
        max_steps: 20_000_000,
        ..Default::default()
    };
    let start = Instant::now();
    let mut observer = |_: f64, _: usize, _: &[f64], _: &[f64]| Control::Continue;
    let s = model
        .simulate(&opts, InitialOverrides::default(), &mut observer)
        .map_err(|e| failure_text(&e))?;
    Ok((s, start.elapsed().as_secs_f64()))
}

/// The damping ratio of the damped case: the spring's own mode decays in about `1/(ζω)`.
const ZETA: f64 = 0.05;

pub(super) fn section(quick: bool) -> Result<Section, CliError> {
    let mut md =
        String::from("## 1. A pendulum with a stiff spring: explicit against implicit\n\n");
    let mut figures = Vec::new();
    md.push_str(&format!(
        "Two models, each from rest at θ₀ = 1 rad, t_end = {} s: `stiff_spring_pendulum` (a bob on a 1 m rod, a \
         second bob of 1 kg hanging from it on a spring of stiffness k, which turns with the swing) and \
         `spring_mounted_pendulum` (a pendulum on a 2 kg cart that a spring of stiffness k holds along a fixed \
         rail). Error: the largest position error at t_end against DOP853 at rtol = atol = {:e}. Tolerances \
         rtol = atol ∈ {{{}}}. The tables give the right-hand-side evaluations (Radau IIA: including the \
         finite-difference Jacobian columns) of the cheapest run that reaches a position error ≤ {TARGET:e} m, \
         undamped and with a damper of damping ratio ζ = {ZETA} (c = 2ζ√(k m)).\n\n",
        if quick { 0.2 } else { 2.0 },
        if quick { 1e-11 } else { 1e-12 },
        tols(quick).iter().map(|t| format!("{t:e}")).collect::<Vec<_>>().join(", ")
    ));
    for damped in [false, true] {
        let (text, fig) = sweep(&ROTATING, quick, damped)?;
        md.push_str(&format!(
            "### Spring turning with the swing (`stiff_spring_pendulum`){}\n\n{text}",
            if damped { ", damped" } else { "" }
        ));
        figures.extend(fig);
    }
    for damped in [false, true] {
        let (text, fig) = sweep(&FIXED, quick, damped)?;
        md.push_str(&format!(
            "### Spring along a fixed direction (`spring_mounted_pendulum`){}\n\n{text}",
            if damped { ", damped" } else { "" }
        ));
        figures.extend(fig);
    }
    md.push_str(
        "The explicit methods' cost grows like √k: their step is bounded by the stability region \
         (h·ω ≲ 3…6) whatever the tolerance, so at loose tolerances they take as many steps as at tight ones. \
         Radau IIA is L-stable. With the damped spring along a fixed direction (the last table) the spring's \
         own mode dies out after ~1/(ζω), the solution follows the slow swing, and so does Radau IIA's step: \
         its cost does not grow with k, and at the stiffest k it needs the fewest evaluations by the factor in \
         the last column. Undamped, the fast mode excited at the release stays in the solution (in the \
         velocities above all), every method's error control has to follow it, and the implicit method's \
         advantage shrinks to what its larger stable step buys. On the spring that turns with the swing the \
         implicit method is held back by something else: the stiff force k(L − l₂) n̂ changes direction with \
         the motion, a geometric nonlinearity of size k·|Δx⊥|²/(2L) over a step, and the simplified Newton \
         iteration diverges once the step exceeds about 1.5e-3 s whatever k (Newton failures, not error-test \
         failures, limit its step), so there its advantage is the ratio of that step to the explicit stability \
         bound.\n",
    );
    Ok(Section { markdown: md, figures })
}

fn tols(quick: bool) -> &'static [f64] {
    if quick {
        &[1e-4, 1e-6, 1e-8]
    } else {
        &[1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]
    }
}

/// One sweep over the stiffness of `case`, undamped or with damping ratio [`ZETA`].
fn sweep(
    case: &Case,
    quick: bool,
    damped: bool,
) -> Result<(String, Option<(Figure, String)>), CliError> {
    let ks: &[f64] = if quick { &[1e4, 1e6] } else { &[1e4, 1e5, 1e6, 1e7, 1e8] };
    let tols = tols(quick);
    let t_end = if quick { 0.2 } else { 2.0 };
    let ref_tol = if quick { 1e-11 } else { 1e-12 };
    let methods = [Method::Dopri5, Method::Dop853, Method::Radau5];

    let mut summary_rows = Vec::new();
    let mut figure = None;
    let mut detail = String::new();
    for &k in ks {
        let mut model = model(case.model)?;
        set_param(&mut *model, "k", k);
        let c = if damped { 2.0 * ZETA * (k * case.mass).sqrt() } else { 0.0 };
        set_param(&mut *model, "c", c);
        let (reference, _) = simulate(&*model, Method::Dop853, ref_tol, t_end).map_err(|e| {
            CliError::failure(format!("stiff spring k = {k:e}: reference failed: {e}"))
        })?;
        let mut runs = Vec::new();
        for method in methods {
            for &tol in tols {
                runs.push(match simulate(&*model, method, tol, t_end) {
                    Ok((s, wall_s)) => Run {
                        method,
                        tol,
                        error: Some(
                            s.q.iter()
                                .zip(&reference.q)
                                .map(|(a, b)| (a - b).abs())
                                .fold(0.0, f64::max),
                        ),
                        rhs_evals: s.rhs_evals,
                        jacobians: s.jacobians,
                        steps: s.steps,
                        wall_s,
                    },
                    Err(_) => Run {
                        method,
                        tol,
                        error: None,
                        rhs_evals: 0,
                        jacobians: 0,
                        steps: 0,
                        wall_s: f64::NAN,
                    },
                });
            }
        }
        // The cheapest run of each method that reaches the target.
        let cheapest = |m: Method| {
            runs.iter()
                .filter(|r| r.method == m && r.error.is_some_and(|e| e <= TARGET))
                .map(|r| r.rhs_evals)
                .min()
        };
        let (explicit, implicit, dp5) =
            (cheapest(Method::Dop853), cheapest(Method::Radau5), cheapest(Method::Dopri5));
        let ratio = match (explicit, implicit) {
            (Some(e), Some(i)) => format!("{:.1}", e as f64 / i as f64),
            _ => "—".into(),
        };
        let count = |c: Option<usize>| c.map_or("not reached".to_string(), |c| c.to_string());
        summary_rows.push(vec![
            format!("{k:.0e}"),
            format!("{:.0}", (k / case.mass).sqrt()),
            count(dp5),
            count(explicit),
            count(implicit),
            ratio,
        ]);

        let stiffest = k == *ks.last().unwrap();
        if stiffest {
            detail = detail_table(k, &runs);
            let stem =
                format!("{}{}-work-precision", case.stem, if damped { "-damped" } else { "" });
            let what = if damped { format!(", ζ = {ZETA}") } else { String::new() };
            let name = case.model;
            let mut fig = Figure::new(
                format!("{name}, k = {k:.0e}{what}: error vs cost"),
                "right-hand-side evaluations",
                "max position error at t_end (m)",
            )
            .log_log();
            for method in methods {
                let pts = runs
                    .iter()
                    .filter(|r| r.method == method)
                    .filter_map(|r| r.error.map(|e| (r.rhs_evals as f64, e.max(1e-16))))
                    .collect();
                fig.series.push(Series::line_points(method.name(), pts));
            }
            fig.hlines.push(TARGET);
            figure = Some((fig, stem));
        }
    }

    let mut md = String::new();
    md.push_str(&table(
        &["k (N/m)", "ω = √(k/m) (rad/s)", "dopri5", "dop853", "radau5", "dop853 / radau5"],
        &summary_rows,
    ));
    let stem = figure.as_ref().map_or(String::new(), |f| f.1.clone());
    md.push_str(&format!("\nEvery run of the stiffest case:\n\n{detail}\n{}\n\n", png(&stem)));
    Ok((md, figure))
}

fn detail_table(k: f64, runs: &[Run]) -> String {
    let rows: Vec<Vec<String>> = runs
        .iter()
        .map(|r| {
            vec![
                r.method.name().to_string(),
                format!("{:e}", r.tol),
                r.error.map_or("failed".into(), e2),
                r.rhs_evals.to_string(),
                r.jacobians.to_string(),
                r.steps.to_string(),
                format!("{:.3}", r.wall_s),
            ]
        })
        .collect();
    format!(
        "k = {k:.0e}:\n\n{}",
        table(
            &["method", "tol", "position error", "rhs evals", "jacobians", "steps", "wall (s)"],
            &rows
        )
    )
}
