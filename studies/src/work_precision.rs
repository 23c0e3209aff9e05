//! `mechgen work-precision MODEL [options]`: error against cost (docs/design/integrators.md, "Work-precision") for several integrators
//! on one model.
//!
//! Every method runs at every tolerance (the adaptive ones, `rtol = atol = tol`) or step size
//! (RK4) from the consistent initial state to `t_end`. Its final state `x = (q, u)` is compared
//! with a reference solution's, `error = max_i |x_i − x_ref,i| / max(1, |x_ref,i|)`: relative for
//! components larger than 1, absolute for the others, so that neither a coordinate near zero nor
//! a large one dominates. The reference is DOP853 at `rtol = atol = 1e-13` without stabilization
//! (every stabilization leaves the exact solution as it is: it starts on the constraint manifold);
//! `--reference analytic` is kept for models with a closed form (none has one yet). A second
//! DOP853 run at `1e-12` checks the reference: their difference, printed, is about the error of
//! the looser run, so the reference's own error is likely smaller, and errors of the sweep near it
//! are not resolved.
//!
//! The cost is the median wall time of `--repeats` calls of `simulate` (nothing else is inside the
//! timed span: the model is set up once, the observer does nothing) and the right-hand side
//! evaluations. A run that fails (too many steps, step-size underflow on a stiff case, …) is kept
//! as a row with its message; only a failing reference stops the command.
//!
//! With `--long T`, every method also runs once to `T` at its middle tolerance (step size), and
//! the energy error `|E(t) − E(0)|` (for a model with an output `energy`) and the constraint
//! residuals are sampled against time: how the errors grow, which the sweep's single end time
//! does not show.
//!
//! Everything is computed first and rendered in memory; then every file is written under a
//! temporary name and renamed (`plot::write_atomic`), so a failure leaves no half-written file.

use crate::report::plot::{
    render_panels_png, render_panels_svg, render_png, render_svg, write_atomic, Figure, Series,
};
use mechgen_cli::args::Backend;
use mechgen_cli::output::csv_number;
use mechgen_cli::run::{failure_message, resolve_mode, resolve_params, visit_resolved};
use mechgen_cli::CliError;
use mechgen_runtime::nalgebra::{DefaultAllocator, OVector, U1};
use mechgen_runtime::{
    simulate, Control, Method, Model, ModelAllocator, ModelVisitor, SimError, SimOptions,
    Stabilization, Summary,
};
use std::fmt::Write as _;
use std::io::{IsTerminal, Write as _};
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use mechgen_cli::study_args::{Reference, WorkPrecisionArgs, DEFAULT_REPEATS, DEFAULT_T_END};

/// Tolerance (`rtol = atol`) of the DOP853 reference run.
pub const REFERENCE_TOL: f64 = 1e-13;
/// Tolerance of the second DOP853 run that checks the reference: how far it lies from the
/// reference estimates the error of the reference itself (an upper estimate: the reference is the
/// tighter run), below which the errors of the sweep are not resolved.
pub const REFERENCE_CHECK_TOL: f64 = 1e-12;
/// `--tols` default: 1e-3 … 1e-10 by decades.
pub const DEFAULT_TOLS: [f64; 8] = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10];
/// `--steps` default, as fractions of `t_end`: 100 to 100 000 RK4 steps.
pub const DEFAULT_STEP_FRACTIONS: [f64; 4] = [1e-2, 1e-3, 1e-4, 1e-5];
/// Attempted steps allowed per sweep run: far more than any tolerance of the list needs on a
/// non-stiff model, and a stiff case that an explicit method cannot do fails in seconds rather
/// than after `SimOptions`' ten million.
pub const SWEEP_MAX_STEPS: usize = 1_000_000;
/// Samples of a `--long` trace (at least this spacing between them, plus the end).
pub const LONG_SAMPLES: usize = 1000;

/// What sets the accuracy of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Accuracy {
    /// `rtol = atol = tol` of an adaptive method.
    Tol(f64),
    /// The fixed step of RK4.
    Step(f64),
}

/// One run of the sweep: a method at a tolerance or step size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    pub method: Method,
    pub accuracy: Accuracy,
}

