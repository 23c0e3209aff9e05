//! A singular configuration inside a redundant mode: the parallelogram linkage with a redundant
//! third crank (`models/parallelogram_redundant.toml`), three distance constraints on three
//! coordinates, rank 2, rank 1 where the cranks are horizontal (θ = ±π/2). Released from rest at
//! amplitudes below and above π/2, with each of dopri5, dop853 and radau5 at the library's default
//! tolerances and [`Stabilization::Auto`] (which projects where the drift is amplified near a
//! singular configuration). The coupler translates on a circle of the crank length, so the motion
//! is that of a simple pendulum at every amplitude: the energy, the coupler's rotation φ = 0 and
//! the period `4 sqrt(l/g) K(sin(θ0/2))` check the physics, also after a passage through the
//! singular configuration. A finer sweep of the amplitudes above π/2 counts the passages that
//! succeed.

use super::by_name::{model, output_index, param, set_param};
use super::markdown::{e2, failure_text, table, Section};
use mechgen_driver::CliError;
use mechgen_runtime::{
    Control, EventKind, InitialOverrides, Method, RunSummary, SimError, SimOptions, Stabilization,
};
use std::f64::consts::FRAC_PI_2;
use std::time::Instant;

type Summary = RunSummary;

/// Release amplitudes (rad) of the main table: below π/2 the cranks never reach the horizontal,
/// above it they pass it twice per period.
const AMPLITUDES: [f64; 6] = [1.0, 1.5, 1.55, 2.0, 2.5, 3.0];
const QUICK_AMPLITUDES: [f64; 2] = [1.0, 2.5];
/// The sweep above π/2: `SWEEP_FROM + k · SWEEP_STEP`, k < `SWEEP_COUNT` (`QUICK_SWEEP_COUNT`).
const SWEEP_FROM: f64 = 1.6;
const SWEEP_STEP: f64 = 0.1;
const SWEEP_COUNT: usize = 16;
const QUICK_SWEEP_COUNT: usize = 4;
const METHODS: [Method; 3] = [Method::Dopri5, Method::Dop853, Method::Radau5];
const T_END: f64 = 10.0;
/// A run has the pendulum's physics if |ΔE| / (m g l), |φ| and |φ̇| (rad, rad/s) stay at or below
/// this at the accepted steps.
const RIGHT: f64 = 1e-6;

/// Complete elliptic integral of the first kind `K(k)`, `0 ≤ k < 1`, by the arithmetic–geometric
/// mean: `K(k) = π / (2 AGM(1, √(1 − k²)))`.
fn ellip_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - k * k).sqrt());
    // Quadratic convergence: a handful of iterations for k < 1 (K(1) is infinite).
    for _ in 0..64 {
        if (a - b).abs() <= 1e-15 * a {
            break;
        }
        (a, b) = ((a + b) / 2.0, (a * b).sqrt());
    }
    std::f64::consts::PI / (a + b)
}

/// The larger of the two, NaN once either is NaN (a NaN energy must not be dropped by `max`).
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// One release: what the observer saw at the accepted states, and the run's result.
struct Run {
    method: Method,
    theta0: f64,
    /// Largest |E − E0| / (m g l), |φ| and |φ̇| at the accepted states (up to the failure of a run
    /// that fails).
    de: f64,
    phi: f64,
    w: f64,
    /// Smallest accepted step, the first (the method's start-up) and the last (cut to end at
    /// t_end) left out.
    h_min: f64,
    /// The closed-form period.
    period_exact: f64,
    wall_s: f64,
    result: Result<Summary, SimError>,
}

impl Run {
    /// The period from the located crossings of the downward vertical (event `bottom`, at T/4,
    /// 3T/4, 5T/4, …): of the one or two full periods they span, the one farther from the closed
    /// form.
    fn period(&self) -> Option<f64> {
        let s = self.result.as_ref().ok()?;
        let c: Vec<f64> = s
            .events
            .iter()
            .filter(|e| e.kind == EventKind::User && e.name == "bottom")
            .map(|e| e.t)
            .collect();
        let periods: Vec<f64> = c.windows(3).take(2).map(|w| w[2] - w[0]).collect();
        periods
            .into_iter()
            .max_by(|a, b| (a - self.period_exact).abs().total_cmp(&(b - self.period_exact).abs()))
    }

    fn period_error(&self) -> Option<f64> {
        self.period().map(|p| (p - self.period_exact).abs() / self.period_exact)
    }

