//! The integration of one segment: a fresh integrator of the run's method, called with the
//! mode's right-hand side, and after every accepted step the segment's observer
//! ([`SegmentObserver`]): the projection onto the constraint manifold where the run asks for
//! one, then the checks of the monitor.

use super::monitor::{Monitor, Observer, StepsOutcome};
use super::run::{inconsistent, Projections, Run, SegmentEnd};
use crate::defaults::RELATIVE_FLOOR;
use crate::integrate::{
    Control, Dop853, Dopri5, IntegrateError, IntegrationStats, Integrator, IntegratorOptions,
    Method, Radau5, Rk4, Step, StepObserver,
};
use crate::model::{Model, ModelAllocator};
use crate::motion::{join_state, ModeRhs, SimError, StateReport};
use crate::projection::{ManifoldProjection, ProjectionOptions};
use crate::reaction::ReactionStats;
use crate::stabilization::{Stabilization, AUTO_DRIFT_PROJECTION, AUTO_PROJECTION_TOL};
use nalgebra::{DefaultAllocator, Dim, OVector};
use std::cell::RefCell;
use std::cmp::Ordering;

impl<'a, M: Model> Run<'a, M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    /// Integrates the segment with a fresh integrator of `options.method`, then decides how it
    /// ended.
    pub(crate) fn integrate_segment(
        &mut self,
        rhs: ModeRhs<'a, M>,
        observer: &mut Observer<'_, M>,
    ) -> Result<SegmentEnd, SimError> {
        match self.options.method {
            Method::Rk4 => self.integrate_with::<Rk4<M::X>>(rhs, observer),
            Method::Dopri5 => self.integrate_with::<Dopri5<M::X>>(rhs, observer),
            Method::Dop853 => self.integrate_with::<Dop853<M::X>>(rhs, observer),
            Method::Radau5 => self.integrate_with::<Radau5<M::X>>(rhs, observer),
        }
    }

    /// The segment with integrator `I`: after every accepted step the projection (with
    /// [`Stabilization::Projection`]), then [`Monitor::accepted_step`].
    fn integrate_with<I>(
        &mut self,
        rhs: ModeRhs<'a, M>,
        observer: &mut Observer<'_, M>,
    ) -> Result<SegmentEnd, SimError>
    where
        I: Integrator<M::X>,
    {
        let options = self.options;
        let (model, mode) = (self.model, self.mode);
        // `atol = 0`: pure relative control, an absolute tolerance per group from the run's scale
        // (`SimOptions::atol`). A run that starts at rest has no velocity scale yet: the one its
        // accelerations give over its coordinates' size, `√(|u̇| · |q|)` (a pendulum's `√(g l)`),
        // stands in; the last floor keeps the tolerance positive for a run at rest at the origin.
        let (atol, atol_tail) = if options.atol == 0.0 {
            let (sq, su) = self.monitor.drift.scales();
            let nq = model.dims().q.value();
            let accel = self.xdot.as_slice()[nq..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let su = su.max((accel * sq).sqrt());
            let floor = |s: f64| options.rtol * RELATIVE_FLOOR * s.max(f64::MIN_POSITIVE.sqrt());
            (floor(sq), Some((nq, floor(su))))
        } else {
            (options.atol, None)
        };
        let mut integrator = I::new(
            model.dims().x,
            IntegratorOptions {
                rtol: options.rtol,
                atol,
                atol_tail,
                h0: options.dt,
                max_steps: options
                    .max_steps
                    .saturating_sub(self.totals.stats.accepted + self.totals.stats.rejected),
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
            projections: &mut self.totals.projections,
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
        self.totals.near_singular += rhs.near_singular_solves();
        if rhs.min_rank != usize::MAX {
            self.totals.min_rank = self.totals.min_rank.min(rhs.min_rank);
            self.totals.max_rank = self.totals.max_rank.max(rhs.max_rank);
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
        self.totals.stats.accepted += s.accepted;
        self.totals.stats.rejected += s.rejected;
        self.totals.stats.rhs_evals += s.rhs_evals;
        self.totals.stats.jacobians += s.jacobians;
        self.totals.stats.decompositions += s.decompositions;
    }

    /// The [`SimError`] of a failed integration, stopped at `(t, x)`.
    fn integration_failure(
        &self,
        e: IntegrateError<SimError>,
        t: f64,
        x: &OVector<f64, M::X>,
    ) -> SimError {
        let (model, mode) = (self.model, self.mode);
        let used = self.totals.stats.accepted + self.totals.stats.rejected;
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
}

/// What the integrator calls after an accepted step of a segment: the projection onto the
/// constraint manifold if there is one, then the checks and reports of [`Monitor`].
struct SegmentObserver<'r, 'a, M: Model>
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
    observer: &'r mut Observer<'r, M>,
    steps: &'r mut StepsOutcome,
}

impl<M: Model> StepObserver<M::X, SimError> for SegmentObserver<'_, '_, M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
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
            let drifted = m.drift.last_ratio > AUTO_DRIFT_PROJECTION;
            if !amplified && !drifted {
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
