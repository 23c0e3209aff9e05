//! The motion: consistent initial values, then `ẋ = (q̇, u̇)` with `u̇` from the reaction formula,
//! integrated by Dormand–Prince 5(4), with constraint drift tracked after every accepted step; the
//! unilateral conditions, gaps and user events are monitored on the dense output and a failing
//! condition switches to the mode without its contact (docs/design/variable-structure.md#releases), see [`simulate`].
//!
//! A run is a sequence of *segments*, one per mode visited, each with a fresh integrator. This
//! module holds the settings and results and the loop over segments (`Run`): the start of a
//! segment (consistency, conditions already failing, arming the gaps) and its end (switch, stop,
//! `t_end`). What happens at every accepted step of a segment (drift and consistency, event
//! functions, locating a crossing, the observer) is in `monitor`. The pieces they use: the state
//! `x = (q, u)` and the errors (`state`), the right-hand side (`rhs`), the event functions
//! (`event_functions`).

mod event_functions;
mod monitor;
mod reaction_report;

use crate::defaults;
use crate::events::LocateOptions;
use crate::contact::closure::{self, Closure, GapState, Impact};
use crate::contact::release::{self, release_of};
use crate::contact::{ContactSettings, ForceOptions};
use crate::init::{
    consistent_initial_values_with, InitOptions, InitReport, InitialOverrides, InitialValues,
};
use crate::integrate::{
    Control, Dop853, Dopri5, IntegrateError, IntegrationStats, Integrator, IntegratorOptions,
    Method, Radau5, Rk4, Step, StepObserver,
};
use crate::invariants::InvariantReport;
use crate::model::{Model, ModelAllocator, ModelInfo};
use crate::motion::{
    join_state, split_state, ModeRhs, SimError, StateReport, CONSISTENCY_DRIFT_FACTOR,
};
use crate::projection::{ManifoldProjection, ProjectionOptions, ProjectionStats};
use crate::reaction::{ReactionError, ReactionOptions, ReactionStats};
use crate::stabilization::{Stabilization, AUTO_PROJECTION_TOL};
use monitor::{Monitor, Pending, StepsOutcome};
use nalgebra::{DefaultAllocator, OVector, U1};
use std::cell::RefCell;
use std::cmp::Ordering;
use std::fmt;
use std::time::Instant;

// These lived here before the split into modules; re-exported so that `mechgen_runtime::simulate::…`
// paths keep working.
pub use reaction_report::{evaluate_reaction, evaluate_reaction_with, ReactionReport};

/// Settings of [`simulate`]. The defaults are those of [`crate::defaults`] (the integrator's step
/// size control too: a segment's [`IntegratorOptions`] are the defaults with `rtol`, `atol`, `dt`
/// and the steps left).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// Index into [`ModelInfo::modes`](crate::ModelInfo).
    pub mode: usize,
    /// The integrator. [`Method::Rk4`] takes fixed steps of `dt`, which it then requires.
    pub method: Method,
    /// How drift off the constraint manifold is controlled (it is reported in every case).
    /// Default [`Stabilization::Auto`], as on the command line.
    pub stabilization: Stabilization,
    pub t0: f64,
    pub t_end: f64,
    /// Default [`defaults::RTOL`].
    pub rtol: f64,
    /// Default [`defaults::ATOL`].
    pub atol: f64,
    /// Initial step (the fixed step of RK4); `None`: the method's heuristic.
    pub dt: Option<f64>,
    /// Attempted steps allowed. Default [`defaults::MAX_STEPS`].
    pub max_steps: usize,
    /// Observer at `t0`, `t0 + k·sample` (dense output) and `t_end`; `None`: at `t0` and every
    /// accepted step.
    pub sample: Option<f64>,
    pub reaction: ReactionOptions,
    pub init: InitOptions,
    /// On a failing unilateral condition: `true` continues in the mode without that contact
    /// (`ModeInfo::releases`), `false` stops there (the release is still recorded).
    pub switch: bool,
    /// Rank decision of `H x = A'λ`.
    pub forces: ForceOptions,
    /// Root finding of events on the dense output.
    pub locate: LocateOptions,
    /// At the start of a segment a condition `g < −condition_tol · (1 + max_j |x_j|)` (beyond
    /// round-off) releases at once; values between that and 0 count as 0 (holding, at the limit).
    /// Default [`defaults::CONDITION_TOL`].
    pub condition_tol: f64,
    /// A gap of a contact that is not active in the mode is monitored for re-contact only after it
    /// has exceeded `gap_tol` since the mode began (so a contact just released does not trigger at
    /// gap = 0). Default [`defaults::GAP_TOL`] (units of the gap function).
    pub gap_tol: f64,
    /// A closure approaching slower than this (units of the gap per time) is captured: treated
    /// as plastic, with every contact at zero gap held (docs/design/variable-structure.md#zeno).
    /// A contact's own `capture_velocity` takes precedence. `None`: 0, so that only a rebound too
    /// small to resolve is captured.
    pub capture_velocity: Option<f64>,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            mode: 0,
            method: Method::Dopri5,
            stabilization: Stabilization::Auto,
            t0: defaults::T0,
            t_end: defaults::T_END,
            rtol: defaults::RTOL,
            atol: defaults::ATOL,
            dt: None,
            max_steps: defaults::MAX_STEPS,
            sample: None,
            reaction: ReactionOptions::default(),
            init: InitOptions::default(),
            switch: true,
            forces: ForceOptions::default(),
            locate: LocateOptions::default(),
            condition_tol: defaults::CONDITION_TOL,
            gap_tol: defaults::GAP_TOL,
            capture_velocity: None,
        }
    }
}

