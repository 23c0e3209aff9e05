//! The motion in one mode: consistent initial values, then `ẋ = (q̇, u̇)` with `u̇` from the
//! reaction formula, integrated by Dormand–Prince 5(4), with constraint drift tracked after every
//! accepted step.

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
    pub mode: &'static str,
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
    /// Maxima over the initial state and every accepted step.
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

/// Simulates `mode` from consistent initial values at `t0` to `t_end`; `observer(t, q, u)` is
/// called as described at [`SimOptions::sample`] and may stop the run.
pub fn simulate<M, O>(model: &M, options: &SimOptions, mut observer: O) -> Result<Summary<M>, SimError>
where
    M: Model,
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    O: FnMut(f64, &OVector<f64, M::Q>, &OVector<f64, M::U>) -> Control,
{
    let start = Instant::now();
    let info = model.info();
    let mode = options.mode;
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
    let mut x0 = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    join_state(&init.q, &init.u, &mut x0);

    let rhs = std::cell::RefCell::new(ModeRhs::new(model, mode, options.reaction));
    // Consistency at the initial state (exactly on the manifold after initialization): a failure
    // here is a contradiction in the model's constraints, not drift.
    let mut consistency = ConsistencyCheck { tol_rel: options.reaction.consistency_tol_rel, max: 0.0, max_rel: 0.0, failed: None };
    {
        let mut xdot = OVector::<f64, M::X>::zeros_generic(d.x, U1);
        rhs.borrow_mut().eval(t0, &x0, &mut xdot)?;
        if let Some(st) = rhs.borrow().last {
            if consistency.record(st) {
                return Err(SimError::Reaction {
                    error: ReactionError::Inconsistent { residual: st.residual, relative: st.residual_rel, rank: st.rank, rows: st.rows },
                    at: StateReport::new(model, mode, t0, &init.q, &init.u),
                });
            }
        }
    }
    // Along the motion, redundant constraints are consistent only up to the drift off the
    // constraint manifold, which the integration tolerance controls: measured on the seed's S1
    // (8 rows, rank 5) over 30 s, max |Gλ − c|/|c| ≈ 5·rtol … 20·rtol for rtol = 1e-6 … 1e-10.
    // A factor 1e3 leaves room for long runs; a contradiction among the constraints gives O(1).
    consistency.tol_rel = consistency.tol_rel.max(CONSISTENCY_DRIFT_FACTOR * options.rtol);
    let mut mon = Monitor::<M>::new(model);
    mon.q.copy_from(&init.q);
    mon.u.copy_from(&init.u);
    mon.track(model, mode, t0);

    let mut dopri = Dopri5::new(
        d.x,
        Dopri5Options {
            rtol: options.rtol,
            atol: options.atol,
            h0: options.dt,
            max_steps: options.max_steps,
            ..Dopri5Options::default()
        },
    );

    let mut stopped = observer(t0, &init.q, &init.u) == Control::Stop;
    let mut t_final = t0;
    let mut x_final = x0.clone();
    let mut stats = Default::default();
    if !stopped {
        let span = t_end - t0;
        let mut k_sample = 1usize;
        let result = dopri.integrate(
            t0,
            &x0,
            t_end,
            |t, x, xdot| rhs.borrow_mut().eval(t, x, xdot),
            |step| {
                // The last evaluation of a Dormand–Prince step (FSAL) is at the accepted state.
                if let Some(st) = rhs.borrow().last {
                    if consistency.record(st) {
                        consistency.failed = Some((step.t_new, st));
                        return Control::Stop;
                    }
                }
                split_state(step.x_new, &mut mon.q, &mut mon.u);
                mon.track(model, mode, step.t_new);
                match options.sample {
                    None => observer(step.t_new, &mon.q, &mon.u),
                    Some(dt) => {
                        loop {
                            let ts = t0 + k_sample as f64 * dt;
                            // t_end itself is reported after the integration, exactly once.
                            if ts > step.t_new || ts >= t_end - 1e-12 * span {
                                break;
                            }
                            step.interpolate(ts, &mut mon.x);
                            split_state(&mon.x, &mut mon.q, &mut mon.u);
                            k_sample += 1;
                            if observer(ts, &mon.q, &mon.u) == Control::Stop {
                                return Control::Stop;
                            }
                        }
                        Control::Continue
                    }
                }
            },
        );
        match result {
            Ok(outcome) => {
                stopped = outcome.stopped;
                t_final = outcome.t;
                stats = outcome.stats;
                x_final.copy_from(dopri.state());
            }
            Err(e) => {
                let (t, x) = (dopri.t(), dopri.state());
                return Err(match e {
                    IntegrateError::Rhs(e) => e,
                    IntegrateError::StepSizeUnderflow { h, .. } => {
                        SimError::StepSizeUnderflow { h, at: StateReport::from_state(model, mode, t, x) }
                    }
                    IntegrateError::TooManySteps { steps, .. } => {
                        SimError::TooManySteps { steps, at: StateReport::from_state(model, mode, t, x) }
                    }
                    IntegrateError::NonFinite { .. } => {
                        SimError::NonFinite { what: "state", at: StateReport::from_state(model, mode, t, x) }
                    }
                    IntegrateError::InvalidInput(s) => SimError::InvalidInput(s.to_string()),
                });
            }
        }
    }
    let mut q = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
    let mut u = OVector::<f64, M::U>::zeros_generic(d.u, U1);
    split_state(&x_final, &mut q, &mut u);
    if let Some((t, st)) = consistency.failed {
        return Err(SimError::Reaction {
            error: ReactionError::Inconsistent { residual: st.residual, relative: st.residual_rel, rank: st.rank, rows: st.rows },
            at: StateReport::new(model, mode, t, &q, &u),
        });
    }
    let rhs = rhs.into_inner();
    if !stopped && options.sample.is_some() && t_final > t0 {
        observer(t_final, &q, &u);
    }
    let (min_rank, max_rank) = if rhs.min_rank == usize::MAX { (0, 0) } else { (rhs.min_rank, rhs.max_rank) };
    Ok(Summary {
        mode: mode_name,
        steps: stats.accepted,
        rejected: stats.rejected,
        rhs_evals: stats.rhs_evals,
        wall_s: start.elapsed().as_secs_f64(),
        t: t_final,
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
