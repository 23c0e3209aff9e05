//! The runs of `mechgen work-precision` on one model, through `dyn DynModel`: the reference,
//! the timed sweep runs against it, and the sampled long runs; what they measured
//! ([`Measurements`]).

use super::plan::{
    Plan, Reference, Setting, WorkPrecisionArgs, LONG_SAMPLES, REFERENCE_CHECK_TOL, REFERENCE_TOL,
    SWEEP_MAX_STEPS,
};
use mechgen_driver::models::failure_message;
use mechgen_driver::CliError;
use mechgen_runtime::{
    Control, DynModel, InitialOverrides, Method, RunSummary, SimError, SimOptions, Stabilization,
};
use std::io::{IsTerminal, Write as _};
use std::path::PathBuf;
use std::time::Instant;

/// `(q, u)` at time `t` of a model with parameters `params`.
type AnalyticSolution = fn(params: &[f64], t: f64) -> Vec<f64>;

/// A closed-form solution `(q, u)` at `t` of the model called `name` with its parameters, for
/// `--reference analytic`. None of the compiled models has one yet; a model that gets one is
/// added here and used as the reference instead of the DOP853 run.
pub(super) fn analytic_solution(name: &str) -> Option<AnalyticSolution> {
    let _ = name;
    None
}

pub(super) fn no_closed_form(model: &str) -> CliError {
    CliError::usage(format!(
        "model '{model}' has no closed-form solution for --reference analytic (no model has one yet); use --reference dop853"
    ))
}

/// The DOP853 reference to `t_end`: the same problem without stabilization (which does not change
/// the exact solution), at the tightest tolerance that is still above round-off for unit-sized
/// states; and its check at [`REFERENCE_CHECK_TOL`].
fn dop853_reference(
    model: &dyn DynModel,
    mode: usize,
    t_end: f64,
) -> Result<ReferenceRun, CliError> {
    let options = SimOptions {
        mode,
        method: Method::Dop853,
        stabilization: Stabilization::None,
        t0: 0.0,
        t_end,
        rtol: REFERENCE_TOL,
        atol: REFERENCE_TOL,
        ..SimOptions::default()
    };
    let (result, wall_s) = timed(model, &options);
    let summary = result.map_err(|e| {
        CliError::failure(format!(
            "the reference run (dop853, rtol = atol = {REFERENCE_TOL:e}) failed: {}",
            failure_message(model, mode, options.t0, &e)
        ))
    })?;
    let mut reference = ReferenceRun {
        what: format!("dop853 at rtol = atol = {REFERENCE_TOL:e}, without stabilization"),
        t: summary.t,
        x: final_state(&summary),
        steps: summary.steps,
        rhs_evals: summary.rhs_evals,
        wall_s,
        check: None,
    };
    let check = SimOptions { rtol: REFERENCE_CHECK_TOL, atol: REFERENCE_CHECK_TOL, ..options };
    reference.check = Some(measure(model, &check, &reference, 1).map(|c| c.error));
    Ok(reference)
}

/// What one successful sweep run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    pub error: f64,
    pub max_position_residual: f64,
    pub max_velocity_residual: f64,
    pub rhs_evals: usize,
    pub steps: usize,
    pub rejected: usize,
    pub wall_median_s: f64,
}

/// One row of the sweep: the setting and what it measured, or why it failed.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub setting: Setting,
    pub result: Result<Measured, String>,
}

/// One sample of a `--long` run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LongSample {
    pub t: f64,
    /// `|E(t) − E(0)|`; NaN without an `energy` output.
    pub energy_error: f64,
    pub position_residual: f64,
    pub velocity_residual: f64,
}

/// A `--long` run: its samples up to the end or the failure.
#[derive(Clone, Debug, PartialEq)]
pub struct LongTrace {
    pub setting: Setting,
    pub samples: Vec<LongSample>,
    pub failure: Option<String>,
}

/// The reference run.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceRun {
    /// The source, for people: `dop853 at rtol = atol = 1e-13, without stabilization`.
    pub what: String,
    pub t: f64,
    /// `(q, u)` at `t`.
    pub x: Vec<f64>,
    pub steps: usize,
    pub rhs_evals: usize,
    pub wall_s: f64,
    /// The error, as the sweep measures it, of DOP853 at [`REFERENCE_CHECK_TOL`]; or why that
    /// run could not be compared. `None`: an exact reference, nothing to check.
    pub check: Option<Result<f64, String>>,
}

/// Everything measured, independent of the model type.
#[derive(Clone, Debug)]
pub struct Measurements {
    pub model: &'static str,
    pub mode: &'static str,
    /// Constraint rows of the mode (0: no residuals to show).
    pub mode_rows: usize,
    pub backend: &'static str,
    pub stem: String,
    pub dir: PathBuf,
    pub t_end: f64,
    /// `--long`.
    pub t_long: Option<f64>,
    pub reference: ReferenceRun,
    pub rows: Vec<Row>,
    pub has_energy: bool,
    pub long: Vec<LongTrace>,
}