impl SimOptions {
    /// What the contact stages (a release, an impact) read of these settings.
    pub(crate) fn contact_settings(&self) -> ContactSettings {
        ContactSettings {
            reaction: self.reaction,
            forces: self.forces,
            rtol: self.rtol,
            condition_tol: self.condition_tol,
            capture_velocity: self.capture_velocity,
            span: self.t_end - self.t0,
        }
    }
}

/// Largest constraint violations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ConstraintResidual {
    /// `max |φ_i(t,q)|`.
    pub position: f64,
    /// `max |r_i(t,q,u)|` (velocity form of every constraint of the mode).
    pub velocity: f64,
}

/// The end of a run: its figures ([`RunFigures`], which a `Summary` dereferences to:
/// `summary.steps`) and its initial and final states.
#[derive(Clone, Debug)]
pub struct Summary<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub figures: RunFigures,
    /// The final state, at `figures.t`.
    pub q: OVector<f64, M::Q>,
    pub u: OVector<f64, M::U>,
    /// The consistent initial state, at `t0`, and how it was obtained (also in `figures.init`).
    pub init: InitialValues<M>,
}

impl<M: Model> std::ops::Deref for Summary<M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    type Target = RunFigures;
    fn deref(&self) -> &RunFigures {
        &self.figures
    }
}

/// Figures of a run that do not depend on the model's sizes: what a front end reports (the
/// command line's run report embeds them).
#[derive(Clone, Debug)]
pub struct RunFigures {
    /// The mode the run started in.
    pub mode: &'static str,
    /// The mode at the end of the run (after the releases), index and name.
    pub final_mode: usize,
    pub final_mode_name: &'static str,
    /// Releases, re-contacts and user events, in time order.
    pub events: Vec<Event>,
    /// Index into `events` of the event that ended the run (re-contact, a stopping user event, a
    /// release with `switch = false`).
    pub stop_event: Option<usize>,
    /// The declared reactions were indeterminate (`rank H` below the number of unknown
    /// components) at some checked state: the reported `x` is the minimum-norm one of a family
    /// (the seed's S1, the redundant parallelogram's cranks, a zero `z` column of a planar model).
    pub indeterminate: bool,
    /// The reactions whose unilateral condition could not be checked at some checked state: it
    /// changes along the undetermined part of the reactions ([`ForceSolver::checkable`]), so no
    /// release was ever based on it there. Model order.
    ///
    /// [`ForceSolver::checkable`]: crate::ForceSolver::checkable
    pub unchecked_conditions: Vec<&'static str>,
    /// Largest `|H x − y| / |y|` at the checked states: how well the declared reactions together
    /// produce the constraint force `y` they stand for (the covered part of `A'λ`; 0 without
    /// declared reactions).
    pub max_reaction_residual: f64,
    /// Per contact that had a reaction active: the largest fit of its own reactions to its own
    /// constraint force ([`ContactForces::residual`]); a run fails above
    /// [`ForceOptions::fit_tol_rel`]. Model order.
    ///
    /// [`ContactForces::residual`]: crate::ContactForces::residual
    /// [`ForceOptions::fit_tol_rel`]: crate::ForceOptions
    pub reaction_residuals: Vec<(&'static str, f64)>,
    /// Integration segments (one per mode visited).
    pub segments: usize,
    pub method: Method,
    pub stabilization: Stabilization,
    /// Steps, rejections and evaluations summed over the segments (`rhs_evals` includes the
    /// evaluations for finite-difference Jacobians and after projections).
    pub steps: usize,
    pub rejected: usize,
    pub rhs_evals: usize,
    /// Jacobians and LU decompositions of an implicit method.
    pub jacobians: usize,
    pub decompositions: usize,
    /// Accepted steps after which the state was projected, and the largest number of Gauss–Newton
    /// iterations one projection took (position, velocity).
    pub projections: usize,
    pub max_projection_iterations: (usize, usize),
    /// Wall time of the whole call (initialization included), seconds.
    pub wall_s: f64,
    /// Where the run ended: `t_end`, or the time of an early stop.
    pub t: f64,
    /// Whether the observer stopped the run before `t_end`.
    pub stopped: bool,
    /// Where and why the run ended before `t_end`; `None` when it reached `t_end`. A stop that
    /// was not asked for ([`StopReason::requested`]) means the answer is incomplete.
    pub stopped_early: Option<EarlyStop>,
    /// The declared invariants: initial value, largest deviation, whether it held
    /// ([`ModelInfo::invariants`](crate::ModelInfo)).
    pub invariants: Vec<InvariantReport>,
    /// Times an armed gap touched 0 without approaching beyond the run's noise (not closures;
    /// see `GapWatch` in `simulate/monitor.rs`).
    pub gap_grazes: usize,
    /// Maxima over the initial state and every accepted step (of all segments, each in its mode):
    /// the drift off the constraint manifold.
    pub max_constraint_residual: ConstraintResidual,
    /// The residuals at the final state.
    pub final_constraint_residual: ConstraintResidual,
    /// Largest `|G λ − c|` at the initial and the accepted states.
    pub max_consistency_residual: f64,
    /// Largest backward error of the reaction solve at the initial and the accepted states.
    pub max_consistency_residual_rel: f64,
    /// Largest `|Ĝ μ − ĉ| / |ĉ|` there: the constraint accelerations' error relative to
    /// themselves ([`ReactionStats::residual_rhs_rel`]).
    pub max_consistency_residual_rhs_rel: f64,
    /// Right-hand-side evaluations whose reaction solve kept a pivot of `G` below
    /// `ReactionOptions::rank_tol_rel` (nearly dependent, not redundant, constraints: dropping the
    /// pivot would have left `G λ = c` inconsistent). Nonzero means the motion came close to a
    /// singular configuration, where `λ` is amplified by the condition number of `G`.
    pub near_singular_solves: usize,
    /// Smallest and largest rank of `A` seen (equal to the row count for a full-rank mode).
    pub min_rank: usize,
    pub max_rank: usize,
    /// How the initial values were made consistent.
    pub init: InitReport,
}

/// What happened at an [`Event`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventKind {
    /// A unilateral condition stopped holding: the contact's constraints were removed.
    Release,
    /// The gap of a contact that is open returned to 0, and the run stopped there (without
    /// switching, `switch = false`); with switching a closure is an [`EventKind::Impact`].
    Contact,
    /// A closure, resolved by the impact law: [`Event::impact`] says which contacts took part,
    /// the jump of `u` and the impulses.
    Impact,
    /// An impact that captured a contact (a Zeno sequence of bounces cut, or an approach slower
    /// than the capture velocity): plastic, every contact at zero gap held.
    Capture,
    /// A zero of a user-declared event expression.
    User,
    /// The rank of `A` changed inside the mode (seen at an accepted state; [`Event::ranks`]).
    RankChange,
}

