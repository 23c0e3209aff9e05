//! What a run returns and records: the final state and figures ([`Summary`], [`RunFigures`]),
//! the events along it ([`Event`], [`EventKind`]) and why it ended early ([`EarlyStop`],
//! [`StopReason`]).

use crate::contact::Impact;
use crate::init::{InitReport, InitialValues};
use crate::integrate::Method;
use crate::invariants::InvariantReport;
use crate::model::{Model, ModelAllocator};
use crate::stabilization::Stabilization;
use nalgebra::{DefaultAllocator, OVector};
use std::fmt;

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
    /// [`ForceSolver::checkable`]: crate::contact::ForceSolver::checkable
    pub unchecked_conditions: Vec<&'static str>,
    /// Largest `|H x − y| / |y|` at the checked states: how well the declared reactions together
    /// produce the constraint force `y` they stand for (the covered part of `A'λ`; 0 without
    /// declared reactions).
    pub max_reaction_residual: f64,
    /// Per contact that had a reaction active: the largest fit of its own reactions to its own
    /// constraint force ([`ContactForces::residual`]); a run fails above
    /// [`ForceOptions::fit_tol_rel`]. Model order.
    ///
    /// [`ContactForces::residual`]: crate::contact::ContactForces::residual
    /// [`ForceOptions::fit_tol_rel`]: crate::contact::ForceOptions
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
    /// The largest residual relative to the bound the tolerances allow it
    /// ([`SimOptions::drift_limit`](crate::SimOptions::drift_limit), `simulate/drift.rs`), over the checked
    /// states; a run stops when it exceeds 1, so it is at most 1 in a summary.
    pub drift_bound_ratio: f64,
    /// Largest `|G λ − c|` at the initial and the accepted states.
    pub max_consistency_residual: f64,
    /// Largest backward error of the reaction solve at the initial and the accepted states.
    pub max_consistency_residual_rel: f64,
    /// Largest `|Ĝ μ − ĉ| / |ĉ|` there: the constraint accelerations' error relative to themselves
    /// ([`ReactionStats::residual_rhs_rel`](crate::reaction::ReactionStats::residual_rhs_rel)).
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
    /// (a hand-written [`ModelInfo`](crate::model::ModelInfo) not closed under closures).
    Unclosed { contact: &'static str },
    /// A user event declared with `stop = true`.
    UserEvent { name: &'static str },
    /// A release with `switch = false` (`--no-switch`).
    Release { contact: &'static str },
    /// More releases at one instant, in a row, than the model has modes.
    ReleaseChain { contact: &'static str },
    /// The observer asked to stop.
    Observer,
    /// The run failed ([`RunFailure`](super::RunFailure)): `class` is its
    /// [`SimError::class`](crate::SimError::class). Only in the partial summary of a failed run.
    Failed { class: &'static str },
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
            StopReason::Failed { class } => write!(f, "the run failed ({class})"),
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
    /// Time of the crossing (within
    /// [`LocateOptions::tol_rel`](crate::events::LocateOptions::tol_rel)` · max(1, |t|)`).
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
