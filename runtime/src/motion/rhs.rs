//! The right-hand side `ẋ = (q̇, u̇)` of one mode ([`ModeRhs`]), `u̇` from the reaction formula, and
//! the check that redundant constraints stay consistent along the motion ([`ConsistencyCheck`]).

use super::error::{SimError, StateReport};
use super::state::{join_state, split_state};
use crate::model::{Model, ModelAllocator, ReactionInputs};
use crate::reaction::kernel::KernelContext;
use crate::reaction::{ReactionOptions, ReactionSolver, ReactionStats};
use nalgebra::{DefaultAllocator, OVector, U1};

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
    /// `M`, `F`, `A`, `b` for `solver`, in the packed forms where the model has them.
    pub inputs: ReactionInputs<M>,
    pub solver: ReactionSolver<M::U, M::C>,
    /// Use the model's build-time reaction kernel ([`Model::kernel_accel`]) where it has one
    /// (default `true`); `false` always uses `solver`.
    pub use_kernel: bool,
    kernel: KernelContext,
    kernel_udot: OVector<f64, M::U>,
    kernel_reaction: OVector<f64, M::U>,
    /// Whether the last successful `eval` went through the reaction kernel.
    last_kernel: bool,
    /// Baumgarte gains `(α, β)` ([`crate::stabilization`]); the build-time kernel is not used then,
    /// since it forms `b` itself.
    baumgarte: Option<(f64, f64)>,
    position_row: Vec<Option<usize>>,
    phi: OVector<f64, M::C>,
    r: OVector<f64, M::C>,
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
    /// `eval` never rejects them for inconsistency. [`simulate`](crate::simulate()) checks `last`
    /// at the initial state and at every accepted state instead, against
    /// `options.consistency_tol_rel`.
    pub fn new(model: &'m M, mode: usize, options: ReactionOptions) -> Self {
        let d = model.dims();
        let options = ReactionOptions { consistency_tol_rel: f64::INFINITY, ..options };
        Self {
            model,
            mode,
            q: OVector::zeros_generic(d.q, U1),
            u: OVector::zeros_generic(d.u, U1),
            qdot: OVector::zeros_generic(d.q, U1),
            inputs: ReactionInputs::new(model, mode),
            solver: ReactionSolver::for_model(model, options),
            use_kernel: true,
            kernel: KernelContext::new(options),
            kernel_udot: OVector::zeros_generic(d.u, U1),
            kernel_reaction: OVector::zeros_generic(d.u, U1),
            last_kernel: false,
            baumgarte: None,
            position_row: crate::projection::position_rows(model.info(), mode),
            phi: OVector::zeros_generic(d.c, U1),
            r: OVector::zeros_generic(d.c, U1),
            min_rank: usize::MAX,
            max_rank: 0,
            last: None,
        }
    }

    /// With Baumgarte stabilization: `A u̇ = b − 2α r − β² φ` on position rows, `b − α r` on
    /// velocity rows.
    pub fn with_baumgarte(mut self, alpha: f64, beta: f64) -> Self {
        self.baumgarte = Some((alpha, beta));
        self
    }

    /// `xdot = f(t, x)`. Allocation-free except when reporting an error.
    pub fn eval(
        &mut self,
        t: f64,
        x: &OVector<f64, M::X>,
        xdot: &mut OVector<f64, M::X>,
    ) -> Result<(), SimError> {
        let model = self.model;
        split_state(x, &mut self.q, &mut self.u);
        if !x.iter().all(|v| v.is_finite()) {
            return Err(SimError::NonFinite {
                what: "state",
                at: StateReport::new(model, self.mode, t, &self.q, &self.u),
            });
        }
        model.rates(t, &self.q, &self.u, &mut self.qdot);
        // The build-time kernel where there is one; on any failure the generic solve below runs
        // too, so that the error names the quantity at fault (`M`, `F`, `A`, `b`) as it would
        // without the kernel.
        let kernel = if self.use_kernel
            && self.baumgarte.is_none()
            && model.info().modes[self.mode].kernel
        {
            self.kernel.options = self.solver.options;
            let q = &self.q;
            match model.kernel_accel(
                self.mode,
                t,
                q,
                &self.u,
                &mut self.kernel,
                &mut self.kernel_udot,
                &mut self.kernel_reaction,
            ) {
                Some(Ok(stats)) => Some(stats),
                _ => None,
            }
        } else {
            None
        };
        self.last_kernel = kernel.is_some();
        let stats = match kernel {
            Some(stats) => stats,
            None => self.generic_solve(t)?,
        };
        self.min_rank = self.min_rank.min(stats.rank);
        self.max_rank = self.max_rank.max(stats.rank);
        self.last = Some(stats);
        let udot = if self.last_kernel { &self.kernel_udot } else { self.solver.udot() };
        join_state(&self.qdot, udot, xdot);
        if !xdot.iter().all(|v| v.is_finite()) {
            return Err(SimError::NonFinite {
                what: "derivative",
                at: StateReport::new(model, self.mode, t, &self.q, &self.u),
            });
        }
        Ok(())
    }

    /// `M`, `F`, `A`, `b` evaluated, then [`ReactionSolver::solve_from`].
    fn generic_solve(&mut self, t: f64) -> Result<ReactionStats, SimError> {
        let model = self.model;
        let m = self.inputs.evaluate(model, t, &self.q, &self.u);
        if let Some((alpha, beta)) = self.baumgarte {
            model.position_residual(self.mode, t, &self.q, &mut self.phi);
            model.velocity_residual(self.mode, t, &self.q, &self.u, &mut self.r);
            crate::stabilization::baumgarte_correct(
                alpha,
                beta,
                &self.position_row,
                &self.phi,
                &self.r,
                m,
                self.inputs.b_mut(),
            );
        }
        self.inputs.solve(model, &mut self.solver).map_err(|error| SimError::Reaction {
            error,
            at: StateReport::new(model, self.mode, t, &self.q, &self.u),
        })
    }

    /// `u̇` of the last successful [`eval`](Self::eval).
    pub fn udot(&self) -> &OVector<f64, M::U> {
        if self.last_kernel {
            &self.kernel_udot
        } else {
            self.solver.udot()
        }
    }

    /// The generalized reaction `A'λ` of the last successful [`eval`](Self::eval).
    pub fn reaction(&self) -> &OVector<f64, M::U> {
        if self.last_kernel {
            &self.kernel_reaction
        } else {
            self.solver.reaction()
        }
    }

    /// `λ` of the last successful [`eval`](Self::eval), its rows of the mode (`None` where the
    /// kernel does not keep it: more than `REMEMBERED_ROWS` rows).
    pub fn lambda(&self) -> Option<&[f64]> {
        if self.last_kernel {
            self.kernel.lambda()
        } else {
            let rows = self.last.map_or(0, |st| st.rows);
            Some(&self.solver.lambda().as_slice()[..rows])
        }
    }

    /// Evaluations whose reaction solve kept a pivot below the rank tolerance because dropping it
    /// would have left the constraints inconsistent (nearly dependent constraint gradients).
    pub fn near_singular_solves(&self) -> usize {
        self.solver.near_singular + self.kernel.near_singular
    }

    /// Whether the last successful `eval` used the build-time kernel.
    pub fn used_kernel(&self) -> bool {
        self.last_kernel
    }
}