impl EventKind {
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Release => "release",
            EventKind::Contact => "contact",
            EventKind::Impact => "impact",
            EventKind::Capture => "capture",
            EventKind::User => "user",
            EventKind::RankChange => "rank_change",
        }
    }
}

impl fmt::Display for EventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why a run ended before `t_end`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// A contact closed with `switch = false` (`--no-switch`).
    Contact { contact: &'static str },
    /// A contact closed, and the model has no mode with the constraints the impact would impose
    /// (a hand-written [`ModelInfo`] not closed under closures).
    Unclosed { contact: &'static str },
    /// A user event declared with `stop = true`.
    UserEvent { name: &'static str },
    /// A release with `switch = false` (`--no-switch`).
    Release { contact: &'static str },
    /// More releases at one instant, in a row, than the model has modes.
    ReleaseChain { contact: &'static str },
    /// The observer asked to stop.
    Observer,
}

impl StopReason {
    /// Whether the caller asked for this stop (a stopping user event, `switch = false`, the
    /// observer). Any other stop before `t_end` leaves the run unfinished.
    pub fn requested(&self) -> bool {
        matches!(
            self,
            StopReason::UserEvent { .. }
                | StopReason::Release { .. }
                | StopReason::Contact { .. }
                | StopReason::Observer
        )
    }
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StopReason::Contact { contact } => {
                write!(f, "contact {contact} closed (no switching asked for)")
            }
            StopReason::Unclosed { contact } => write!(
                f,
                "contact {contact} closed, and the model has no mode with the constraints of the impact"
            ),
            StopReason::UserEvent { name } => write!(f, "event {name} (declared with stop = true)"),
            StopReason::Release { contact } => {
                write!(f, "release of {contact} (no switching asked for)")
            }
            StopReason::ReleaseChain { contact } => {
                write!(f, "releases in a row at one instant, more than the model has modes (last: {contact})")
            }
            StopReason::Observer => write!(f, "the observer asked to stop"),
        }
    }
}

/// The end of a run before `t_end`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EarlyStop {
    pub t: f64,
    pub reason: StopReason,
}

/// A located event.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Time of the crossing (within [`LocateOptions::tol_rel`]` · max(1, |t|)`).
    pub t: f64,
    pub kind: EventKind,
    /// The contact (release, re-contact) or the user event's name.
    pub name: &'static str,
    /// For a release: the reaction whose condition failed.
    pub reaction: Option<&'static str>,
    /// Mode index before the event.
    pub from_mode: usize,
    /// Mode index after it: the release's target (also with `switch = false`, where the run stops
    /// instead of entering it); `from_mode` for the other kinds.
    pub to_mode: usize,
    /// The state at the crossing.
    pub q: Vec<f64>,
    pub u: Vec<f64>,
    /// For a rank change: the rank of `A` before and after.
    pub ranks: Option<(usize, usize)>,
    /// For an impact or a capture: what the impact did (`u` above is `u⁻`).
    pub impact: Option<Box<Impact>>,
}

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
/// [`Summary::unchecked_conditions`] and no release is based on them), the gaps of the contacts that
/// are not active in the mode (once armed, see [`SimOptions::gap_tol`]) and the user events. The
/// earliest crossing is located on the dense output ([`EventLocator`](crate::EventLocator)); a
/// release continues, with a fresh integrator, from the interpolated state at the crossing in the
/// target mode of [`ModeInfo::releases`](crate::ModeInfo) (or stops, with `switch = false`); a
/// re-contact stops.
pub fn simulate<M, O>(model: &M, options: &SimOptions, observer: O) -> Result<Summary<M>, SimError>
where
    M: Model,
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
{
    simulate_with(model, options, InitialOverrides::default(), observer)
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
    let start = Instant::now();
    let mode_name = check_input(model.info(), options)?;
    let init =
        consistent_initial_values_with(model, options.mode, options.t0, &options.init, overrides)?;
    let mut run = Run::new(model, options, &init);
    // One segment per mode visited, until one ends the run.
    while let SegmentEnd::Switch = run.segment(&mut observer)? {}
    Ok(run.into_summary(mode_name, init, start))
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
            "rk4 takes fixed steps: give a positive step size dt (--dt)".into(),
        ));
    }
    let (t0, t_end) = (options.t0, options.t_end);
    if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
        return Err(SimError::InvalidInput(format!("need finite t0 <= t_end, got {t0}, {t_end}")));
    }
    Ok(mode_name)
}

