//! The motion: consistent initial values, then `ẋ = (q̇, u̇)` with `u̇` from the reaction formula,
//! integrated by Dormand–Prince 5(4), with constraint drift tracked after every accepted step; the
//! unilateral conditions, gaps and user events are monitored on the dense output and a failing
//! condition switches to the mode without its contact (SPEC §5), see [`simulate`].

use crate::events::{Direction, EventLocator, LocateError, LocateOptions};
use crate::forces::{contact_active, ForceError, ForceOptions, ForceSolver};
use crate::init::{consistent_initial_values, InitError, InitOptions, InitialValues};
use crate::integrate::{Control, Dopri5, Dopri5Options, IntegrateError};
use crate::model::{Model, ModelAllocator};
use crate::reaction::{ReactionError, ReactionOptions, ReactionSolver, ReactionStats};
use nalgebra::{DMatrix, DVector, DefaultAllocator, Dim, OMatrix, OVector, U1};
use std::fmt;
use std::time::Instant;

/// Settings of [`simulate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// Index into [`ModelInfo::modes`](crate::ModelInfo).
    pub mode: usize,
    pub t0: f64,
    pub t_end: f64,
    pub rtol: f64,
    pub atol: f64,
    /// Initial step; `None`: Hairer's heuristic.
    pub dt: Option<f64>,
    /// Attempted steps allowed.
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
    /// Default `1e-9`.
    pub condition_tol: f64,
    /// A gap of a contact that is not active in the mode is monitored for re-contact only after it
    /// has exceeded `gap_tol` since the mode began (so a contact just released does not trigger at
    /// gap = 0). Default `1e-9` (units of the gap function).
    pub gap_tol: f64,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            mode: 0,
            t0: 0.0,
            t_end: 1.0,
            rtol: 1e-8,
            atol: 1e-10,
            dt: None,
            max_steps: 10_000_000,
            sample: None,
            reaction: ReactionOptions::default(),
            init: InitOptions::default(),
            switch: true,
            forces: ForceOptions::default(),
            locate: LocateOptions::default(),
            condition_tol: 1e-9,
            gap_tol: 1e-9,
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

/// Figures of a run.
#[derive(Clone, Debug)]
pub struct Summary<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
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
    /// Some unilateral condition could not be checked because `H` was rank-deficient there (the
    /// reactions are indeterminate, e.g. the seed's S1); no release was ever based on it.
    pub indeterminate: bool,
    /// Integration segments (one per mode visited).
    pub segments: usize,
    /// Steps, rejections and evaluations summed over the segments.
    pub steps: usize,
    pub rejected: usize,
    pub rhs_evals: usize,
    /// Wall time of the whole call (initialization included), seconds.
    pub wall_s: f64,
    pub t: f64,
    pub q: OVector<f64, M::Q>,
    pub u: OVector<f64, M::U>,
    /// Whether the observer stopped the run before `t_end`.
    pub stopped: bool,
    /// Maxima over the initial state and every accepted step (of all segments, each in its mode).
    pub max_constraint_residual: ConstraintResidual,
    /// Largest `|G λ − c|` at the initial and the accepted states.
    pub max_consistency_residual: f64,
    /// Largest `|G λ − c| / |c|` at the initial and the accepted states.
    pub max_consistency_residual_rel: f64,
    /// Smallest and largest rank of `A` seen (equal to the row count for a full-rank mode).
    pub min_rank: usize,
    pub max_rank: usize,
    pub init: InitialValues<M>,
}

/// The state at a failure, with names, for error messages.
#[derive(Clone, Debug, PartialEq)]
pub struct StateReport {
    pub t: f64,
    pub mode: &'static str,
    pub q: Vec<(String, f64)>,
    pub u: Vec<(String, f64)>,
}

impl StateReport {
    pub fn new<M: Model>(model: &M, mode: usize, t: f64, q: &OVector<f64, M::Q>, u: &OVector<f64, M::U>) -> Self
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let info = model.info();
        let named = |names: &[&str], prefix: &str, v: &[f64]| {
            v.iter()
                .enumerate()
                .map(|(i, &x)| (names.get(i).map_or_else(|| format!("{prefix}[{i}]"), |s| s.to_string()), x))
                .collect()
        };
        Self {
            t,
            mode: info.modes.get(mode).map_or("?", |m| m.name),
            q: named(info.coordinates, "q", q.as_slice()),
            u: named(info.velocities, "u", u.as_slice()),
        }
    }

    fn from_state<M: Model>(model: &M, mode: usize, t: f64, x: &OVector<f64, M::X>) -> Self
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let d = model.dims();
        let mut q = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
        let mut u = OVector::<f64, M::U>::zeros_generic(d.u, U1);
        split_state(x, &mut q, &mut u);
        Self::new(model, mode, t, &q, &u)
    }
}