/// Along the motion, `|Gλ − c|/|c|` may reach `CONSISTENCY_DRIFT_FACTOR · rtol` before the run is
/// stopped as inconsistent (see [`simulate`](crate::simulate())).
pub const CONSISTENCY_DRIFT_FACTOR: f64 = 1e3;

/// Along the motion, the constraint accelerations may be wrong by at most this much relative to
/// the right-hand side `|ĉ|` (see [`ReactionStats::residual_rhs_rel`]) before the run fails.
/// Consistent solves stay far below it: at default tolerances without projection, the seed's S1
/// reaches 2.0e-10 and S2 2.8e-10 over t = 0..10, drift included (`mechgen run sphere_skew_lines
/// --mode S1 --stabilization none`, 2026-12-16);
/// a solve near a singular configuration that keeps a nearly dependent row with a drifted `c` gives
/// O(1) (the redundant parallelogram through its horizontal: 18.2 against |c| ≈ 10).
pub const CONSISTENCY_RHS_TOL: f64 = 1e-3;

/// The consistency residual `|G λ − c|` at the initial and accepted states.
pub(crate) struct ConsistencyCheck {
    /// Bound on the backward error: the options' at `t0`, relaxed by
    /// [`CONSISTENCY_DRIFT_FACTOR`]` · rtol` after that.
    pub(crate) tol_rel: f64,
    pub(crate) max: f64,
    pub(crate) max_rel: f64,
    /// Largest [`ReactionStats::residual_rhs_rel`], bounded by [`CONSISTENCY_RHS_TOL`].
    pub(crate) max_rhs_rel: f64,
    /// The accepted state `(t, stats)` beyond the bound, seen inside the integrator's step
    /// callback; the run stops there with an error.
    pub(crate) failed: Option<(f64, ReactionStats)>,
}

impl ConsistencyCheck {
    /// Records `st`; `true` if it exceeds the tolerance.
    pub(crate) fn record(&mut self, st: ReactionStats) -> bool {
        self.max = self.max.max(st.residual());
        self.max_rel = self.max_rel.max(st.residual_rel());
        let rhs_rel = st.residual_rhs_rel();
        self.max_rhs_rel = self.max_rhs_rel.max(rhs_rel);
        !(st.residual_rel() <= self.tol_rel && rhs_rel <= CONSISTENCY_RHS_TOL)
    }
}