/// How a segment ended.
enum SegmentEnd {
    /// A release with `switch`: the next segment starts in `Run::mode` at `(Run::t_seg, Run::x_seg)`.
    Switch,
    /// The run is over (`t_end`, a stopping event, the observer); `(Run::t_seg, Run::x_seg)` is
    /// the final state.
    Done,
}

/// The run across its segments.
struct Run<'a, M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    model: &'a M,
    info: &'static ModelInfo,
    options: &'a SimOptions,
    /// The mode of the current segment, and its start (at the end of the run: the final state).
    mode: usize,
    t_seg: f64,
    x_seg: OVector<f64, M::X>,
    /// Derivative at the segment start (only for the reaction solve there).
    xdot: OVector<f64, M::X>,
    /// No segment has got past its start yet (releases at `t0` only): the consistency tolerance is
    /// relaxed to the drift one after the check at the segment start.
    first: bool,
    /// Releases at a segment start in a row: a chain of them longer than the number of modes stops.
    immediate_switches: usize,
    segments: usize,
    stats: IntegrationStats,
    projections: Projections,
    near_singular: usize,
    /// Rank of `A` over the integrated segments; `usize::MAX`, 0 before any.
    min_rank: usize,
    max_rank: usize,
    stopped: bool,
    /// The run stopped after a chain of releases at one instant ([`StopReason::ReleaseChain`]).
    release_chain: bool,
    /// The rank of `A` at the segment start.
    segment_rank: usize,
    /// The run ended at a closure the model has no mode for ([`StopReason::Unclosed`]).
    unclosed: bool,
    /// Per contact: the bounces since it was last held (a capture reports them).
    bounces: Vec<usize>,
    /// The time of the last impact and the impacts in a row at it.
    impacts_here: (f64, usize),
    monitor: Monitor<'a, M>,
}