impl fmt::Display for StateReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at t = {} in mode '{}', q = {{", self.t, self.mode)?;
        for (i, (n, v)) in self.q.iter().enumerate() {
            write!(f, "{}{n} = {v}", if i > 0 { ", " } else { "" })?;
        }
        write!(f, "}}, u = {{")?;
        for (i, (n, v)) in self.u.iter().enumerate() {
            write!(f, "{}{n} = {v}", if i > 0 { ", " } else { "" })?;
        }
        write!(f, "}}")
    }
}

/// Failures of [`simulate`].
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// NaN/inf in `what` (`"state"`, `"derivative"`).
    NonFinite {
        what: &'static str,
        at: StateReport,
    },
    StepSizeUnderflow {
        h: f64,
        at: StateReport,
    },
    TooManySteps {
        steps: usize,
        at: StateReport,
    },
    Reaction {
        error: ReactionError,
        at: StateReport,
    },
    Init(InitError),
    InvalidInput(String),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::NonFinite { what, at } => write!(f, "non-finite {what} {at}"),
            SimError::StepSizeUnderflow { h, at } => write!(f, "step size underflow (h = {h:e}) {at}"),
            SimError::TooManySteps { steps, at } => write!(f, "too many steps ({steps}) {at}"),
            SimError::Reaction { error, at } => write!(f, "{error} {at}"),
            SimError::Init(e) => write!(f, "{e}"),
            SimError::InvalidInput(s) => write!(f, "invalid input: {s}"),
        }
    }
}

impl std::error::Error for SimError {}

impl From<InitError> for SimError {
    fn from(e: InitError) -> Self {
        SimError::Init(e)
    }
}

/// `x = (q, u)` → `q`, `u`.
pub fn split_state<Q: nalgebra::Dim, U: nalgebra::Dim, X: nalgebra::Dim>(
    x: &OVector<f64, X>,
    q: &mut OVector<f64, Q>,
    u: &mut OVector<f64, U>,
) where
    DefaultAllocator:
        nalgebra::allocator::Allocator<Q> + nalgebra::allocator::Allocator<U> + nalgebra::allocator::Allocator<X>,
{
    let nq = q.nrows();
    for i in 0..nq {
        q[i] = x[i];
    }
    for i in 0..u.nrows() {
        u[i] = x[nq + i];
    }
}

/// `q`, `u` → `x = (q, u)`.
pub fn join_state<Q: nalgebra::Dim, U: nalgebra::Dim, X: nalgebra::Dim>(
    q: &OVector<f64, Q>,
    u: &OVector<f64, U>,
    x: &mut OVector<f64, X>,
) where
    DefaultAllocator:
        nalgebra::allocator::Allocator<Q> + nalgebra::allocator::Allocator<U> + nalgebra::allocator::Allocator<X>,
{
    let nq = q.nrows();
    for i in 0..nq {
        x[i] = q[i];
    }
    for i in 0..u.nrows() {
        x[nq + i] = u[i];
    }
}

/// The right-hand side `ẋ = (q̇, u̇)` of one mode, with every buffer it needs; usable with
/// any integrator (and for event location on dense output).
pub struct ModeRhs<'m, M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    model: &'m M,
    mode: usize,
    q: OVector<f64, M::Q>,
    u: OVector<f64, M::U>,
    qdot: OVector<f64, M::Q>,
    mass: OMatrix<f64, M::U, M::U>,
    force: OVector<f64, M::U>,
    a: OMatrix<f64, M::C, M::U>,
    b: OVector<f64, M::C>,
    pub solver: ReactionSolver<M::U, M::C>,
    pub max_consistency_residual: f64,
    pub max_consistency_residual_rel: f64,
    pub min_rank: usize,
    pub max_rank: usize,
    pub last: Option<ReactionStats>,
}