/// The resolved options, ready to run.
pub(super) struct Sweep<'a> {
    pub(super) args: &'a WorkPrecisionArgs,
    pub(super) plan: &'a Plan,
    pub(super) mode: usize,
    pub(super) params: Vec<(usize, f64)>,
    pub(super) backend: &'static str,
    pub(super) stem: String,
    pub(super) dir: PathBuf,
}

/// `[k/N] what` on one line of stderr, rewritten in place, when stderr is a terminal; nothing
/// otherwise (a log file or a test gets no carriage returns). The line is cleared on drop, so an
/// error message starts on a clean line.
struct Progress {
    total: usize,
    done: usize,
    tty: bool,
}

impl Progress {
    fn new(total: usize) -> Self {
        Self { total, done: 0, tty: std::io::stderr().is_terminal() }
    }

    fn next(&mut self, what: &str) {
        self.done += 1;
        if self.tty {
            let mut err = std::io::stderr().lock();
            let _ = write!(err, "\r\x1b[K[{}/{}] {what}", self.done, self.total);
            let _ = err.flush();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if self.tty {
            let mut err = std::io::stderr().lock();
            let _ = write!(err, "\r\x1b[K");
            let _ = err.flush();
        }
    }
}

/// `(q, u)` of a summary's final state.
fn final_state(s: &RunSummary) -> Vec<f64> {
    s.q.iter().chain(s.u.iter()).copied().collect()
}

/// `max_i |x_i − r_i| / max(1, |r_i|)`, NaN if any difference is NaN.
fn relative_error(x: &[f64], reference: &[f64]) -> f64 {
    x.iter().zip(reference).map(|(a, r)| (a - r).abs() / r.abs().max(1.0)).fold(0.0, |m, v| {
        if v > m || v.is_nan() {
            v
        } else {
            m
        }
    })
}

/// The median of `v` (not empty).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// One `simulate` call, timed alone.
fn timed(model: &dyn DynModel, options: &SimOptions) -> (Result<RunSummary, SimError>, f64) {
    let start = Instant::now();
    let mut observer = |_: f64, _: usize, _: &[f64], _: &[f64]| Control::Continue;
    let result = model.simulate(options, InitialOverrides::default(), &mut observer);
    (result, start.elapsed().as_secs_f64())
}

/// The sweep run of `options`, `repeats` times, against the reference.
fn measure(
    model: &dyn DynModel,
    options: &SimOptions,
    reference: &ReferenceRun,
    repeats: usize,
) -> Result<Measured, String> {
    let fail = |e: SimError| failure_message(model, options.mode, options.t0, &e);
    let (first, wall) = timed(model, options);
    let summary = first.map_err(fail)?;
    // The runs are deterministic: the repetitions only measure the time again.
    let mut walls = vec![wall];
    for _ in 1..repeats {
        let (result, wall) = timed(model, options);
        result.map_err(fail)?;
        walls.push(wall);
    }
    // A run that stopped at an event the reference did not see (or saw elsewhere) is not
    // comparable at t_end.
    if (summary.t - reference.t).abs() > 1e-9 * reference.t.abs().max(1.0) {
        let why = summary
            .stop_event
            .and_then(|i| summary.events.get(i))
            .map_or(String::new(), |e| format!(" at a {} of {}", e.kind, e.name));
        return Err(format!(
            "ended at t = {}{why}, the reference at t = {}",
            summary.t, reference.t
        ));
    }
    Ok(Measured {
        error: relative_error(&final_state(&summary), &reference.x),
        max_position_residual: summary.max_constraint_residual.position,
        max_velocity_residual: summary.max_constraint_residual.velocity,
        rhs_evals: summary.rhs_evals,
        steps: summary.steps,
        rejected: summary.rejected,
        wall_median_s: median(walls),
    })
}

/// `max_i |v_i|` of the first `n` entries, NaN-propagating.
fn max_abs(v: &[f64], n: usize) -> f64 {
    v.iter().take(n).map(|x| x.abs()).fold(0.0, |m, x| if x > m || x.is_nan() { x } else { m })
}

/// The `--long` run of `options` (to its `t_end`), sampled about every `t_end / LONG_SAMPLES`
/// among the accepted steps (the states the method really produced, projected ones included,
/// rather than dense output between them), and at the end.
fn long_run(
    model: &dyn DynModel,
    setting: Setting,
    options: &SimOptions,
    energy: Option<usize>,
) -> LongTrace {
    let d = model.dims();
    let mut phi = vec![0.0; d.c.0];
    let mut r = vec![0.0; d.c.0];
    let mut out = vec![0.0; model.info().outputs.len()];
    let mut e0: Option<f64> = None;
    let mut sample = |t: f64, mode: usize, q: &[f64], u: &[f64]| {
        let energy_error = match energy {
            Some(i) => {
                model.outputs(t, q, u, &mut out);
                let e = out[i];
                (e - *e0.get_or_insert(e)).abs()
            }
            None => f64::NAN,
        };
        let np = model.position_residual(mode, t, q, &mut phi);
        let nr = model.velocity_residual(mode, t, q, u, &mut r);
        LongSample {
            t,
            energy_error,
            position_residual: max_abs(&phi, np),
            velocity_residual: max_abs(&r, nr),
        }
    };
    let spacing = (options.t_end - options.t0) / LONG_SAMPLES as f64;
    let mut next = f64::NEG_INFINITY;
    let mut samples = Vec::with_capacity(LONG_SAMPLES + 2);
    // The last step not kept, to close the trace where the run ended. (Every step is evaluated:
    // outputs and residuals cost less than the right-hand side the step took.)
    let mut last: Option<LongSample> = None;
    let mut observer = |t: f64, mode: usize, q: &[f64], u: &[f64]| {
        let p = sample(t, mode, q, u);
        if t >= next {
            samples.push(p);
            next = t + spacing;
            last = None;
        } else {
            last = Some(p);
        }
        Control::Continue
    };
    let result = model.simulate(options, InitialOverrides::default(), &mut observer);
    samples.extend(last);
    let failure = result.err().map(|e| failure_message(model, options.mode, options.t0, &e));
    LongTrace { setting, samples, failure }
}

impl Sweep<'_> {
    /// The reference, the sweep and the long runs on `model`.
    pub(super) fn run(self, mut model: Box<dyn DynModel>) -> Result<Measurements, CliError> {
        let Sweep { args, plan, mode, params, backend, stem, dir } = self;
        for &(i, v) in &params {
            model.set_param(i, v);
        }
        let info = model.info();
        let mut progress = Progress::new(1 + plan.sweep.len() + plan.long.len());

        let reference = match args.reference {
            Reference::Dop853 => {
                progress.next(&format!("reference dop853 tol {REFERENCE_TOL:e}"));
                dop853_reference(&*model, mode, args.t_end)?
            }
            Reference::Analytic => {
                progress.next("reference: the closed-form solution");
                let solution =
                    analytic_solution(info.name).ok_or_else(|| no_closed_form(info.name))?;
                let params: Vec<f64> = (0..info.parameters.len()).map(|i| model.param(i)).collect();
                ReferenceRun {
                    what: "the closed-form solution".into(),
                    t: args.t_end,
                    x: solution(&params, args.t_end),
                    steps: 0,
                    rhs_evals: 0,
                    wall_s: 0.0,
                    check: None,
                }
            }
        };

        let base = SimOptions {
            mode,
            stabilization: args.stabilization,
            t0: 0.0,
            t_end: args.t_end,
            max_steps: SWEEP_MAX_STEPS,
            ..SimOptions::default()
        };
        let mut rows = Vec::with_capacity(plan.sweep.len());
        for s in &plan.sweep {
            progress.next(&format!("{} {}", s.method, s.accuracy_text()));
            rows.push(Row {
                setting: *s,
                result: measure(&*model, &s.options(&base), &reference, args.repeats),
            });
        }

        let energy = info.outputs.iter().position(|&o| o == "energy");
        let mut long = Vec::with_capacity(plan.long.len());
        if let Some(t_long) = args.long {
            // The default step budget: a long run is expected to take many steps.
            let long_base =
                SimOptions { t_end: t_long, max_steps: SimOptions::default().max_steps, ..base };
            for s in &plan.long {
                progress.next(&format!(
                    "long run to t = {t_long}: {} {}",
                    s.method,
                    s.accuracy_text()
                ));
                long.push(long_run(&*model, *s, &s.options(&long_base), energy));
            }
        }
        Ok(Measurements {
            model: info.name,
            mode: info.modes[mode].name,
            mode_rows: info.modes[mode].rows,
            backend,
            stem,
            dir,
            t_end: args.t_end,
            t_long: args.long,
            reference,
            rows,
            has_energy: energy.is_some(),
            long,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_is_relative_or_absolute() {
        // |x| < 1: absolute; |x| > 1: relative.
        assert!((relative_error(&[0.5, 200.0], &[0.5 + 1e-6, 200.0]) - 1e-6).abs() < 1e-15);
        assert!((relative_error(&[0.0, 200.0], &[0.0, 200.02]) - 0.02 / 200.02).abs() < 1e-15);
        assert!(relative_error(&[f64::NAN], &[1.0]).is_nan());
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