    fn reached_t_end(&self) -> bool {
        matches!(&self.result, Ok(s) if s.stopped_early.is_none())
    }

    /// Reached t_end with the pendulum's energy and no turning of the coupler.
    fn right(&self) -> bool {
        self.reached_t_end() && self.de <= RIGHT && self.phi <= RIGHT && self.w <= RIGHT
    }

    fn singular(&self) -> bool {
        matches!(self.result, Err(SimError::SingularConfiguration { .. }))
    }

    fn rank_changes(&self) -> Option<usize> {
        self.result
            .as_ref()
            .ok()
            .map(|s| s.events.iter().filter(|e| e.kind == EventKind::RankChange).count())
    }
}

fn release(theta0: f64, method: Method) -> Run {
    let mut model = model("parallelogram_redundant").expect("a compiled model of this build");
    set_param(&mut *model, "theta0", theta0);
    let model = &*model;
    let (l, g) = (param(model, "l"), param(model, "g"));
    let mgl = param(model, "m") * g * l;
    let period_exact = 4.0 * (l / g).sqrt() * ellip_k((theta0 / 2.0).sin());
    let (ie, ip) = (output_index(model, "energy"), output_index(model, "phi_dev"));
    let iw = model
        .info()
        .velocities
        .iter()
        .position(|v| *v == "w")
        .expect("parallelogram_redundant has the velocity w");
    let opts = SimOptions {
        method,
        t_end: T_END,
        stabilization: Stabilization::Auto,
        ..Default::default()
    };
    let mut out = vec![0.0; model.info().outputs.len()];
    let (mut e0, mut de, mut phi, mut w) = (None, 0.0, 0.0, 0.0);
    let (mut t_prev, mut steps_seen, mut h_min) = (None::<f64>, 0usize, f64::INFINITY);
    let start = Instant::now();
    let result = model.simulate(
        &opts,
        InitialOverrides::default(),
        &mut |t: f64, _: usize, q: &[f64], u: &[f64]| {
            model.outputs(t, q, u, &mut out);
            let e0 = *e0.get_or_insert(out[ie]);
            de = nan_max(de, (out[ie] - e0).abs() / mgl);
            phi = nan_max(phi, out[ip].abs());
            w = nan_max(w, u[iw].abs());
            if let Some(tp) = t_prev {
                steps_seen += 1;
                if steps_seen > 1 && t < T_END {
                    h_min = h_min.min(t - tp);
                }
            }
            t_prev = Some(t);
            Control::Continue
        },
    );
    let wall_s = start.elapsed().as_secs_f64();
    // No step to measure (a run failing at once): NaN, printed as "—".
    let h_min = if h_min.is_finite() { h_min } else { f64::NAN };
    Run { method, theta0, de, phi, w, h_min, period_exact, wall_s, result }
}

/// The failure in short: its kind, time and rank for a singular configuration, else the first
/// line of the runtime's message.
fn short_failure(e: &SimError) -> String {
    let text = match e {
        SimError::SingularConfiguration { residual_rhs_rel, rank, rows, at, .. } => {
            format!("SingularConfiguration at t = {:.3}: rank {rank} of {rows}, constraint accelerations wrong by {}", at.t, e2(*residual_rhs_rel))
        }
        e => failure_text(e),
    };
    text.replace('|', "\\|")
}

fn row(r: &Run) -> Vec<String> {
    let dash = || "—".to_string();
    let (outcome, rank, steps, projections, rhs) = match &r.result {
        Ok(s) => (
            match &s.stopped_early {
                None => format!("reached t = {:.3}", s.t),
                Some(stop) => format!("stopped at t = {:.3}: {}", stop.t, stop.reason),
            },
            format!("{} … {}", s.min_rank, s.max_rank),
            s.steps.to_string(),
            s.projections.to_string(),
            s.rhs_evals.to_string(),
        ),
        Err(e) => (format!("failed: {}", short_failure(e)), dash(), dash(), dash(), dash()),
    };
    vec![
        r.method.name().to_string(),
        format!("{}", r.theta0),
        outcome,
        e2(r.de),
        e2(r.phi),
        e2(r.w),
        e2(r.h_min),
        rank,
        r.rank_changes().map_or_else(dash, |n| n.to_string()),
        steps,
        projections,
        rhs,
        r.period().map_or_else(dash, |p| format!("{p:.6}")),
        format!("{:.6}", r.period_exact),
        r.period_error().map_or_else(dash, e2),
        format!("{:.0}", 1e3 * r.wall_s),
    ]
}