impl<'m, M: Model> ModeRhs<'m, M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    /// The consistency of redundant constraints (the paper's (1.3)) holds on the constraint
    /// manifold only; the trial states of a Runge–Kutta step are off it by the local error, so
    /// `eval` never rejects them for inconsistency. [`simulate`] checks `last` at the initial
    /// state and at every accepted state instead, against `options.consistency_tol_rel`.
    pub fn new(model: &'m M, mode: usize, options: ReactionOptions) -> Self {
        let d = model.dims();
        let options = ReactionOptions { consistency_tol_rel: f64::INFINITY, ..options };
        Self {
            model,
            mode,
            q: OVector::zeros_generic(d.q, U1),
            u: OVector::zeros_generic(d.u, U1),
            qdot: OVector::zeros_generic(d.q, U1),
            mass: OMatrix::zeros_generic(d.u, d.u),
            force: OVector::zeros_generic(d.u, U1),
            a: OMatrix::zeros_generic(d.c, d.u),
            b: OVector::zeros_generic(d.c, U1),
            solver: ReactionSolver::new(d.u, d.c, options),
            max_consistency_residual: 0.0,
            max_consistency_residual_rel: 0.0,
            min_rank: usize::MAX,
            max_rank: 0,
            last: None,
        }
    }

    /// `xdot = f(t, x)`. Allocation-free except when reporting an error.
    pub fn eval(&mut self, t: f64, x: &OVector<f64, M::X>, xdot: &mut OVector<f64, M::X>) -> Result<(), SimError> {
        let model = self.model;
        split_state(x, &mut self.q, &mut self.u);
        if !x.iter().all(|v| v.is_finite()) {
            return Err(SimError::NonFinite {
                what: "state",
                at: StateReport::new(model, self.mode, t, &self.q, &self.u),
            });
        }
        model.rates(t, &self.q, &self.u, &mut self.qdot);
        model.mass(t, &self.q, &mut self.mass);
        model.force(t, &self.q, &self.u, &mut self.force);
        let m = model.constraint_accel(self.mode, t, &self.q, &self.u, &mut self.a, &mut self.b);
        let stats = self.solver.solve(m, &self.mass, &self.force, &self.a, &self.b).map_err(|error| {
            SimError::Reaction { error, at: StateReport::new(model, self.mode, t, &self.q, &self.u) }
        })?;
        self.max_consistency_residual = self.max_consistency_residual.max(stats.residual);
        self.max_consistency_residual_rel = self.max_consistency_residual_rel.max(stats.residual_rel);
        self.min_rank = self.min_rank.min(stats.rank);
        self.max_rank = self.max_rank.max(stats.rank);
        self.last = Some(stats);
        join_state(&self.qdot, self.solver.udot(), xdot);
        if !xdot.iter().all(|v| v.is_finite()) {
            return Err(SimError::NonFinite {
                what: "derivative",
                at: StateReport::new(model, self.mode, t, &self.q, &self.u),
            });
        }
        Ok(())
    }
}

/// Buffers for the drift evaluation and the observer's `(q, u)`.
struct Monitor<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    q: OVector<f64, M::Q>,
    u: OVector<f64, M::U>,
    x: OVector<f64, M::X>,
    phi: OVector<f64, M::C>,
    r: OVector<f64, M::C>,
    max: ConstraintResidual,
}

impl<M: Model> Monitor<M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    fn new(model: &M) -> Self {
        let d = model.dims();
        Self {
            q: OVector::zeros_generic(d.q, U1),
            u: OVector::zeros_generic(d.u, U1),
            x: OVector::zeros_generic(d.x, U1),
            phi: OVector::zeros_generic(d.c, U1),
            r: OVector::zeros_generic(d.c, U1),
            max: ConstraintResidual::default(),
        }
    }

    /// Updates the maxima with the residuals at `(t, self.q, self.u)`.
    fn track(&mut self, model: &M, mode: usize, t: f64) {
        let mp = model.position_residual(mode, t, &self.q, &mut self.phi);
        let mr = model.velocity_residual(mode, t, &self.q, &self.u, &mut self.r);
        // NaN-propagating max: a NaN residual must not be hidden by f64::max.
        for i in 0..mp {
            let v = self.phi[i].abs();
            if v > self.max.position || v.is_nan() {
                self.max.position = v;
            }
        }
        for i in 0..mr {
            let v = self.r[i].abs();
            if v > self.max.velocity || v.is_nan() {
                self.max.velocity = v;
            }
        }
    }
}

/// Along the motion, `|Gλ − c|/|c|` may reach `CONSISTENCY_DRIFT_FACTOR · rtol` before the run is
/// stopped as inconsistent (see [`simulate`]).
pub const CONSISTENCY_DRIFT_FACTOR: f64 = 1e3;

/// The consistency residual `|G λ − c|` at the initial and accepted states.
struct ConsistencyCheck {
    tol_rel: f64,
    max: f64,
    max_rel: f64,
    failed: Option<(f64, ReactionStats)>,
}

impl ConsistencyCheck {
    /// Records `st`; `true` if it exceeds the tolerance.
    fn record(&mut self, st: ReactionStats) -> bool {
        self.max = self.max.max(st.residual);
        self.max_rel = self.max_rel.max(st.residual_rel);
        st.residual_rel > self.tol_rel
    }
}

/// What happened at an [`Event`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventKind {
    /// A unilateral condition stopped holding: the contact's constraints were removed.
    Release,
    /// The gap of a released contact returned to 0 (re-contact; the run stops, no impact law).
    Contact,
    /// A zero of a user-declared event expression.
    User,
}

impl EventKind {
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Release => "release",
            EventKind::Contact => "contact",
            EventKind::User => "user",
        }
    }
}

impl fmt::Display for EventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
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
}