impl Setting {
    /// `base` with this method and accuracy.
    fn options(&self, base: &SimOptions) -> SimOptions {
        match self.accuracy {
            Accuracy::Tol(tol) => {
                SimOptions { method: self.method, rtol: tol, atol: tol, dt: None, ..*base }
            }
            Accuracy::Step(h) => SimOptions { method: self.method, dt: Some(h), ..*base },
        }
    }

    fn tol(&self) -> Option<f64> {
        match self.accuracy {
            Accuracy::Tol(t) => Some(t),
            Accuracy::Step(_) => None,
        }
    }

    fn h(&self) -> Option<f64> {
        match self.accuracy {
            Accuracy::Step(h) => Some(h),
            Accuracy::Tol(_) => None,
        }
    }

    /// `tol 1e-6` or `h 0.01`.
    fn accuracy_text(&self) -> String {
        match self.accuracy {
            Accuracy::Tol(t) => format!("tol {t:e}"),
            Accuracy::Step(h) => format!("h {h}"),
        }
    }
}

/// The runs to do: the sweep, and with `--long` one setting per method.
#[derive(Clone, Debug, PartialEq)]
struct Plan {
    sweep: Vec<Setting>,
    long: Vec<Setting>,
}

/// The methods, tolerances and step sizes of `args`, checked against each other.
fn plan(args: &WorkPrecisionArgs) -> Result<Plan, CliError> {
    let methods = match &args.methods {
        Some(m) => m.clone(),
        None => {
            let mut m = vec![Method::Dopri5, Method::Dop853, Method::Radau5];
            if args.steps.is_some() {
                m.push(Method::Rk4);
            }
            m
        }
    };
    let fixed = methods.iter().any(|m| !m.adaptive());
    let adaptive = methods.iter().any(|m| m.adaptive());
    if args.steps.is_some() && !fixed {
        return Err(CliError::usage("--steps gives the step sizes of rk4, which is not among --methods; add it (e.g. --methods dopri5,rk4)"));
    }
    if args.tols.is_some() && !adaptive {
        return Err(CliError::usage(
            "--tols gives the tolerances of the adaptive methods, and --methods has none; add one (dopri5, dop853, radau5)",
        ));
    }
    let tols = args.tols.clone().unwrap_or_else(|| DEFAULT_TOLS.to_vec());
    let steps = args
        .steps
        .clone()
        .unwrap_or_else(|| DEFAULT_STEP_FRACTIONS.iter().map(|f| f * args.t_end).collect());
    let settings = |m: Method| -> Vec<Setting> {
        if m.adaptive() {
            tols.iter().map(|&t| Setting { method: m, accuracy: Accuracy::Tol(t) }).collect()
        } else {
            steps.iter().map(|&h| Setting { method: m, accuracy: Accuracy::Step(h) }).collect()
        }
    };
    let sweep: Vec<Setting> = methods.iter().flat_map(|&m| settings(m)).collect();
    let long = match args.long {
        Some(_) => methods
            .iter()
            .filter_map(|&m| {
                let s = settings(m);
                s.get(s.len() / 2).copied()
            })
            .collect(),
        None => Vec::new(),
    };
    Ok(Plan { sweep, long })
}

/// `(q, u)` at time `t` of a model with parameters `params`.
type AnalyticSolution = fn(params: &[f64], t: f64) -> Vec<f64>;

/// A closed-form solution `(q, u)` at `t` of the model called `name` with its parameters, for
/// `--reference analytic`. None of the compiled models has one yet; a model that gets one is
/// added here and used as the reference instead of the DOP853 run.
fn analytic_solution(name: &str) -> Option<AnalyticSolution> {
    let _ = name;
    None
}

fn no_closed_form(model: &str) -> CliError {
    CliError::usage(format!(
        "model '{model}' has no closed-form solution for --reference analytic (no model has one yet); use --reference dop853"
    ))
}