/// `—` for none, else the largest (NaN if any is NaN) in `e2`.
fn max_e2(xs: impl Iterator<Item = f64>) -> String {
    xs.reduce(nan_max).map_or_else(|| "—".to_string(), e2)
}

fn min_e2(xs: impl Iterator<Item = f64>) -> String {
    xs.reduce(f64::min).map_or_else(|| "—".to_string(), e2)
}

/// `lo … hi`, or one number if they are equal, `—` for none.
fn range(xs: impl Iterator<Item = usize>) -> String {
    let xs: Vec<usize> = xs.collect();
    match (xs.iter().min(), xs.iter().max()) {
        (Some(a), Some(b)) if a == b => a.to_string(),
        (Some(a), Some(b)) => format!("{a} … {b}"),
        _ => "—".to_string(),
    }
}

fn list(xs: Vec<String>) -> String {
    if xs.is_empty() {
        "none".to_string()
    } else {
        xs.join(", ")
    }
}

/// The sweep's grid, without the amplitudes the main table runs already.
fn sweep_amplitudes(quick: bool, main: &[f64]) -> Vec<f64> {
    (0..sweep_count(quick)).map(grid_point).filter(|a| !main.contains(a)).collect()
}

fn sweep_count(quick: bool) -> usize {
    if quick {
        QUICK_SWEEP_COUNT
    } else {
        SWEEP_COUNT
    }
}

/// The sweep's k-th amplitude, rounded so that it prints as 1.6, 1.7, … (and compares equal to
/// the main table's).
fn grid_point(k: usize) -> f64 {
    ((SWEEP_FROM + k as f64 * SWEEP_STEP) * 1e6).round() / 1e6
}

/// The runs of one method above π/2, main table and sweep, in increasing θ0.
fn above<'a>(runs: &'a [Run], sweep: &'a [Run], method: Method) -> Vec<&'a Run> {
    let mut v: Vec<&Run> =
        runs.iter().chain(sweep).filter(|r| r.method == method && r.theta0 > FRAC_PI_2).collect();
    v.sort_by(|a, b| a.theta0.total_cmp(&b.theta0));
    v
}

/// How often the outcome (right or not) changes from one amplitude to the next.
fn outcome_changes(above: &[&Run]) -> usize {
    above.windows(2).filter(|w| w[0].right() != w[1].right()).count()
}

/// Per method, the runs above π/2: counts, the amplitudes that are not right, and what the failed
/// runs saw before they stopped.
fn sweep_row(method: Method, above: &[&Run]) -> Vec<String> {
    let count = |f: &dyn Fn(&Run) -> bool| above.iter().filter(|r| f(r)).count().to_string();
    let failed = || above.iter().filter(|r| r.result.is_err());
    vec![
        method.name().to_string(),
        above.len().to_string(),
        count(&Run::right),
        count(&Run::singular),
        count(&|r| r.result.is_err() && !r.singular()),
        count(&|r| r.reached_t_end() && !r.right()),
        list(above.iter().filter(|r| !r.right()).map(|r| format!("{}", r.theta0)).collect()),
        outcome_changes(above).to_string(),
        max_e2(failed().map(|r| r.w)),
        min_e2(failed().map(|r| r.h_min)),
    ]
}