/// The event functions of a mode at one state: `[conditions (max over modes) | gaps (one per
/// contact) | user events]`, with the buffers they need.
struct EventFns<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    forces: ForceSolver,
    q: OVector<f64, M::Q>,
    u: OVector<f64, M::U>,
    xdot: OVector<f64, M::X>,
    gap_off: usize,
    ev_off: usize,
    len: usize,
}

impl<M: Model> EventFns<M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    fn new(model: &M, options: ForceOptions) -> Self {
        let info = model.info();
        let d = model.dims();
        let nc = info.modes.iter().map(|m| m.conditions.len()).max().unwrap_or(0);
        let gap_off = nc;
        let ev_off = gap_off + info.contacts.len();
        Self {
            forces: ForceSolver::new(model, options),
            q: OVector::zeros_generic(d.q, U1),
            u: OVector::zeros_generic(d.u, U1),
            xdot: OVector::zeros_generic(d.x, U1),
            gap_off,
            ev_off,
            len: ev_off + info.events.len(),
        }
    }

    /// Fills `out` at `(t, x)` in `mode`; returns whether `H` was of full column rank (always
    /// `true` for a mode without conditions). `reaction_current`: `rhs` was last evaluated at
    /// exactly this state (skips the reaction solve).
    #[allow(clippy::too_many_arguments)]
    fn eval(
        &mut self,
        model: &M,
        rhs: &mut ModeRhs<'_, M>,
        mode: usize,
        t: f64,
        x: &OVector<f64, M::X>,
        reaction_current: bool,
        out: &mut [f64],
    ) -> Result<bool, SimError> {
        let info = model.info();
        split_state(x, &mut self.q, &mut self.u);
        let nc = info.modes[mode].conditions.len();
        for v in out[..self.gap_off].iter_mut() {
            *v = 0.0;
        }
        let mut determinate = true;
        if nc > 0 {
            if !reaction_current {
                rhs.eval(t, x, &mut self.xdot)?;
            }
            let st = self.forces.solve(model, mode, t, &self.q, &self.u, rhs.solver.reaction()).map_err(|e| {
                SimError::NonFinite {
                    what: match e {
                        ForceError::NonFinite { quantity: "conditions" } => "reaction conditions",
                        ForceError::NonFinite { .. } => "reaction basis H",
                    },
                    at: StateReport::new(model, mode, t, &self.q, &self.u),
                }
            })?;
            determinate = st.determinate;
            out[..nc].copy_from_slice(self.forces.conditions());
        }
        model.gaps(t, &self.q, &mut out[self.gap_off..self.ev_off]);
        model.events(t, &self.q, &self.u, &mut out[self.ev_off..self.len]);
        Ok(determinate)
    }
}

/// Directions of the event functions for a step in `mode`.
fn set_directions(
    info: &crate::ModelInfo,
    mode: usize,
    conditions_checked: bool,
    armed: &[bool],
    gap_off: usize,
    ev_off: usize,
    dirs: &mut [Direction],
) {
    for d in dirs.iter_mut() {
        *d = Direction::Ignore;
    }
    if conditions_checked {
        for d in dirs[..info.modes[mode].conditions.len()].iter_mut() {
            *d = Direction::Falling;
        }
    }
    for (c, &a) in armed.iter().enumerate() {
        if a {
            dirs[gap_off + c] = Direction::Falling;
        }
    }
    for d in dirs[ev_off..ev_off + info.events.len()].iter_mut() {
        *d = Direction::Either;
    }
}

/// The target mode of releasing the contact of condition `cond` of `mode`.
fn release_of(info: &crate::ModelInfo, mode: usize, cond: usize) -> Result<(usize, usize, usize), SimError> {
    let mi = &info.modes[mode];
    let reaction = mi.conditions[cond];
    let contact = info.reactions[reaction].contact;
    let target = mi.releases.iter().find(|(c, _)| *c == contact).map(|&(_, m)| m).ok_or_else(|| {
        SimError::InvalidInput(format!(
            "mode '{}' has no release for contact '{}'",
            mi.name,
            info.contacts.get(contact).map_or("?", |c| c.name)
        ))
    })?;
    Ok((reaction, contact, target))
}

