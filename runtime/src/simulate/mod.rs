//! The motion from consistent initial values to `t_end` ([`simulate`]): the orchestration of the
//! stages below. `ẋ = (q̇, u̇)` with `u̇` from the reaction formula ([`crate::motion`]) is
//! integrated by the method of [`SimOptions::method`] (RK4, Dormand–Prince 5(4) or 8(5,3),
//! Radau IIA; [`crate::integrate`]), with the constraint drift tracked after every accepted
//! step; the unilateral conditions, gaps and user events are monitored on the dense output, and
//! a failing condition switches to the mode without its contact, a closing gap to the mode after
//! the impact ([`crate::contact`]; docs/design/variable-structure.md).
//!
//! A run is a sequence of *segments*, one per mode visited, each with a fresh integrator:
//!
//! - `options`, `summary`: the settings ([`SimOptions`]) and the results ([`Summary`],
//!   [`RunFigures`], the [`Event`]s, why a run stopped early);
//! - `run`: the loop over segments: the start of a segment (consistency, conditions already
//!   failing, arming the gaps), its end (switch, stop, `t_end`) and the summary;
//! - `integration`: one segment with the run's integrator, and the observer of its steps (the
//!   projection, then the monitor);
//! - `monitor`: what happens at every accepted step (drift and consistency, event functions,
//!   locating a crossing, the observer's times), with `gap_watch` (which gaps may close) and
//!   `event_functions` (all event functions in one slice);
//! - `reaction_report`: the reaction at one state as plain matrices ([`evaluate_reaction`]).

mod drift;
mod event_functions;
mod gap_watch;
mod growth;
mod integration;
mod monitor;
mod options;
mod reaction_report;
mod run;
mod summary;

pub use options::SimOptions;
pub use reaction_report::{evaluate_reaction, evaluate_reaction_with, ReactionReport};
pub use summary::{
    ConstraintResidual, EarlyStop, Event, EventKind, RunFigures, StopReason, Summary,
};

use crate::init::{consistent_initial_values_with, InitialOverrides};
use crate::integrate::{Control, Method};
use crate::model::{Model, ModelAllocator, ModelInfo};
use crate::motion::SimError;
use monitor::Observer;
use nalgebra::{DefaultAllocator, OVector};
use run::{Run, SegmentEnd};
use std::time::Instant;

/// Simulates from consistent initial values in `options.mode` at `t0` to `t_end`, switching modes
/// when unilateral conditions fail (docs/design/variable-structure.md).
///
/// `observer(t, mode, q, u)` is called at the start of every segment (at `t0`, and at every
/// switch, in the new mode), then after every accepted step, or with [`SimOptions::sample`] at
/// `t0 + k·sample` (dense output) and `t_end`. A step that contains an event which ends the segment
/// (a release, a re-contact, a stopping user event) is reported at the event time instead of its
/// end, so the event time is reported once before the switch (old mode) and once after (new mode).
/// The observer may stop the run.
///
/// After every accepted step the event functions are evaluated: the mode's unilateral conditions
/// (from the minimum-norm physical reactions; where `H` is rank-deficient only those that do not
/// change along `null(H)` are watched, the others are listed in
/// [`RunFigures::unchecked_conditions`] and no release is based on them), the gaps of the contacts
/// that are not active in the mode (once armed, see [`SimOptions::gap_tol`]) and the user events.
/// The earliest crossing is located on the dense output
/// ([`EventLocator`](crate::events::EventLocator)); a release continues, with a fresh integrator,
/// from the interpolated state at the crossing in the target mode of
/// [`ModeInfo::releases`](crate::ModeInfo) (or stops, with `switch = false`); a re-contact stops.
pub fn simulate<M, O>(model: &M, options: &SimOptions, observer: O) -> Result<Summary<M>, SimError>
where
    M: Model,
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
{
    simulate_with(model, options, InitialOverrides::default(), observer)
}

