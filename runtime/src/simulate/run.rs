//! The run across its segments ([`Run`]): the start of a segment (consistency, conditions
//! already failing, arming the gaps), its end (a release or an impact to switch at, a stop,
//! `t_end`), and the summary at the end of the run. Integrating a segment is in `integration.rs`,
//! what happens after each accepted step in `monitor.rs`.

use super::growth::Growth;
use super::monitor::{Monitor, Observer, Pending};
use super::options::SimOptions;
use super::summary::{EarlyStop, Event, EventKind, RunFigures, StopReason, Summary};
use crate::contact::closure::{self, Closure, GapState};
use crate::contact::release::{self, release_of};
use crate::init::InitialValues;
use crate::integrate::{Control, IntegrationStats};
use crate::model::{Model, ModelAllocator, ModelInfo};
use crate::motion::{
    join_state, split_state, ModeRhs, SimError, StateReport, CONSISTENCY_DRIFT_FACTOR,
};
use crate::projection::ProjectionStats;
use crate::reaction::{ReactionError, ReactionStats};
use crate::stabilization::Stabilization;
use nalgebra::{DefaultAllocator, OVector, U1};
use std::time::Instant;

/// How a segment ended.
pub(crate) enum SegmentEnd {
    /// A release with `switch`: the next segment starts in `Run::mode` at `(Run::t_seg, Run::x_seg)`.
    Switch,
    /// The run is over (`t_end`, a stopping event, the observer); `(Run::t_seg, Run::x_seg)` is
    /// the final state.
    Done,
}

/// The run across its segments.
pub(crate) struct Run<'a, M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub(crate) model: &'a M,
    pub(crate) info: &'static ModelInfo,
    pub(crate) options: &'a SimOptions,
    /// The mode of the current segment, and its start (at the end of the run: the final state).
    pub(crate) mode: usize,
    pub(crate) t_seg: f64,
    pub(crate) x_seg: OVector<f64, M::X>,
    /// Derivative at the segment start (only for the reaction solve there).
    pub(crate) xdot: OVector<f64, M::X>,
    /// No segment has got past its start yet (releases at `t0` only): the consistency tolerance is
    /// relaxed to the drift one after the check at the segment start.
    pub(crate) first: bool,
    /// Releases at a segment start in a row: a chain of them longer than the number of modes stops.
    pub(crate) immediate_switches: usize,
    /// Figures summed over the segments.
    pub(crate) totals: RunTotals,
    pub(crate) stopped: bool,
    /// The run stopped after a chain of releases at one instant ([`StopReason::ReleaseChain`]).
    pub(crate) release_chain: bool,
    /// The rank of `A` at the segment start.
    pub(crate) segment_rank: usize,
    /// The run ended at a closure the model has no mode for ([`StopReason::Unclosed`]).
    pub(crate) unclosed: bool,
    /// What the impacts so far leave for the next one.
    pub(crate) impacts: ImpactHistory,
    pub(crate) monitor: Monitor<'a, M>,
}