/// Simulates from consistent initial values in `options.mode` at `t0` to `t_end`, switching modes
/// when unilateral conditions fail (SPEC §5).
///
/// `observer(t, mode, q, u)` is called at the start of every segment (at `t0`, and at every
/// switch, in the new mode), then after every accepted step, or with [`SimOptions::sample`] at
/// `t0 + k·sample` (dense output) and `t_end`. A step that contains an event which ends the segment
/// (a release, a re-contact, a stopping user event) is reported at the event time instead of its
/// end, so the event time is reported once before the switch (old mode) and once after (new mode).
/// The observer may stop the run.
///
/// After every accepted step the event functions are evaluated: the mode's unilateral conditions
/// (from the minimum-norm physical reactions, only where `H` has full column rank; otherwise
/// [`Summary::indeterminate`] is set and no release is based on them), the gaps of the contacts that
/// are not active in the mode (once armed, see [`SimOptions::gap_tol`]) and the user events. The
/// earliest crossing is located on the dense output ([`EventLocator`]); a release continues, with a
/// fresh integrator, from the interpolated state at the crossing in the target mode of
/// [`ModeInfo::releases`](crate::ModeInfo) (or stops, with `switch = false`); a re-contact stops.
pub fn simulate<M, O>(model: &M, options: &SimOptions, mut observer: O) -> Result<Summary<M>, SimError>
where
    M: Model,
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    O: FnMut(f64, usize, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
{
    let start = Instant::now();
    let info = model.info();
    let mut mode = options.mode;
    let mode_name = info.modes.get(mode).map(|m| m.name).ok_or_else(|| {
        SimError::InvalidInput(format!("mode index {mode} out of range ({} modes)", info.modes.len()))
    })?;
    if let Some(s) = options.sample {
        if !(s > 0.0 && s.is_finite()) {
            return Err(SimError::InvalidInput(format!("sample interval must be positive, got {s}")));
        }
    }
    let (t0, t_end) = (options.t0, options.t_end);
    if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
        return Err(SimError::InvalidInput(format!("need finite t0 <= t_end, got {t0}, {t_end}")));
    }

    let init = consistent_initial_values(model, mode, t0, &options.init)?;
    let d = model.dims();
    let mut x_seg = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    join_state(&init.q, &init.u, &mut x_seg);
    let mut t_seg = t0;

    let mut consistency = ConsistencyCheck { tol_rel: options.reaction.consistency_tol_rel, max: 0.0, max_rel: 0.0, failed: None };
    let mut mon = Monitor::<M>::new(model);
    let mut fns = EventFns::<M>::new(model, options.forces);
    let nf = fns.len;
    let (gap_off, ev_off) = (fns.gap_off, fns.ev_off);
    let mut locator = EventLocator::new(nf, options.locate);
    let mut g_old = vec![0.0; nf];
    let mut g_new = vec![0.0; nf];
    let mut g_from = vec![0.0; nf];
    let mut dirs = vec![Direction::Ignore; nf];
    let mut armed = vec![false; info.contacts.len()];
    let mut xb = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    let mut xdot = OVector::<f64, M::X>::zeros_generic(d.x, U1);

    let mut events: Vec<Event> = Vec::new();
    let mut stop_event = None;
    let mut indeterminate = false;
    let mut segments = 0usize;
    let mut stats = crate::integrate::IntegrationStats::default();
    let (mut min_rank, mut max_rank) = (usize::MAX, 0usize);
    let mut stopped = false;
    let mut last_reported: Option<f64> = None;
    let mut k_sample = 1usize;
    let span = t_end - t0;
    let mut immediate_switches = 0usize;
    let mut first = true;

    let mut x_event = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    let mut t_event: Option<f64> = None;
    #[allow(clippy::too_many_arguments)]
    let push_event = |events: &mut Vec<Event>,
                      kind: EventKind,
                      name: &'static str,
                      reaction: Option<&'static str>,
                      from_mode: usize,
                      to_mode: usize,
                      t: f64,
                      q: &OVector<f64, M::Q>,
                      u: &OVector<f64, M::U>| {
        events.push(Event { t, kind, name, reaction, from_mode, to_mode, q: q.as_slice().to_vec(), u: u.as_slice().to_vec() });
    };

    loop {
        segments += 1;
        let mut rhs = ModeRhs::new(model, mode, options.reaction);
        // Consistency at the segment start. At t0 the state is exactly on the manifold after
        // initialization, so a failure is a contradiction in the model's constraints, not drift;
        // after a release it is the drift tolerance (the tolerance is relaxed after this check).
        rhs.eval(t_seg, &x_seg, &mut xdot)?;
        if let Some(st) = rhs.last {
            if consistency.record(st) {
                return Err(SimError::Reaction {
                    error: ReactionError::Inconsistent { residual: st.residual, relative: st.residual_rel, rank: st.rank, rows: st.rows },
                    at: StateReport::from_state(model, mode, t_seg, &x_seg),
                });
            }
        }
        if first {
            // Along the motion, redundant constraints are consistent only up to the drift off the
            // constraint manifold, which the integration tolerance controls: measured on the seed's
            // S1 (8 rows, rank 5) over 30 s, max |Gλ − c|/|c| ≈ 5·rtol … 20·rtol for rtol = 1e-6 …
            // 1e-10. A factor 1e3 leaves room for long runs; a contradiction gives O(1).
            consistency.tol_rel = consistency.tol_rel.max(CONSISTENCY_DRIFT_FACTOR * options.rtol);
        }
        split_state(&x_seg, &mut mon.q, &mut mon.u);
        mon.track(model, mode, t_seg);

        // Event functions at the segment start.
        let nc = info.modes[mode].conditions.len();
        let det_start = fns.eval(model, &mut rhs, mode, t_seg, &x_seg, true, &mut g_old)?;
        if nc > 0 && !det_start {
            indeterminate = true;
        }
        if nc > 0 && det_start {
            // A condition already failing (beyond round-off) releases at once.
            let scale = 1.0 + fns.forces.x().iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let tol = options.condition_tol * scale;
            let worst = (0..nc).min_by(|&a, &b| g_old[a].total_cmp(&g_old[b])).filter(|&i| g_old[i] < -tol);
            if let Some(i) = worst {
                let (reaction, contact, target) = release_of(info, mode, i)?;
                push_event(
                    &mut events,
                    EventKind::Release,
                    info.contacts[contact].name,
                    Some(info.reactions[reaction].name),
                    mode,
                    target,
                    t_seg,
                    &mon.q,
                    &mon.u,
                );
                immediate_switches += 1;
                if options.switch && immediate_switches <= info.modes.len() {
                    mode = target;
                    continue;
                }
                stop_event = Some(events.len() - 1);
                if last_reported != Some(t_seg) {
                    observer(t_seg, mode, &mon.q, &mon.u);
                }
                break;
            }
            // Within round-off of the limit: holding, at 0.
            for v in g_old[..nc].iter_mut() {
                if *v < 0.0 {
                    *v = 0.0;
                }
            }
        }
        first = false;
        immediate_switches = 0;
        let mut det_old = det_start;
        for (c, a) in armed.iter_mut().enumerate() {
            let contact = &info.contacts[c];
            *a = contact.has_gap && !contact_active(info, mode, c) && g_old[gap_off + c] > options.gap_tol;
        }

        if observer(t_seg, mode, &mon.q, &mon.u) == Control::Stop {
            stopped = true;
            break;
        }
        last_reported = Some(t_seg);

        let mut dopri = Dopri5::new(
            d.x,
            Dopri5Options {
                rtol: options.rtol,
                atol: options.atol,
                h0: options.dt,
                max_steps: options.max_steps.saturating_sub(stats.accepted + stats.rejected),
                ..Dopri5Options::default()
            },
        );
        let rhs = std::cell::RefCell::new(rhs);
        let mut failure: Option<SimError> = None;
        // (t, state, target) of a release to switch at.
        let mut pending: Option<(f64, usize)> = None;
        let mut observer_stop = false;
        let seg_mode = mode;
        let result = dopri.integrate(
            t_seg,
            &x_seg,
            t_end,
            |t, x, xd| rhs.borrow_mut().eval(t, x, xd),
            |step| {
                // The last evaluation of a Dormand–Prince step (FSAL) is at the accepted state.
                if let Some(st) = rhs.borrow().last {
                    if consistency.record(st) {
                        consistency.failed = Some((step.t_new, st));
                        return Control::Stop;
                    }
                }
                split_state(step.x_new, &mut mon.q, &mut mon.u);
                mon.track(model, seg_mode, step.t_new);

                // Event functions at the new state.
                let det_new = match fns.eval(model, &mut rhs.borrow_mut(), seg_mode, step.t_new, step.x_new, true, &mut g_new) {
                    Ok(det) => det,
                    Err(e) => {
                        failure = Some(e);
                        return Control::Stop;
                    }
                };
                if nc > 0 && !det_new {
                    indeterminate = true;
                }
                set_directions(info, seg_mode, nc > 0 && det_old && det_new, &armed, gap_off, ev_off, &mut dirs);
                let mut t_from = step.t_old;
                g_from.copy_from_slice(&g_old);
                let mut stop_at: Option<f64> = None;
                loop {
                    let found = locator.locate(t_from, step.t_new, &g_from, &g_new, &dirs, |tau, g| {
                        step.interpolate(tau, &mut xb);
                        fns.eval(model, &mut rhs.borrow_mut(), seg_mode, tau, &xb, false, g).map(|_| ())
                    });
                    let crossing = match found {
                        Ok(Some(c)) => c,
                        Ok(None) => break,
                        Err(e) => {
                            failure = Some(match e {
                                LocateError::Eval(e) => e,
                                LocateError::NonFinite { t, .. } => {
                                    step.interpolate(t, &mut xb);
                                    SimError::NonFinite { what: "event function", at: StateReport::from_state(model, seg_mode, t, &xb) }
                                }
                                LocateError::InvalidInput(s) => SimError::InvalidInput(s.to_string()),
                            });
                            return Control::Stop;
                        }
                    };
                    let te = crossing.t;
                    step.interpolate(te, &mut xb);
                    let mut qe = mon.q.clone();
                    let mut ue = mon.u.clone();
                    split_state(&xb, &mut qe, &mut ue);
                    let i = crossing.index;
                    if i < gap_off {
                        let (reaction, contact, target) = match release_of(info, seg_mode, i) {
                            Ok(r) => r,
                            Err(e) => {
                                failure = Some(e);
                                return Control::Stop;
                            }
                        };
                        push_event(
                            &mut events,
                            EventKind::Release,
                            info.contacts[contact].name,
                            Some(info.reactions[reaction].name),
                            seg_mode,
                            target,
                            te,
                            &qe,
                            &ue,
                        );
                        if options.switch {
                            pending = Some((te, target));
                        } else {
                            stop_event = Some(events.len() - 1);
                        }
                        stop_at = Some(te);
                        break;
                    } else if i < ev_off {
                        let c = i - gap_off;
                        push_event(&mut events, EventKind::Contact, info.contacts[c].name, None, seg_mode, seg_mode, te, &qe, &ue);
                        stop_event = Some(events.len() - 1);
                        stop_at = Some(te);
                        break;
                    } else {
                        let e = &info.events[i - ev_off];
                        push_event(&mut events, EventKind::User, e.name, None, seg_mode, seg_mode, te, &qe, &ue);
                        if e.stop {
                            stop_event = Some(events.len() - 1);
                            stop_at = Some(te);
                            break;
                        }
                        // Go on looking for later crossings in the rest of the step.
                        t_from = te;
                        g_from.copy_from_slice(locator.values_after());
                    }
                }

                // Observer.
                let t_report = stop_at.unwrap_or(step.t_new);
                if let Some(dt) = options.sample {
                    loop {
                        let ts = t0 + k_sample as f64 * dt;
                        // t_end itself is reported after the integration, exactly once; an event
                        // time that ends the segment is reported below.
                        let beyond = if stop_at.is_some() { ts >= t_report } else { ts > t_report };
                        if beyond || ts >= t_end - 1e-12 * span {
                            break;
                        }
                        step.interpolate(ts, &mut mon.x);
                        split_state(&mon.x, &mut mon.q, &mut mon.u);
                        k_sample += 1;
                        if observer(ts, seg_mode, &mon.q, &mon.u) == Control::Stop {
                            observer_stop = true;
                            return Control::Stop;
                        }
                    }
                }
                if let Some(te) = stop_at {
                    step.interpolate(te, &mut mon.x);
                    x_event.copy_from(&mon.x);
                    t_event = Some(te);
                    split_state(&mon.x, &mut mon.q, &mut mon.u);
                    mon.track(model, seg_mode, te);
                    if observer(te, seg_mode, &mon.q, &mon.u) == Control::Stop {
                        observer_stop = true;
                    }
                    last_reported = Some(te);
                    // Skip the samples at or before the event in the next segment.
                    if let Some(dt) = options.sample {
                        while t0 + k_sample as f64 * dt <= te {
                            k_sample += 1;
                        }
                    }
                    return Control::Stop;
                }
                if options.sample.is_none() {
                    last_reported = Some(step.t_new);
                    if observer(step.t_new, seg_mode, &mon.q, &mon.u) == Control::Stop {
                        observer_stop = true;
                        return Control::Stop;
                    }
                }
                // Arm the gaps that have opened.
                for (c, a) in armed.iter_mut().enumerate() {
                    let contact = &info.contacts[c];
                    if !*a && contact.has_gap && !contact_active(info, seg_mode, c) && g_new[gap_off + c] > options.gap_tol {
                        *a = true;
                    }
                }
                std::mem::swap(&mut g_old, &mut g_new);
                det_old = det_new;
                Control::Continue
            },
        );
        let rhs = rhs.into_inner();
        if rhs.min_rank != usize::MAX {
            min_rank = min_rank.min(rhs.min_rank);
            max_rank = max_rank.max(rhs.max_rank);
        }
        let outcome = match result {
            Ok(outcome) => outcome,
            Err(e) => {
                let (t, x) = (dopri.t(), dopri.state());
                let used = stats.accepted + stats.rejected;
                return Err(match e {
                    IntegrateError::Rhs(e) => e,
                    IntegrateError::StepSizeUnderflow { h, .. } => {
                        SimError::StepSizeUnderflow { h, at: StateReport::from_state(model, mode, t, x) }
                    }
                    IntegrateError::TooManySteps { steps, .. } => {
                        SimError::TooManySteps { steps: steps + used, at: StateReport::from_state(model, mode, t, x) }
                    }
                    IntegrateError::NonFinite { .. } => {
                        SimError::NonFinite { what: "state", at: StateReport::from_state(model, mode, t, x) }
                    }
                    IntegrateError::InvalidInput(s) => SimError::InvalidInput(s.to_string()),
                });
            }
        };
        stats.accepted += outcome.stats.accepted;
        stats.rejected += outcome.stats.rejected;
        stats.rhs_evals += outcome.stats.rhs_evals;
        if let Some(e) = failure {
            return Err(e);
        }
        if let Some((t, st)) = consistency.failed {
            return Err(SimError::Reaction {
                error: ReactionError::Inconsistent { residual: st.residual, relative: st.residual_rel, rank: st.rank, rows: st.rows },
                at: StateReport::from_state(model, mode, t, dopri.state()),
            });
        }
        if observer_stop {
            stopped = true;
        }
        match pending {
            Some((te, target)) if !stopped => {
                // The state at the crossing, in the reduced mode.
                x_seg.copy_from(&x_event);
                t_event = None;
                t_seg = te;
                mode = target;
                continue;
            }
            _ => {}
        }
        if stop_event.is_some() || stopped {
            if let Some(te) = t_event {
                // Ended at an event: the state at the crossing.
                t_seg = te;
                x_seg.copy_from(&x_event);
            } else {
                t_seg = outcome.t;
                x_seg.copy_from(dopri.state());
            }
            break;
        }
        // Reached t_end.
        t_seg = outcome.t;
        x_seg.copy_from(dopri.state());
        if options.sample.is_some() && last_reported != Some(t_seg) {
            split_state(&x_seg, &mut mon.q, &mut mon.u);
            observer(t_seg, mode, &mon.q, &mon.u);
        }
        break;
    }
    let mut q = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
    let mut u = OVector::<f64, M::U>::zeros_generic(d.u, U1);
    split_state(&x_seg, &mut q, &mut u);
    let (min_rank, max_rank) = if min_rank == usize::MAX { (0, 0) } else { (min_rank, max_rank) };
    Ok(Summary {
        mode: mode_name,
        final_mode: mode,
        final_mode_name: info.modes[mode].name,
        events,
        stop_event,
        indeterminate,
        segments,
        steps: stats.accepted,
        rejected: stats.rejected,
        rhs_evals: stats.rhs_evals,
        wall_s: start.elapsed().as_secs_f64(),
        t: t_seg,
        q,
        u,
        stopped,
        max_constraint_residual: mon.max,
        max_consistency_residual: consistency.max,
        max_consistency_residual_rel: consistency.max_rel,
        min_rank,
        max_rank,
        init,
    })
}