/// The DOP853 reference to `t_end`: the same problem without stabilization (which does not change
/// the exact solution), at the tightest tolerance that is still above round-off for unit-sized
/// states; and its check at [`REFERENCE_CHECK_TOL`].
fn dop853_reference<M: Model>(model: &M, mode: usize, t_end: f64) -> Result<ReferenceRun, CliError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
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
struct ReferenceRun {
    /// The source, for people: `dop853 at rtol = atol = 1e-13, without stabilization`.
    what: String,
    t: f64,
    /// `(q, u)` at `t`.
    x: Vec<f64>,
    steps: usize,
    rhs_evals: usize,
    wall_s: f64,
    /// The error, as the sweep measures it, of DOP853 at [`REFERENCE_CHECK_TOL`]; or why that
    /// run could not be compared. `None`: an exact reference, nothing to check.
    check: Option<Result<f64, String>>,
}

/// Everything measured, independent of the model type.
#[derive(Clone, Debug)]
struct Measurements {
    model: &'static str,
    mode: &'static str,
    /// Constraint rows of the mode (0: no residuals to show).
    mode_rows: usize,
    backend: &'static str,
    stem: String,
    dir: PathBuf,
    t_end: f64,
    /// `--long`.
    t_long: Option<f64>,
    reference: ReferenceRun,
    rows: Vec<Row>,
    has_energy: bool,
    long: Vec<LongTrace>,
}

/// Runs the command; returns what it prints on stdout (the table and the files written).
pub fn work_precision(args: &WorkPrecisionArgs) -> Result<String, CliError> {
    let plan = plan(args)?;
    let m = visit_resolved(&args.model, Backend::Generated, |info, backend| {
        let mode = resolve_mode(info, args.mode.as_deref())?.ok_or_else(|| {
            CliError::usage(
                "work-precision compares runs in one mode: name it with --mode (auto is for run)",
            )
        })?;
        let params = resolve_params(info, &args.sets)?;
        if args.reference == Reference::Analytic && analytic_solution(info.name).is_none() {
            return Err(no_closed_form(info.name));
        }
        let stem = match args.mode {
            Some(_) => format!("{}-{}", info.name, info.modes[mode].name),
            None => info.name.to_string(),
        };
        let dir = args.out.clone().unwrap_or_else(|| Path::new("out/work-precision").join(&stem));
        // Before the runs, so that an unusable directory does not cost a sweep.
        std::fs::create_dir_all(&dir)
            .map_err(|e| CliError::usage(format!("cannot create '{}': {e}", dir.display())))?;
        Ok(Sweep { args, plan: &plan, mode, params, backend, stem, dir })
    })??;
    let written = write_outputs(&m)?;
    Ok(table(args, &m, &written))
}

/// The resolved options; visits the concrete model type.
struct Sweep<'a> {
    args: &'a WorkPrecisionArgs,
    plan: &'a Plan,
    mode: usize,
    params: Vec<(usize, f64)>,
    backend: &'static str,
    stem: String,
    dir: PathBuf,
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
fn final_state<M: Model>(s: &Summary<M>) -> Vec<f64>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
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
fn timed<M: Model>(model: &M, options: &SimOptions) -> (Result<Summary<M>, SimError>, f64)
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let start = Instant::now();
    let result = simulate(model, options, |_, _, _, _| Control::Continue);
    (result, start.elapsed().as_secs_f64())
}

/// The sweep run of `options`, `repeats` times, against the reference.
fn measure<M: Model>(
    model: &M,
    options: &SimOptions,
    reference: &ReferenceRun,
    repeats: usize,
) -> Result<Measured, String>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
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
fn max_abs<C: mechgen_runtime::nalgebra::Dim>(v: &OVector<f64, C>, n: usize) -> f64
where
    DefaultAllocator: mechgen_runtime::nalgebra::allocator::Allocator<C>,
{
    v.iter().take(n).map(|x| x.abs()).fold(0.0, |m, x| if x > m || x.is_nan() { x } else { m })
}

/// The `--long` run of `options` (to its `t_end`), sampled about every `t_end / LONG_SAMPLES`
/// among the accepted steps (the states the method really produced, projected ones included,
/// rather than dense output between them), and at the end.
fn long_run<M: Model>(
    model: &M,
    setting: Setting,
    options: &SimOptions,
    energy: Option<usize>,
) -> LongTrace
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let d = model.dims();
    let mut phi = OVector::<f64, M::C>::zeros_generic(d.c, U1);
    let mut r = OVector::<f64, M::C>::zeros_generic(d.c, U1);
    let mut out = vec![0.0; model.info().outputs.len()];
    let mut e0: Option<f64> = None;
    let mut sample = |t: f64, mode: usize, q: &OVector<f64, M::Q>, u: &OVector<f64, M::U>| {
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
    let result = simulate(model, options, |t, mode, q, u| {
        let p = sample(t, mode, q, u);
        if t >= next {
            samples.push(p);
            next = t + spacing;
            last = None;
        } else {
            last = Some(p);
        }
        Control::Continue
    });
    samples.extend(last);
    let failure = result.err().map(|e| failure_message(model, options.mode, options.t0, &e));
    LongTrace { setting, samples, failure }
}