impl<'a, M: Model> Run<'a, M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub(crate) fn new(model: &'a M, options: &'a SimOptions, init: &InitialValues<M>) -> Self {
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
            totals: RunTotals {
                segments: 0,
                stats: IntegrationStats::default(),
                projections: Projections::default(),
                near_singular: 0,
                min_rank: usize::MAX,
                max_rank: 0,
            },
            stopped: false,
            release_chain: false,
            segment_rank: 0,
            unclosed: false,
            impacts: ImpactHistory {
                bounces: vec![0; model.info().contacts.len()],
                here: (f64::NAN, 0),
            },
            monitor: Monitor::new(model, options),
        }
    }

    /// One segment in `self.mode` from `(self.t_seg, self.x_seg)`.
    pub(crate) fn segment(
        &mut self,
        observer: &mut Observer<'_, M>,
    ) -> Result<SegmentEnd, SimError> {
        self.totals.segments += 1;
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
    fn begin_segment(
        &mut self,
        rhs: &mut ModeRhs<'a, M>,
        observer: &mut Observer<'_, M>,
    ) -> Result<Option<SegmentEnd>, SimError> {
        let (model, mode, t) = (self.model, self.mode, self.t_seg);
        self.check_consistency_at_start(rhs)?;
        let m = &mut self.monitor;
        m.set_state(&self.x_seg);
        m.drift.track(model, mode, t, &m.q, &m.u);
        m.drift.start_segment(model, mode, t, &m.q, &m.u);
        if self.totals.segments == 1 {
            m.invariants.start(model, t, &m.q, &m.u);
            m.growth = Growth::start(
                self.options,
                t,
                m.q.as_slice(),
                m.u.as_slice(),
                self.xdot.as_slice(),
            );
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
        m.arm_gaps(mode, t)?;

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
    fn release_at_start(
        &mut self,
        nc: usize,
        observer: &mut Observer<'_, M>,
    ) -> Result<Option<SegmentEnd>, SimError> {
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

    /// After the integration of a segment that ended at `t_end` (state `x_end`): switch at a
    /// `pending` release `(t, target)`, stop, or report `t_end`.
    pub(crate) fn end_segment(
        &mut self,
        pending: Option<Pending>,
        t_end: f64,
        x_end: &OVector<f64, M::X>,
        observer: &mut Observer<'_, M>,
    ) -> Result<SegmentEnd, SimError> {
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
        if self.impacts.here.0 == t {
            self.impacts.here.1 += 1;
        } else {
            self.impacts.here = (t, 1);
        }
        let m = &mut self.monitor;
        m.set_state(&self.x_seg);
        if self.impacts.here.1 > 2 * info.contacts.len() + info.modes.len() {
            return Err(SimError::Impact {
                contact: info.contacts[closure.contact].name,
                reason: format!("{} impacts in a row at one instant", self.impacts.here.1),
                at: StateReport::new(model, self.mode, t, &m.q, &m.u),
            });
        }
        let state = GapState {
            watched: &m.gaps.watched,
            margin: &m.gaps.margin,
            rate_tol: m.gaps.rate_tol,
            bounces: &self.impacts.bounces,
        };
        let resolved = closure::resolve(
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
                self.impacts.bounces[k] += 1;
            } else if r.impact.contacts.contains(&c.name) {
                self.impacts.bounces[k] = 0;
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

    /// The summary of a run that failed with `error`: the state it failed at as the final state
    /// (the segment's start where the error names none), and [`StopReason::Failed`].
    pub(crate) fn into_failed_summary(
        mut self,
        mode_name: &'static str,
        init: InitialValues<M>,
        start: Instant,
        error: &SimError,
    ) -> Summary<M> {
        if let Some(at) = error.state() {
            let (nq, nu) = (at.q.len(), at.u.len());
            if nq + nu == self.x_seg.len() {
                self.t_seg = at.t;
                for (i, (_, v)) in at.q.iter().chain(&at.u).enumerate() {
                    self.x_seg[i] = *v;
                }
            }
        }
        let mut summary = self.into_summary(mode_name, init, start);
        let reason = StopReason::Failed { class: error.class() };
        summary.figures.stopped_early = Some(EarlyStop { t: summary.figures.t, reason });
        summary
    }

    pub(crate) fn into_summary(
        self,
        mode_name: &'static str,
        init: InitialValues<M>,
        start: Instant,
    ) -> Summary<M> {
        let d = self.model.dims();
        let mut q = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
        let mut u = OVector::<f64, M::U>::zeros_generic(d.u, U1);
        split_state(&self.x_seg, &mut q, &mut u);
        let (min_rank, max_rank) = if self.totals.min_rank == usize::MAX {
            (0, 0)
        } else {
            (self.totals.min_rank, self.totals.max_rank)
        };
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
                segments: self.totals.segments,
                method: self.options.method,
                stabilization: self.options.stabilization,
                steps: self.totals.stats.accepted,
                rejected: self.totals.stats.rejected,
                rhs_evals: self.totals.stats.rhs_evals + m.extra_evals,
                jacobians: self.totals.stats.jacobians,
                decompositions: self.totals.stats.decompositions,
                projections: self.totals.projections.count,
                max_projection_iterations: self.totals.projections.max_iterations,
                near_singular_solves: self.totals.near_singular,
                wall_s: start.elapsed().as_secs_f64(),
                t: self.t_seg,
                stopped: self.stopped,
                stopped_early,
                gap_grazes: m.gaps.grazes,
                invariants: m.invariants.report(self.info),
                max_constraint_residual: m.drift.max,
                final_constraint_residual,
                drift_bound_ratio: m.drift.max_ratio,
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

/// Figures summed over the segments of a run, for its summary.
pub(crate) struct RunTotals {
    pub(crate) segments: usize,
    pub(crate) stats: IntegrationStats,
    pub(crate) projections: Projections,
    /// Right-hand sides whose reaction solve kept a pivot below the rank tolerance.
    pub(crate) near_singular: usize,
    /// Rank of `A` over the integrated segments; `usize::MAX`, 0 before any.
    pub(crate) min_rank: usize,
    pub(crate) max_rank: usize,
}

/// What the impacts of a run leave for the next one.
pub(crate) struct ImpactHistory {
    /// Per contact: the bounces since it was last held (a capture reports them).
    pub(crate) bounces: Vec<usize>,
    /// The time of the last impact and the impacts in a row at it.
    pub(crate) here: (f64, usize),
}

/// Projections done after accepted steps.
#[derive(Default)]
pub(crate) struct Projections {
    pub(crate) count: usize,
    pub(crate) max_iterations: (usize, usize),
}

impl Projections {
    pub(crate) fn record(&mut self, st: ProjectionStats) {
        self.count += 1;
        self.max_iterations.0 = self.max_iterations.0.max(st.position_iterations);
        self.max_iterations.1 = self.max_iterations.1.max(st.velocity_iterations);
    }
}

/// The error of a consistency residual `st` beyond the tolerance at `(t, x)` in `mode`.
pub(crate) fn inconsistent<M: Model>(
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