impl<'a, M: Model> Run<'a, M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    fn new(model: &'a M, options: &'a SimOptions, init: &InitialValues<M>) -> Self {
        let d = model.dims();
        let mut x_seg = OVector::<f64, M::X>::zeros_generic(d.x, U1);
        join_state(&init.q, &init.u, &mut x_seg);
        Self {
            model,
            info: model.info(),
            options,
            mode: options.mode,
            t_seg: options.t0,
            x_seg,
            xdot: OVector::zeros_generic(d.x, U1),
            first: true,
            immediate_switches: 0,
            segments: 0,
            stats: IntegrationStats::default(),
            projections: Projections::default(),
            near_singular: 0,
            min_rank: usize::MAX,
            max_rank: 0,
            stopped: false,
            release_chain: false,
            segment_rank: 0,
            unclosed: false,
            bounces: vec![0; model.info().contacts.len()],
            impacts_here: (f64::NAN, 0),
            monitor: Monitor::new(model, options),
        }
    }

    /// One segment in `self.mode` from `(self.t_seg, self.x_seg)`.
    fn segment<O>(&mut self, observer: &mut O) -> Result<SegmentEnd, SimError>
    where
        O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
    {
        self.segments += 1;
        let mut rhs = ModeRhs::new(self.model, self.mode, self.options.reaction);
        if let Stabilization::Baumgarte { alpha, beta } = self.options.stabilization {
            rhs = rhs.with_baumgarte(alpha, beta);
        }
        if let Some(end) = self.begin_segment(&mut rhs, observer)? {
            return Ok(end);
        }
        self.integrate_segment(rhs, observer)
    }

    /// The checks at the segment start, then the observer there; `Some` if the segment ends before
    /// any step (a condition already failing, the observer stopping).
    fn begin_segment<O>(
        &mut self,
        rhs: &mut ModeRhs<'a, M>,
        observer: &mut O,
    ) -> Result<Option<SegmentEnd>, SimError>
    where
        O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
    {
        let (model, mode, t) = (self.model, self.mode, self.t_seg);
        self.check_consistency_at_start(rhs)?;
        let m = &mut self.monitor;
        m.set_state(&self.x_seg);
        m.drift.track(model, mode, t, &m.q, &m.u);
        if self.segments == 1 {
            m.invariants.start(model, t, &m.q, &m.u);
        }

        // Event functions at the segment start.
        let nc = self.info.modes[mode].conditions.len();
        m.fns.eval(model, rhs, mode, t, &self.x_seg, true, &mut m.g_old)?;
        m.check_reactions(mode, t)?;
        m.start_checked();
        if nc > 0 {
            if let Some(end) = self.release_at_start(nc, observer)? {
                return Ok(Some(end));
            }
        }
        self.first = false;
        self.immediate_switches = 0;
        let m = &mut self.monitor;
        m.arm_gaps(mode);

        if observer(t, mode, &m.q, &m.u) == Control::Stop {
            self.stopped = true;
            return Ok(Some(SegmentEnd::Done));
        }
        m.last_reported = Some(t);
        Ok(None)
    }

    /// Consistency at the segment start. At t0 the state is exactly on the manifold after
    /// initialization, so a failure is a contradiction in the model's constraints, not drift;
    /// after a release it is the drift tolerance (the tolerance is relaxed after this check).
    fn check_consistency_at_start(&mut self, rhs: &mut ModeRhs<'a, M>) -> Result<(), SimError> {
        rhs.eval(self.t_seg, &self.x_seg, &mut self.xdot)?;
        let consistency = &mut self.monitor.consistency;
        if let Some(st) = rhs.last {
            if consistency.record(st) {
                return Err(inconsistent(self.model, self.mode, self.t_seg, &self.x_seg, st));
            }
            self.monitor.rank = Some(st.rank);
            self.segment_rank = st.rank;
        }
        if self.first {
            // Along the motion, redundant constraints are consistent only up to the drift off the
            // constraint manifold, which the integration tolerance controls: measured on the seed's
            // S1 (8 rows, rank 5), the backward error of the reaction solve (see
            // `reaction::consistency`) reaches about 1e-3·rtol (`mechgen stress`, section 4). A
            // factor 1e3 leaves room for long runs and other models; a contradiction gives O(1).
            consistency.tol_rel =
                consistency.tol_rel.max(CONSISTENCY_DRIFT_FACTOR * self.options.rtol);
        }
        Ok(())
    }

    /// A condition already failing at the segment start (beyond round-off) releases at once: the
    /// next segment starts here in the target mode (`Switch`), or, with `switch = false` or after
    /// more releases in a row than there are modes, the run stops (`Done`). Otherwise the
    /// conditions within round-off of the limit count as holding, at 0, and `None` is returned.
    fn release_at_start<O>(
        &mut self,
        nc: usize,
        observer: &mut O,
    ) -> Result<Option<SegmentEnd>, SimError>
    where
        O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
    {
        let (info, mode, t) = (self.info, self.mode, self.t_seg);
        let m = &mut self.monitor;
        let scale = 1.0 + m.fns.contact.forces.x().iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let tol = self.options.condition_tol * scale;
        let (g, checked) = (&mut m.g_old, &m.checked_old);
        // Only the conditions that can be checked decide; the others are not looked at.
        let worst = (0..nc)
            .filter(|&i| checked[i])
            .min_by(|&a, &b| g[a].total_cmp(&g[b]))
            .filter(|&i| g[i] < -tol);
        let Some(i) = worst else {
            // Within round-off of the limit: holding, at 0.
            for v in g[..nc].iter_mut() {
                if *v < 0.0 {
                    *v = 0.0;
                }
            }
            return Ok(None);
        };
        let (reaction, contact, target) = release_of(info, mode, i)?;
        let (q, u) = m.event_state(&self.x_seg);
        let (name, reaction) = (info.contacts[contact].name, Some(info.reactions[reaction].name));
        m.events.push(Event {
            t,
            kind: EventKind::Release,
            name,
            reaction,
            from_mode: mode,
            to_mode: target,
            q,
            u,
            ranks: None,
            impact: None,
        });
        self.immediate_switches += 1;
        if self.options.switch && self.immediate_switches <= info.modes.len() {
            self.switch_after_release(contact, target)?;
            return Ok(Some(SegmentEnd::Switch));
        }
        m.stop_event = Some(m.events.len() - 1);
        self.release_chain = self.options.switch;
        if m.last_reported != Some(t) {
            observer(t, mode, &m.q, &m.u);
        }
        Ok(Some(SegmentEnd::Done))
    }

    /// The release of `contact` (its event the last recorded) at `(t_seg, x_seg)`: the next
    /// segment's mode is `target`, or the mode [`release::choose`] finds instead, which the event
    /// then names as its `to_mode`.
    fn switch_after_release(&mut self, contact: usize, target: usize) -> Result<(), SimError> {
        let choice = release::choose(
            self.model,
            &self.options.contact_settings(),
            self.mode,
            contact,
            target,
            self.t_seg,
            &self.x_seg,
        )?;
        if let Some(e) = self.monitor.events.last_mut() {
            e.to_mode = choice.mode;
        }
        self.mode = choice.mode;
        Ok(())
    }

    /// Integrates the segment with a fresh integrator of `options.method`, then decides how it
    /// ended.
    fn integrate_segment<O>(
        &mut self,
        rhs: ModeRhs<'a, M>,
        observer: &mut O,
    ) -> Result<SegmentEnd, SimError>
    where
        O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
    {
        match self.options.method {
            Method::Rk4 => self.integrate_with::<Rk4<M::X>, O>(rhs, observer),
            Method::Dopri5 => self.integrate_with::<Dopri5<M::X>, O>(rhs, observer),
            Method::Dop853 => self.integrate_with::<Dop853<M::X>, O>(rhs, observer),
            Method::Radau5 => self.integrate_with::<Radau5<M::X>, O>(rhs, observer),
        }
    }

    /// The segment with integrator `I`: after every accepted step the projection (with
    /// [`Stabilization::Projection`]), then [`Monitor::accepted_step`].
    fn integrate_with<I, O>(
        &mut self,
        rhs: ModeRhs<'a, M>,
        observer: &mut O,
    ) -> Result<SegmentEnd, SimError>
    where
        I: Integrator<M::X>,
        O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
    {
        let options = self.options;
        let (model, mode) = (self.model, self.mode);
        let mut integrator = I::new(
            model.dims().x,
            IntegratorOptions {
                rtol: options.rtol,
                atol: options.atol,
                h0: options.dt,
                max_steps: options
                    .max_steps
                    .saturating_sub(self.stats.accepted + self.stats.rejected),
                ..IntegratorOptions::default()
            },
        );
        let rhs = RefCell::new(rhs);
        let mut steps = StepsOutcome::default();
        let projection = match options.stabilization {
            Stabilization::Projection(p) => {
                Some(ManifoldProjection::new(model, mode, p, options.reaction))
            }
            Stabilization::Auto if self.info.modes[mode].rows > 0 => Some(ManifoldProjection::new(
                model,
                mode,
                ProjectionOptions::default(),
                options.reaction,
            )),
            _ => None,
        };
        // Auto: redundant constraints (rank below the rows at the segment start) are consistent
        // only on the constraint manifold, so their accepted states are always projected there;
        // other modes only where the reaction solve shows the drift amplified.
        let redundant = self.segment_rank < self.info.modes[mode].rows;
        let segment_observer = SegmentObserver {
            model,
            mode,
            t: options.t0,
            only_where_amplified: options.stabilization == Stabilization::Auto && !redundant,
            rhs_at_accepted_state: I::RHS_AT_ACCEPTED_STATE,
            evaluated_here: false,
            projection,
            projections: &mut self.projections,
            monitor: &mut self.monitor,
            rhs: &rhs,
            observer,
            steps: &mut steps,
        };
        let result = integrator.integrate(
            self.t_seg,
            &self.x_seg,
            options.t_end,
            |t, x, xd| rhs.borrow_mut().eval(t, x, xd),
            segment_observer,
        );
        let rhs = rhs.into_inner();
        self.near_singular += rhs.near_singular_solves();
        if rhs.min_rank != usize::MAX {
            self.min_rank = self.min_rank.min(rhs.min_rank);
            self.max_rank = self.max_rank.max(rhs.max_rank);
        }
        let outcome = match result {
            Ok(outcome) => outcome,
            Err(e) => return Err(self.integration_failure(e, integrator.t(), integrator.state())),
        };
        self.add_stats(outcome.stats);
        if let Some(e) = steps.failure {
            return Err(e);
        }
        if let Some((t, st)) = self.monitor.consistency.failed {
            return Err(self.inconsistent_along(t, integrator.state(), st));
        }
        if steps.observer_stop {
            self.stopped = true;
        }
        self.end_segment(steps.pending, outcome.t, integrator.state(), observer)
    }

    /// The error of a consistency check that failed at an accepted state `(t, x)`: a singular
    /// configuration when the rank of `A` there differs from the segment start's, or when the
    /// backward error passed and only the constraint accelerations came out wrong (a solve
    /// amplified by a nearly dependent row); otherwise plain inconsistency.
    fn inconsistent_along(&self, t: f64, x: &OVector<f64, M::X>, st: ReactionStats) -> SimError {
        let backward_ok = st.residual_rel() <= self.monitor.consistency.tol_rel;
        if st.rank != self.segment_rank || backward_ok {
            return SimError::SingularConfiguration {
                residual_rhs_rel: st.residual_rhs_rel(),
                backward: st.residual_rel(),
                rank: st.rank,
                rank_at_start: self.segment_rank,
                rows: st.rows,
                at: StateReport::from_state(self.model, self.mode, t, x),
            };
        }
        inconsistent(self.model, self.mode, t, x, st)
    }

    fn add_stats(&mut self, s: IntegrationStats) {
        self.stats.accepted += s.accepted;
        self.stats.rejected += s.rejected;
        self.stats.rhs_evals += s.rhs_evals;
        self.stats.jacobians += s.jacobians;
        self.stats.decompositions += s.decompositions;
    }

    /// After the integration of a segment that ended at `t_end` (state `x_end`): switch at a
    /// `pending` release `(t, target)`, stop, or report `t_end`.
    fn end_segment<O>(
        &mut self,
        pending: Option<Pending>,
        t_end: f64,
        x_end: &OVector<f64, M::X>,
        observer: &mut O,
    ) -> Result<SegmentEnd, SimError>
    where
        O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
    {
        let m = &mut self.monitor;
        match pending {
            Some(Pending::Release { t, contact, target }) if !self.stopped => {
                // The state at the crossing, in the mode the release leads to.
                self.x_seg.copy_from(&m.x_event);
                m.t_event = None;
                self.t_seg = t;
                self.switch_after_release(contact, target)?;
                return Ok(SegmentEnd::Switch);
            }
            Some(Pending::Closure(closure)) if !self.stopped => {
                self.x_seg.copy_from(&m.x_event);
                m.t_event = None;
                self.t_seg = closure.t;
                if self.impact(closure)? {
                    return Ok(SegmentEnd::Switch);
                }
                return Ok(SegmentEnd::Done);
            }
            _ => {}
        }
        if m.stop_event.is_some() || self.stopped {
            if let Some(te) = m.t_event {
                // Ended at an event: the state at the crossing.
                self.t_seg = te;
                self.x_seg.copy_from(&m.x_event);
            } else {
                self.t_seg = t_end;
                self.x_seg.copy_from(x_end);
            }
            return Ok(SegmentEnd::Done);
        }
        // Reached t_end.
        self.t_seg = t_end;
        self.x_seg.copy_from(x_end);
        if self.options.sample.is_some() && m.last_reported != Some(self.t_seg) {
            m.set_state(&self.x_seg);
            observer(self.t_seg, self.mode, &m.q, &m.u);
        }
        Ok(SegmentEnd::Done)
    }

    /// The impact at `closure` (the state `x_seg` at its time `t_seg`): the jump of `u`, the
    /// event, and the mode the next segment starts in (docs/design/variable-structure.md#impacts).
    /// `false`: the model has no mode for the impact, and the run ends here.
    fn impact(&mut self, closure: Closure) -> Result<bool, SimError> {
        let (model, info, t) = (self.model, self.info, self.t_seg);
        if self.impacts_here.0 == t {
            self.impacts_here.1 += 1;
        } else {
            self.impacts_here = (t, 1);
        }
        let m = &mut self.monitor;
        m.set_state(&self.x_seg);
        if self.impacts_here.1 > 2 * info.contacts.len() + info.modes.len() {
            return Err(SimError::Impact {
                contact: info.contacts[closure.contact].name,
                reason: format!("{} impacts in a row at one instant", self.impacts_here.1),
                at: StateReport::new(model, self.mode, t, &m.q, &m.u),
            });
        }
        let state = GapState {
            watched: &m.gaps.watched,
            margin: &m.gaps.margin,
            rate_tol: m.gaps.rate_tol,
            bounces: &self.bounces,
        };
        let resolved =
            closure::resolve(
                model,
                &self.options.contact_settings(),
                self.mode,
                &m.q,
                &m.u,
                closure,
                &state,
            )?;
        let Some(r) = resolved else {
            // No mode to go on in: the run ends at the closure, unfinished.
            m.events.push(Event {
                t,
                kind: EventKind::Contact,
                name: info.contacts[closure.contact].name,
                reaction: None,
                from_mode: self.mode,
                to_mode: self.mode,
                q: m.q.iter().copied().collect(),
                u: m.u.iter().copied().collect(),
                ranks: None,
                impact: None,
            });
            m.stop_event = Some(m.events.len() - 1);
            self.unclosed = true;
            return Ok(false);
        };
        for (k, c) in info.contacts.iter().enumerate() {
            if r.impact.bounced.contains(&c.name) {
                self.bounces[k] += 1;
            } else if r.impact.contacts.contains(&c.name) {
                self.bounces[k] = 0;
            }
        }
        let kind =
            if r.impact.captured.is_empty() { EventKind::Impact } else { EventKind::Capture };
        m.events.push(Event {
            t,
            kind,
            name: info.contacts[closure.contact].name,
            reaction: None,
            from_mode: self.mode,
            to_mode: r.mode_after,
            q: m.q.iter().copied().collect(),
            u: m.u.iter().copied().collect(),
            ranks: None,
            impact: Some(Box::new(r.impact)),
        });
        join_state(&m.q, &r.u_after, &mut self.x_seg);
        m.invariants.rebase(model, t, &m.q, &r.u_after);
        self.mode = r.mode_after;
        Ok(true)
    }

    /// The [`SimError`] of a failed integration, stopped at `(t, x)`.
    fn integration_failure(
        &self,
        e: IntegrateError<SimError>,
        t: f64,
        x: &OVector<f64, M::X>,
    ) -> SimError {
        let (model, mode) = (self.model, self.mode);
        let used = self.stats.accepted + self.stats.rejected;
        match e {
            IntegrateError::Rhs(e) => e,
            IntegrateError::StepSizeUnderflow { h, .. } => {
                SimError::StepSizeUnderflow { h, at: StateReport::from_state(model, mode, t, x) }
            }
            IntegrateError::TooManySteps { steps, .. } => SimError::TooManySteps {
                steps: steps + used,
                at: StateReport::from_state(model, mode, t, x),
            },
            IntegrateError::NonFinite { .. } => SimError::NonFinite {
                what: "state",
                at: StateReport::from_state(model, mode, t, x),
            },
            IntegrateError::InvalidInput(s) => SimError::InvalidInput(s.to_string()),
        }
    }

    fn into_summary(
        self,
        mode_name: &'static str,
        init: InitialValues<M>,
        start: Instant,
    ) -> Summary<M> {
        let d = self.model.dims();
        let mut q = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
        let mut u = OVector::<f64, M::U>::zeros_generic(d.u, U1);
        split_state(&self.x_seg, &mut q, &mut u);
        let (min_rank, max_rank) =
            if self.min_rank == usize::MAX { (0, 0) } else { (self.min_rank, self.max_rank) };
        let mut m = self.monitor;
        let final_constraint_residual = m.drift.at(self.model, self.mode, self.t_seg, &q, &u);
        let reason = if self.stopped {
            Some(StopReason::Observer)
        } else {
            m.stop_event.map(|i| {
                let e = &m.events[i];
                match e.kind {
                    EventKind::Contact if self.unclosed => StopReason::Unclosed { contact: e.name },
                    EventKind::Contact => StopReason::Contact { contact: e.name },
                    EventKind::User => StopReason::UserEvent { name: e.name },
                    EventKind::Release if self.release_chain => {
                        StopReason::ReleaseChain { contact: e.name }
                    }
                    // A rank change or an impact never ends a run; they share the arm only to keep
                    // the match total.
                    EventKind::Release
                    | EventKind::RankChange
                    | EventKind::Impact
                    | EventKind::Capture => StopReason::Release { contact: e.name },
                }
            })
        };
        // The observer may stop at t_end itself: that is no early stop.
        let stopped_early = reason
            .filter(|_| self.t_seg < self.options.t_end)
            .map(|reason| EarlyStop { t: self.t_seg, reason });
        Summary {
            figures: RunFigures {
                mode: mode_name,
                final_mode: self.mode,
                final_mode_name: self.info.modes[self.mode].name,
                events: m.events,
                stop_event: m.stop_event,
                indeterminate: m.reactions.indeterminate,
                unchecked_conditions: self
                    .info
                    .reactions
                    .iter()
                    .zip(&m.reactions.unchecked)
                    .filter(|(_, &u)| u)
                    .map(|(r, _)| r.name)
                    .collect(),
                max_reaction_residual: m.reactions.max_residual,
                reaction_residuals: self
                    .info
                    .contacts
                    .iter()
                    .zip(&m.reactions.contacts)
                    .filter(|(_, r)| !r.is_nan())
                    .map(|(c, &r)| (c.name, r))
                    .collect(),
                segments: self.segments,
                method: self.options.method,
                stabilization: self.options.stabilization,
                steps: self.stats.accepted,
                rejected: self.stats.rejected,
                rhs_evals: self.stats.rhs_evals + m.extra_evals,
                jacobians: self.stats.jacobians,
                decompositions: self.stats.decompositions,
                projections: self.projections.count,
                max_projection_iterations: self.projections.max_iterations,
                near_singular_solves: self.near_singular,
                wall_s: start.elapsed().as_secs_f64(),
                t: self.t_seg,
                stopped: self.stopped,
                stopped_early,
                gap_grazes: m.gaps.grazes,
                invariants: m.invariants.report(self.info),
                max_constraint_residual: m.drift.max,
                final_constraint_residual,
                max_consistency_residual: m.consistency.max,
                max_consistency_residual_rel: m.consistency.max_rel,
                max_consistency_residual_rhs_rel: m.consistency.max_rhs_rel,
                min_rank,
                max_rank,
                init: init.report,
            },
            q,
            u,
            init,
        }
    }
}