pub(super) fn section(quick: bool) -> Result<Section, CliError> {
    let amplitudes: &[f64] = if quick { &QUICK_AMPLITUDES } else { &AMPLITUDES };
    let runs: Vec<Run> =
        METHODS.iter().flat_map(|&m| amplitudes.iter().map(move |&a| release(a, m))).collect();
    let sweep_at = sweep_amplitudes(quick, amplitudes);
    let sweep: Vec<Run> =
        METHODS.iter().flat_map(|&m| sweep_at.iter().map(move |&a| release(a, m))).collect();
    let defaults = SimOptions::default();
    let mut md = format!(
        "## 5. A singular configuration inside a redundant mode\n\n\
         `parallelogram_redundant`: a coupler carrying all the mass on three equal, parallel, massless cranks of length l \
         (three distance constraints on the three coordinates x, y, φ of the coupler). A has rank 2 (one constraint is redundant) \
         and rank 1 where the cranks are horizontal (θ = ±π/2), a singular configuration inside the mode. The coupler translates \
         on a circle of radius l, so at every amplitude the motion is a simple pendulum's: φ = φ̇ = 0, the energy E = T + V (the \
         model's output `energy`) is conserved, and the period is 4 √(l/g) K(sin(θ0/2)) (K by the arithmetic–geometric mean). \
         Released from rest at θ0 (above π/2 the cranks pass the horizontal twice per period), t_end = {T_END} s, the library's \
         default tolerances (rtol = {:e}, atol = {:e}), stabilization `auto` set explicitly (an accepted state is projected onto \
         the constraint manifold where the constraint accelerations come out wrong by more than `AUTO_PROJECTION_TOL` = {:e} of \
         themselves). ΔE is relative to m g l (E0 = −m g l cos θ0 vanishes at π/2); ΔE, φ, φ̇ and the smallest step (the first \
         and the last step left out) are taken at the accepted steps, also for a run that fails (up to its failure); the rank, \
         events, steps, projections and evaluations come from the run's summary, which a failed run does not return. The period \
         is measured between the located crossings of the downward vertical (event `bottom`).\n\n",
        defaults.rtol,
        defaults.atol,
        mechgen_runtime::stabilization::AUTO_PROJECTION_TOL,
    );
    md.push_str(&table(
        &[
            "method",
            "θ0",
            "outcome",
            "max \\|ΔE\\| / (m g l)",
            "max \\|φ\\|",
            "max \\|φ̇\\|",
            "min step (s)",
            "rank of A",
            "rank_change events",
            "steps",
            "projections",
            "rhs evals",
            "period",
            "closed form",
            "rel. error",
            "wall (ms)",
        ],
        &runs.iter().map(row).collect::<Vec<_>>(),
    ));
    md.push_str(&format!(
        "\nAll the amplitudes above π/2: those of the table and θ0 = {} … {} in steps of {SWEEP_STEP}, the same settings. A run \
         is right if it reaches t_end with |ΔE| / (m g l), |φ| and |φ̇| ≤ {} at the accepted steps. The last columns are over \
         the failed runs, up to their failure.\n\n",
        grid_point(0),
        grid_point(sweep_count(quick) - 1),
        e2(RIGHT),
    ));
    md.push_str(&table(
        &[
            "method",
            "runs",
            "right",
            "SingularConfiguration",
            "other failure",
            "reached t_end, wrong",
            "θ0 not right",
            "changes of outcome along θ0",
            "failed: max \\|φ̇\\|",
            "failed: min step (s)",
        ],
        &METHODS.iter().map(|&m| sweep_row(m, &above(&runs, &sweep, m))).collect::<Vec<_>>(),
    ));
    md.push('\n');
    md.push_str(&findings(&runs, &sweep));
    md.push('\n');
    Ok(Section { markdown: md, figures: Vec::new() })
}

/// The summary of a run that returned.
fn ok<'a>(r: &&'a Run) -> Option<&'a Summary> {
    r.result.as_ref().ok()
}