/// A run that failed: why, and, if it had started (past its consistent initial values), its
/// summary up to the failure: the figures so far, the events, the state it failed at as the final
/// state, and [`StopReason::Failed`] as the reason it stopped early.
#[derive(Clone, Debug)]
pub struct RunFailure<S> {
    pub error: SimError,
    /// Boxed: a summary is large, and a failure the rare case.
    pub partial: Option<Box<S>>,
}

/// [`simulate_with`], with the summary of a run that failed after it started
/// ([`RunFailure::partial`]): for a front end that reports every run (`mechgen run --json`).
// One failure per run, off the hot path: its error is not worth a box of its own.
#[allow(clippy::result_large_err)]
pub fn simulate_reporting<M, O>(
    model: &M,
    options: &SimOptions,
    overrides: InitialOverrides<'_>,
    mut observer: O,
) -> Result<Summary<M>, RunFailure<Summary<M>>>
where
    M: Model,
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
{
    simulate_observed(model, options, overrides, &mut observer)
}

/// [`simulate`] from the model's initial values with `overrides` in place of some of them (a
/// case of a sweep, [`crate::batch`]).
pub fn simulate_with<M, O>(
    model: &M,
    options: &SimOptions,
    overrides: InitialOverrides<'_>,
    mut observer: O,
) -> Result<Summary<M>, SimError>
where
    M: Model,
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
{
    simulate_observed(model, options, overrides, &mut observer).map_err(|f| f.error)
}

/// [`simulate_with`] with the observer as a trait object ([`Observer`]): what follows is
/// instantiated once per model type, whatever closure the caller passes.
// One failure per run, off the hot path: its error is not worth a box of its own.
#[allow(clippy::result_large_err)]
fn simulate_observed<M: Model>(
    model: &M,
    options: &SimOptions,
    overrides: InitialOverrides<'_>,
    observer: &mut Observer<'_, M>,
) -> Result<Summary<M>, RunFailure<Summary<M>>>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let start = Instant::now();
    let not_started = |error: SimError| RunFailure { error, partial: None };
    let mode_name = check_input(model.info(), options).map_err(not_started)?;
    let init =
        consistent_initial_values_with(model, options.mode, options.t0, &options.init, overrides)
            .map_err(|e| not_started(e.into()))?;
    let mut run = Run::new(model, options, &init);
    // One segment per mode visited, until one ends the run.
    loop {
        match run.segment(observer) {
            Ok(SegmentEnd::Switch) => {}
            Ok(SegmentEnd::Done) => return Ok(run.into_summary(mode_name, init, start)),
            Err(error) => {
                let partial = run.into_failed_summary(mode_name, init, start, &error);
                return Err(RunFailure { error, partial: Some(Box::new(partial)) });
            }
        }
    }
}

/// The name of the starting mode, after checking the mode index, the sample interval and the span.
fn check_input(info: &ModelInfo, options: &SimOptions) -> Result<&'static str, SimError> {
    let mode = options.mode;
    let mode_name = info.modes.get(mode).map(|m| m.name).ok_or_else(|| {
        SimError::InvalidInput(format!(
            "mode index {mode} out of range ({} modes)",
            info.modes.len()
        ))
    })?;
    if let Some(s) = options.sample {
        if !(s > 0.0 && s.is_finite()) {
            return Err(SimError::InvalidInput(format!(
                "sample interval must be positive, got {s}"
            )));
        }
    }
    if options.method == Method::Rk4 && !options.dt.is_some_and(|h| h > 0.0 && h.is_finite()) {
        return Err(SimError::InvalidInput(
            "rk4 takes fixed steps: give a positive step size dt".into(),
        ));
    }
    let (t0, t_end) = (options.t0, options.t_end);
    if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
        return Err(SimError::InvalidInput(format!("need finite t0 <= t_end, got {t0}, {t_end}")));
    }
    Ok(mode_name)
}