/// Projections done after accepted steps.
#[derive(Default)]
struct Projections {
    count: usize,
    max_iterations: (usize, usize),
}

impl Projections {
    fn record(&mut self, st: ProjectionStats) {
        self.count += 1;
        self.max_iterations.0 = self.max_iterations.0.max(st.position_iterations);
        self.max_iterations.1 = self.max_iterations.1.max(st.velocity_iterations);
    }
}

/// What the integrator calls after an accepted step of a segment: the projection onto the
/// constraint manifold if there is one, then the checks and reports of [`Monitor`].
struct SegmentObserver<'r, 'a, M: Model, O>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    model: &'a M,
    mode: usize,
    /// The time of the state `evaluated_here` refers to.
    t: f64,
    /// [`Stabilization::Auto`]: project only where the reaction shows the drift amplified.
    only_where_amplified: bool,
    /// [`Integrator::RHS_AT_ACCEPTED_STATE`] of the segment's integrator.
    rhs_at_accepted_state: bool,
    /// `rhs` was evaluated here at the accepted state (and the state was not moved since).
    evaluated_here: bool,
    projection: Option<ManifoldProjection<M>>,
    projections: &'r mut Projections,
    monitor: &'r mut Monitor<'a, M>,
    rhs: &'r RefCell<ModeRhs<'a, M>>,
    observer: &'r mut O,
    steps: &'r mut StepsOutcome,
}