impl ModelVisitor for Sweep<'_> {
    type Output = Result<Measurements, CliError>;

    fn visit<M: Model>(self, mut model: M) -> Self::Output
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let Sweep { args, plan, mode, params, backend, stem, dir } = self;
        for &(i, v) in &params {
            model.set_param(i, v);
        }
        let info = model.info();
        let mut progress = Progress::new(1 + plan.sweep.len() + plan.long.len());

        let reference = match args.reference {
            Reference::Dop853 => {
                progress.next(&format!("reference dop853 tol {REFERENCE_TOL:e}"));
                dop853_reference(&model, mode, args.t_end)?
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
                result: measure(&model, &s.options(&base), &reference, args.repeats),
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
                long.push(long_run(&model, *s, &s.options(&long_base), energy));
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
fn write_outputs(m: &Measurements) -> Result<Vec<PathBuf>, CliError> {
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
            mechgen_cli::files::cli_error(&format!("writing '{}'", path.display()), &e)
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
fn table(args: &WorkPrecisionArgs, m: &Measurements, written: &[PathBuf]) -> String {
    let mut s = String::new();
    let stab = mechgen_cli::output::stabilization_text(&args.stabilization);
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
    fn error_is_relative_or_absolute() {
        // |x| < 1: absolute; |x| > 1: relative.
        assert!((relative_error(&[0.5, 200.0], &[0.5 + 1e-6, 200.0]) - 1e-6).abs() < 1e-15);
        assert!((relative_error(&[0.0, 200.0], &[0.0, 200.02]) - 0.02 / 200.02).abs() < 1e-15);
        assert!(relative_error(&[f64::NAN], &[1.0]).is_nan());
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
    }

    #[test]
    fn plan_defaults_and_conflicts() {
        let mut a = WorkPrecisionArgs::new("pendulum");
        let p = plan(&a).unwrap();
        assert_eq!(p.sweep.len(), 3 * DEFAULT_TOLS.len());
        assert!(p.long.is_empty());
        a.steps = Some(vec![0.01, 0.001]);
        a.long = Some(100.0);
        let p = plan(&a).unwrap();
        assert_eq!(p.sweep.len(), 3 * DEFAULT_TOLS.len() + 2);
        assert_eq!(p.long.len(), 4);
        assert_eq!(p.long[0], Setting { method: Method::Dopri5, accuracy: Accuracy::Tol(1e-7) });
        assert_eq!(p.long[3], Setting { method: Method::Rk4, accuracy: Accuracy::Step(0.001) });
        // rk4 alone: the default steps, scaled to t_end.
        let mut b = WorkPrecisionArgs::new("pendulum");
        b.methods = Some(vec![Method::Rk4]);
        b.t_end = 2.0;
        let hs: Vec<f64> = plan(&b).unwrap().sweep.iter().filter_map(|s| s.h()).collect();
        assert_eq!(hs, [2e-2, 2e-3, 2e-4, 2e-5]);
        b.tols = Some(vec![1e-3]);
        assert_eq!(plan(&b).unwrap_err().code, 2);
        let mut c = WorkPrecisionArgs::new("pendulum");
        c.methods = Some(vec![Method::Dopri5]);
        c.steps = Some(vec![0.1]);
        assert_eq!(plan(&c).unwrap_err().code, 2);
    }

    #[test]
    fn csv_text_cells_are_quoted() {
        assert_eq!(text_cell("plain"), "plain");
        assert_eq!(text_cell("a, b"), "\"a, b\"");
        assert_eq!(text_cell("say \"x\"\nnext"), "\"say \"\"x\"\" next\"");
    }
}
