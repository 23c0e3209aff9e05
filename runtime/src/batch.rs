//! Many runs of one compiled model: a batch of [`Case`]s (parameter values and prescribed initial
//! values), run in parallel on a rayon pool, the results in case order whatever the number of
//! threads and their timing ([`run_batch`]).
//!
//! The model is a `dyn DynModel` (a concrete model coerces to it at the call), so that the batch
//! is compiled once, not once per model; each run is dispatched once and then runs on the
//! concrete model, monomorphised ([`DynModel::simulate`]).
//!
//! Each worker thread clones the model once and reuses that copy for every case it takes: the
//! parameters are reset to the model's and then set to the case's, so no case sees another's. A
//! failing case is a result, never the end of the batch: [`CaseOutcome::Failed`] carries its
//! error, and a panic inside a case (a defect, which the runtime should not have) is caught and
//! becomes [`CaseOutcome::Panicked`], the worker's copy of the model replaced.

use crate::dynamic::{DynModel, RunSummary};
use crate::init::InitialOverrides;
use crate::integrate::Control;
use crate::motion::SimError;
use crate::simulate::SimOptions;
use rayon::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;
use std::time::Instant;

/// One run of a batch: what differs from the model's defaults, as `(index, value)` pairs
/// (indices into [`ModelInfo::parameters`], `coordinates` and `velocities`).
///
/// [`ModelInfo::parameters`]: crate::ModelInfo
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Case {
    pub params: Vec<(usize, f64)>,
    /// Prescribed initial coordinates, held fixed by the consistent initialization
    /// ([`InitialOverrides`]).
    pub q: Vec<(usize, f64)>,
    /// Prescribed initial velocities, which the velocity projection must leave in place.
    pub u: Vec<(usize, f64)>,
}

impl Case {
    /// The initial values this case prescribes.
    pub fn overrides(&self) -> InitialOverrides<'_> {
        InitialOverrides { q: &self.q, u: &self.u }
    }
}

/// How the starting mode of every case is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartMode {
    /// [`SimOptions::mode`], for every case.
    Given,
    /// Selected from each case's initial state ([`select_mode_with`]): a case whose initial state
    /// no declared mode fits fails.
    Auto,
}

/// Settings of [`run_batch`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BatchOptions {
    /// The settings of every run (with [`StartMode::Auto`], `mode` is each case's own).
    pub sim: SimOptions,
    pub start: StartMode,
    /// Worker threads; 0: one per core (rayon's default).
    pub jobs: usize,
}

/// How one case ended.
#[derive(Debug)]
pub enum CaseOutcome {
    /// The run returned its summary (which may still say it stopped early or that an invariant
    /// failed: [`RunFigures::stopped_early`], [`RunFigures::invariants`]). `mode` is the mode it
    /// started in.
    ///
    /// [`RunFigures::stopped_early`]: crate::RunFigures
    /// [`RunFigures::invariants`]: crate::RunFigures
    Ran { mode: usize, summary: Box<RunSummary> },
    /// The run failed (initialization, the integrator, a reaction solve, an impact, …).
    Failed(SimError),
    /// The case panicked: its message.
    Panicked(String),
}

/// One case as it ended, handed to the caller's `report`.
pub struct CaseRun<'a> {
    /// The index into the batch's cases.
    pub index: usize,
    pub case: &'a Case,
    pub outcome: CaseOutcome,
    /// Wall time of the case (mode selection, initialization and run), seconds.
    pub wall_s: f64,
}

/// Runs every case of `cases` on `model` (its parameter values are the base of every case) and
/// hands each to `report(model, run)`, on the worker that ran it, with the worker's copy of the
/// model still set to the case's parameters (for its outputs). The results come back in case
/// order.
///
/// `report` is also where a caller counts progress: it is called once per case as it ends.
pub fn run_batch<R, F>(
    model: &dyn DynModel,
    cases: &[Case],
    options: &BatchOptions,
    report: F,
) -> Result<Vec<R>, rayon::ThreadPoolBuildError>
where
    R: Send,
    F: Fn(&dyn DynModel, CaseRun<'_>) -> R + Sync,
{
    let pool = rayon::ThreadPoolBuilder::new().num_threads(options.jobs).build()?;
    let base: Vec<f64> = (0..model.info().parameters.len()).map(|i| model.param(i)).collect();
    // A model need not be `Sync` (the interpreted one has scratch buffers in cells): the workers
    // clone it from behind a lock, once each.
    let prototype = Mutex::new(model.boxed_clone());
    let fresh = || prototype.lock().unwrap_or_else(|e| e.into_inner()).clone();
    Ok(pool.install(|| {
        cases
            .par_iter()
            .enumerate()
            .map_init(fresh, |worker, (index, case)| {
                for (i, &v) in base.iter().enumerate() {
                    worker.set_param(i, v);
                }
                for &(i, v) in &case.params {
                    worker.set_param(i, v);
                }
                let start = Instant::now();
                let outcome = catch_unwind(AssertUnwindSafe(|| run_case(&**worker, case, options)))
                    .unwrap_or_else(|panic| {
                        *worker = fresh();
                        let message = panic
                            .downcast_ref::<&str>()
                            .map(|s| s.to_string())
                            .or_else(|| panic.downcast_ref::<String>().cloned())
                            .unwrap_or_else(|| "a panic without a message".into());
                        CaseOutcome::Panicked(message)
                    });
                let wall_s = start.elapsed().as_secs_f64();
                report(&**worker, CaseRun { index, case, outcome, wall_s })
            })
            .collect()
    }))
}

/// One case on a model already set to its parameters.
pub fn run_case(model: &dyn DynModel, case: &Case, options: &BatchOptions) -> CaseOutcome {
    let mut sim = options.sim;
    if options.start == StartMode::Auto {
        match model.select_mode(sim.t0, &sim.init, case.overrides(), sim.condition_tol, sim.gap_tol)
        {
            Ok(selection) => sim.mode = selection.mode,
            Err(e) => return CaseOutcome::Failed(e),
        }
    }
    let mut observer = |_: f64, _: usize, _: &[f64], _: &[f64]| Control::Continue;
    match model.simulate(&sim, case.overrides(), &mut observer) {
        Ok(summary) => CaseOutcome::Ran { mode: sim.mode, summary: Box::new(summary) },
        Err(e) => CaseOutcome::Failed(e),
    }
}