impl<M: Model, O> StepObserver<M::X, SimError> for SegmentObserver<'_, '_, M, O>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
{
    fn project(&mut self, t: f64, x: &mut OVector<f64, M::X>) -> Result<bool, SimError> {
        self.evaluated_here = false;
        let Some(p) = self.projection.as_mut() else {
            return Ok(false);
        };
        if self.only_where_amplified {
            let m = &mut *self.monitor;
            if !self.rhs_at_accepted_state {
                self.rhs.borrow_mut().eval(t, x, &mut m.xdot)?;
                m.extra_evals += 1;
                (self.evaluated_here, self.t) = (true, t);
            }
            let within = |st: ReactionStats| {
                matches!(
                    st.residual_rhs_rel().partial_cmp(&AUTO_PROJECTION_TOL),
                    Some(Ordering::Less | Ordering::Equal)
                )
            };
            let amplified = self.rhs.borrow().last.is_some_and(|st| !within(st));
            if !amplified {
                return Ok(false);
            }
            self.evaluated_here = false;
        }
        let m = &mut *self.monitor;
        m.set_state(x);
        let st = p.project(self.model, t, &mut m.q, &mut m.u).map_err(|error| {
            SimError::Projection { error, at: StateReport::from_state(self.model, self.mode, t, x) }
        })?;
        self.projections.record(st);
        join_state(&m.q, &m.u, x);
        Ok(true)
    }

    fn accepted(&mut self, step: &Step<'_, M::X>) -> Control {
        // The checks need the reaction at the accepted state.
        let current = self.rhs_at_accepted_state || (self.evaluated_here && self.t == step.t_new);
        if !current {
            let m = &mut *self.monitor;
            if let Err(e) = self.rhs.borrow_mut().eval(step.t_new, step.x_new, &mut m.xdot) {
                self.steps.failure = Some(e);
                return Control::Stop;
            }
            m.extra_evals += 1;
        }
        self.evaluated_here = false;
        self.monitor.accepted_step(self.mode, step, self.rhs, self.observer, self.steps)
    }
}

/// The error of a consistency residual `st` beyond the tolerance at `(t, x)` in `mode`.
fn inconsistent<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    x: &OVector<f64, M::X>,
    st: ReactionStats,
) -> SimError
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    SimError::Reaction {
        error: ReactionError::Inconsistent {
            residual: st.residual(),
            relative: st.residual_rel(),
            rank: st.rank,
            rows: st.rows,
        },
        at: StateReport::from_state(model, mode, t, x),
    }
}