/// Everything about the reaction at one state, as plain dynamic matrices (allocates; for tests and
/// reports, not for the hot path).
#[derive(Clone, Debug, PartialEq)]
pub struct ReactionReport {
    /// `A` (`rows × n`).
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
    pub mass: DMatrix<f64>,
    pub force: DVector<f64>,
    /// A basic solution `λ` (not unique when rank-deficient).
    pub lambda: DVector<f64>,
    /// The generalized reaction `A'λ` (unique).
    pub reaction: DVector<f64>,
    pub udot: DVector<f64>,
    pub rows: usize,
    pub rank: usize,
    /// `|G λ − c|` and relative to `|c|`.
    pub residual: f64,
    pub residual_rel: f64,
}

/// The reaction at `(t, q, u)` in `mode`, with default [`ReactionOptions`].
pub fn evaluate_reaction<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
) -> Result<ReactionReport, ReactionError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    evaluate_reaction_with(model, mode, t, q, u, &ReactionOptions::default())
}

/// [`evaluate_reaction`] with explicit options.
pub fn evaluate_reaction_with<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
    options: &ReactionOptions,
) -> Result<ReactionReport, ReactionError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let d = model.dims();
    let n = d.u.value();
    let mut mass = OMatrix::<f64, M::U, M::U>::zeros_generic(d.u, d.u);
    let mut force = OVector::<f64, M::U>::zeros_generic(d.u, U1);
    let mut a = OMatrix::<f64, M::C, M::U>::zeros_generic(d.c, d.u);
    let mut b = OVector::<f64, M::C>::zeros_generic(d.c, U1);
    model.mass(t, q, &mut mass);
    model.force(t, q, u, &mut force);
    let m = model.constraint_accel(mode, t, q, u, &mut a, &mut b);
    let mut solver = ReactionSolver::new(d.u, d.c, *options);
    let stats = solver.solve(m, &mass, &force, &a, &b)?;
    Ok(ReactionReport {
        a: DMatrix::from_fn(m, n, |i, j| a[(i, j)]),
        b: DVector::from_fn(m, |i, _| b[i]),
        mass: DMatrix::from_fn(n, n, |i, j| mass[(i, j)]),
        force: DVector::from_fn(n, |i, _| force[i]),
        lambda: DVector::from_fn(m, |i, _| solver.lambda()[i]),
        reaction: DVector::from_fn(n, |i, _| solver.reaction()[i]),
        udot: DVector::from_fn(n, |i, _| solver.udot()[i]),
        rows: m,
        rank: stats.rank,
        residual: stats.residual,
        residual_rel: stats.residual_rel,
    })
}