/// The findings, from the runs' numbers.
fn findings(runs: &[Run], sweep: &[Run]) -> String {
    let mut s = String::from("Findings of this run:\n\n");
    // Below π/2: no passage.
    let below: Vec<&Run> = runs.iter().filter(|r| r.theta0 < FRAC_PI_2).collect();
    s.push_str(&format!(
        "- Below π/2 the cranks never reach the horizontal: {} of {} runs are right, largest |ΔE| / (m g l) {}, largest period \
         error {}, rank of A {} throughout.\n",
        below.iter().filter(|r| r.right()).count(),
        below.len(),
        max_e2(below.iter().map(|r| r.de)),
        max_e2(below.iter().filter_map(|r| r.period_error())),
        range(below.iter().filter_map(ok).flat_map(|s| [s.min_rank, s.max_rank])),
    ));
    // Above π/2, per method.
    let mut all_above = Vec::new();
    for method in METHODS {
        let above = above(runs, sweep, method);
        let right: Vec<&Run> = above.iter().copied().filter(|r| r.right()).collect();
        let failed: Vec<&Run> = above.iter().copied().filter(|r| r.result.is_err()).collect();
        let wrong: Vec<String> = above
            .iter()
            .filter(|r| r.reached_t_end() && !r.right())
            .map(|r| {
                format!(
                    "θ0 = {} (|ΔE| / (m g l) = {}, |φ| = {}, |φ̇| = {})",
                    r.theta0,
                    e2(r.de),
                    e2(r.phi),
                    e2(r.w)
                )
            })
            .collect();
        let projected = {
            let fractions: Vec<f64> = right
                .iter()
                .filter_map(ok)
                .map(|s| s.projections as f64 / s.steps.max(1) as f64)
                .collect();
            let percent = |x: Option<f64>| x.map(|x| format!("{:.0} %", 100.0 * x));
            match (
                percent(fractions.iter().copied().reduce(f64::min)),
                percent(fractions.iter().copied().reduce(f64::max)),
            ) {
                (Some(a), Some(b)) if a == b => a,
                (Some(a), Some(b)) => format!("{a} … {b}"),
                _ => "—".to_string(),
            }
        };
        s.push_str(&format!(
            "- {} above π/2: {} of {} runs right",
            method.name(),
            right.len(),
            above.len()
        ));
        if !right.is_empty() {
            s.push_str(&format!(
                " (largest |ΔE| / (m g l) {}, largest period error {}, projections after {projected} of the accepted steps)",
                max_e2(right.iter().map(|r| r.de)),
                max_e2(right.iter().filter_map(|r| r.period_error())),
            ));
        }
        let changes = outcome_changes(&above);
        s.push_str(&format!(
            "; {} failed, {} of them with SingularConfiguration; the outcome (right or not) changes {changes} {} between neighbouring \
             amplitudes.",
            failed.len(),
            failed.iter().filter(|r| r.singular()).count(),
            if changes == 1 { "time" } else { "times" },
        ));
        if !failed.is_empty() {
            s.push_str(&format!(
                " Up to their failure the failed runs reach max |φ̇| {}{} and a smallest step of {} s{}.",
                max_e2(failed.iter().map(|r| r.w)),
                if right.is_empty() { String::new() } else { format!(" (the right runs: {})", max_e2(right.iter().map(|r| r.w))) },
                min_e2(failed.iter().map(|r| r.h_min)),
                if right.is_empty() { String::new() } else { format!(" (the right runs: {} s)", min_e2(right.iter().map(|r| r.h_min))) },
            ));
        }
        s.push_str(&format!(" Reached t_end with wrong physics: {}.\n", list(wrong)));
        all_above.extend(above);
    }
    // The rank: what the returned runs saw, what the failures report.
    let failed_ranks = all_above.iter().filter_map(|r| match &r.result {
        Err(SimError::SingularConfiguration { rank, .. }) => Some(*rank),
        _ => None,
    });
    s.push_str(&format!(
        "- Rank of A above π/2: the {} runs that returned saw rank {} at their accepted states and {} rank_change events in all; \
         the SingularConfiguration failures report rank {} at the state where they stop.\n",
        all_above.iter().filter_map(ok).count(),
        range(all_above.iter().filter_map(ok).flat_map(|s| [s.min_rank, s.max_rank])),
        all_above.iter().filter_map(|r| r.rank_changes()).sum::<usize>(),
        range(failed_ranks),
    ));
    // Failures against wrong answers, over every run of the section.
    let all: Vec<&Run> = runs.iter().chain(sweep).collect();
    let failed: Vec<&Run> = all.iter().copied().filter(|r| r.result.is_err()).collect();
    s.push_str(&format!(
        "- Over all {} runs: {} failed, {} of them after |φ̇| had exceeded {} (the coupler turning, which the pendulum's motion \
         never does); {} reached t_end with wrong physics.\n",
        all.len(),
        failed.len(),
        failed.iter().filter(|r| r.w > RIGHT || r.w.is_nan()).count(),
        e2(RIGHT),
        all.iter().filter(|r| r.reached_t_end() && !r.right()).count(),
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// K(0) = π/2, K(sin 45°) = Γ(1/4)² / (4 √π) = 1.854074677301372.
    #[test]
    fn ellip_k_by_agm() {
        assert!((ellip_k(0.0) - FRAC_PI_2).abs() < 1e-15);
        assert!((ellip_k(std::f64::consts::FRAC_1_SQRT_2) - 1.854_074_677_301_372).abs() < 1e-14);
    }

    /// Below π/2 every method reaches t_end with the pendulum's period and energy, and a row has
    /// every column.
    #[test]
    fn below_the_horizontal_every_method_swings_like_the_pendulum() {
        for method in METHODS {
            let r = release(1.0, method);
            assert!(
                r.right(),
                "{}: {:?}, |ΔE| {}, |φ| {}, |φ̇| {}",
                method.name(),
                r.result.as_ref().err().map(|e| e.to_string()),
                r.de,
                r.phi,
                r.w
            );
            let err = r.period_error().expect("two crossings");
            assert!(err < 1e-5, "{}: period error {err:e}", method.name());
            assert_eq!(row(&r).len(), 16);
        }
    }
}
