//! What is checked and reported along a segment, at its start and after every accepted step: the
//! consistency of redundant constraints and the drift off the constraint manifold, the event
//! functions and their earliest crossing on the dense output (a release, a re-contact, a user
//! event), and the observer's times (every step, or the samples `t0 + k·sample`).

use super::drift::Drift;
use super::event_functions::{set_directions, EventFns};
use super::gap_watch::{GapWatch, GAP_NOISE_FACTOR};
use super::growth::Growth;
use super::options::SimOptions;
use super::summary::{Event, EventKind};
use crate::contact::closure::Closure;
use crate::contact::release::release_of;
use crate::contact::ReactionRecord;
use crate::events::{Crossing, Direction, EventLocator, LocateError};
use crate::integrate::{Control, Step};
use crate::invariants::InvariantCheck;
use crate::model::{Model, ModelAllocator, ModelInfo};
use crate::motion::{split_state, ConsistencyCheck, ModeRhs, SimError, StateReport};
use nalgebra::{DefaultAllocator, OVector, U1};
use std::cell::RefCell;
use std::cmp::Ordering;

/// The caller's observer of a run, `observer(t, mode, q, u)`, as a trait object: the run
/// machinery (the segment loop, the monitor, the integrators) is then instantiated once per
/// model type, not once more for every closure a caller passes to
/// [`simulate`](super::simulate()).
pub(crate) type Observer<'o, M> =
    dyn FnMut(f64, usize, &Coordinates<M>, &Velocities<M>) -> Control + 'o;

/// `q` and `u` of a model `M`, as the observer gets them.
type Coordinates<M> = OVector<f64, <M as Model>::Q>;
type Velocities<M> = OVector<f64, <M as Model>::U>;

/// What the accepted steps of a segment leave for its end: the integrator's step callback can only
/// answer continue or stop.
#[derive(Default)]
pub(crate) struct StepsOutcome {
    pub(crate) failure: Option<SimError>,
    /// A release or a closure to switch at.
    pub(crate) pending: Option<Pending>,
    /// The observer asked to stop.
    pub(crate) observer_stop: bool,
}

/// Where the segment ends to go on in another mode.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Pending {
    /// A release of `contact` at `t` towards `target`.
    Release { t: f64, contact: usize, target: usize },
    /// A closure, to resolve by the impact law.
    Closure(Closure),
}

/// The buffers and running results of the checks along the motion, kept across segments.
pub(crate) struct Monitor<'a, M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    model: &'a M,
    info: &'static ModelInfo,
    options: &'a SimOptions,
    /// `t_end − t0`, scale of the tolerance that keeps the last sample off `t_end`.
    span: f64,
    pub(crate) consistency: ConsistencyCheck,
    pub(crate) drift: Drift<M>,
    /// The envelope of the state (set at the run's start).
    pub(crate) growth: Growth,
    /// The model's declared invariants, at the initial and every accepted state.
    pub(crate) invariants: InvariantCheck,
    pub(crate) fns: EventFns<M>,
    locator: EventLocator,
    /// Event function values at the start of the step, at its end, and at the start of the part
    /// of the step still to search.
    pub(crate) g_old: Vec<f64>,
    g_new: Vec<f64>,
    g_from: Vec<f64>,
    dirs: Vec<Direction>,
    /// The gaps of the contacts that are not active in the mode, watched for closure.
    pub(crate) gaps: GapWatch,
    /// Per condition of the mode: it could be checked ([`ForceSolver::checkable`]) at the start
    /// of the step, and at its end.
    ///
    /// [`ForceSolver::checkable`]: crate::contact::ForceSolver::checkable
    pub(crate) checked_old: Vec<bool>,
    checked_new: Vec<bool>,
    /// The declared reactions at the checked states.
    pub(crate) reactions: ReactionRecord,
    /// The state last checked or reported, as the observer gets it.
    pub(crate) q: OVector<f64, M::Q>,
    pub(crate) u: OVector<f64, M::U>,
    /// Dense output at a sample or event time; at the root finder's trial times.
    x_out: OVector<f64, M::X>,
    xb: OVector<f64, M::X>,
    /// The state where a gap's rate is evaluated.
    q_gap: OVector<f64, M::Q>,
    u_gap: OVector<f64, M::U>,
    /// The crossing that ended the segment: time and state.
    pub(crate) t_event: Option<f64>,
    pub(crate) x_event: OVector<f64, M::X>,
    pub(crate) events: Vec<Event>,
    pub(crate) stop_event: Option<usize>,
    /// The rank of `A` at the last accepted state of the segment (a change is an event).
    pub(crate) rank: Option<usize>,
    /// Right-hand sides evaluated at accepted states for the checks (integrators whose last
    /// evaluation is elsewhere), and the derivative they give.
    pub(crate) extra_evals: usize,
    pub(crate) xdot: OVector<f64, M::X>,
    pub(crate) last_reported: Option<f64>,
    /// Index `k` of the next sample time `t0 + k·sample`.
    k_sample: usize,
}

impl<'a, M: Model> Monitor<'a, M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub(crate) fn new(model: &'a M, options: &'a SimOptions) -> Self {
        let info = model.info();
        let d = model.dims();
        let fns = EventFns::<M>::new(model, options.reaction, options.forces);
        let nc = info.modes.iter().map(|m| m.conditions.len()).max().unwrap_or(0);
        let nf = fns.len;
        Self {
            model,
            info,
            options,
            span: options.t_end - options.t0,
            consistency: ConsistencyCheck {
                tol_rel: options.reaction.consistency_tol_rel,
                max: 0.0,
                max_rel: 0.0,
                max_rhs_rel: 0.0,
                failed: None,
            },
            drift: Drift::new(model),
            growth: Growth::off(),
            invariants: InvariantCheck::new(model),
            fns,
            locator: EventLocator::new(nf, options.locate),
            g_old: vec![0.0; nf],
            g_new: vec![0.0; nf],
            g_from: vec![0.0; nf],
            dirs: vec![Direction::Ignore; nf],
            gaps: GapWatch::new(info.contacts.len()),
            q_gap: OVector::zeros_generic(d.q, U1),
            u_gap: OVector::zeros_generic(d.u, U1),
            checked_old: vec![false; nc],
            checked_new: vec![false; nc],
            reactions: ReactionRecord::new(info, options.forces.fit_tol_rel),
            q: OVector::zeros_generic(d.q, U1),
            u: OVector::zeros_generic(d.u, U1),
            x_out: OVector::zeros_generic(d.x, U1),
            xb: OVector::zeros_generic(d.x, U1),
            t_event: None,
            x_event: OVector::zeros_generic(d.x, U1),
            events: Vec::new(),
            stop_event: None,
            rank: None,
            extra_evals: 0,
            xdot: OVector::zeros_generic(d.x, U1),
            last_reported: None,
            k_sample: 1,
        }
    }

    /// `(self.q, self.u)` from `x`.
    pub(crate) fn set_state(&mut self, x: &OVector<f64, M::X>) {
        split_state(x, &mut self.q, &mut self.u);
    }

    /// `(q, u)` of the state `x`, as an [`Event`] stores them (allocates; only at events).
    pub(crate) fn event_state(&self, x: &OVector<f64, M::X>) -> (Vec<f64>, Vec<f64>) {
        let (nq, nu) = (self.q.nrows(), self.u.nrows());
        (x.as_slice()[..nq].to_vec(), x.as_slice()[nq..nq + nu].to_vec())
    }

    /// At the segment start in `mode`: which gaps are watched, their margin against the run's
    /// noise, and which are already open beyond it (armed); `g_old` gets the margins added.
    /// A watched gap already below its margin there is a contact that penetrates without an
    /// impact: [`SimError::Penetration`].
    pub(crate) fn arm_gaps(&mut self, mode: usize, t: f64) -> Result<(), SimError> {
        let o = self.options;
        let margin = o.gap_tol.max(GAP_NOISE_FACTOR * self.drift.max.position.max(o.atol));
        let rate_tol = GAP_NOISE_FACTOR * self.drift.max.velocity.max(o.atol);
        let g = &mut self.g_old[self.fns.gap_off..self.fns.ev_off];
        self.gaps.start(self.info, mode, margin, rate_tol, g);
        self.check_penetration(mode, t, false)
    }

    /// [`SimError::Penetration`] for a watched gap below its margin in `g_old` (`new`: `g_new`)
    /// at `(t, self.q, self.u)`.
    fn check_penetration(&self, mode: usize, t: f64, new: bool) -> Result<(), SimError> {
        let g = if new { &self.g_new } else { &self.g_old };
        let Some((c, gap)) = self.gaps.penetrating(&g[self.fns.gap_off..self.fns.ev_off]) else {
            return Ok(());
        };
        Err(SimError::Penetration {
            contact: self.info.contacts[c].name,
            gap,
            margin: self.gaps.margin[c],
            at: StateReport::new(self.model, mode, t, &self.q, &self.u),
        })
    }

    /// The integrator's callback after an accepted `step` of a segment in `mode`; `Stop` ends the
    /// segment (a failure is left in `out.failure`).
    pub(crate) fn accepted_step(
        &mut self,
        mode: usize,
        step: &Step<'_, M::X>,
        rhs: &RefCell<ModeRhs<'_, M>>,
        observer: &mut Observer<'_, M>,
        out: &mut StepsOutcome,
    ) -> Control {
        match self.check_step(mode, step, rhs, observer, out) {
            Ok(control) => control,
            Err(e) => {
                out.failure = Some(e);
                Control::Stop
            }
        }
    }

    /// Consistency and drift at the accepted state, the event functions there, their crossings in
    /// the step, the observer, and the step's end values as the next step's start.
    fn check_step(
        &mut self,
        mode: usize,
        step: &Step<'_, M::X>,
        rhs: &RefCell<ModeRhs<'_, M>>,
        observer: &mut Observer<'_, M>,
        out: &mut StepsOutcome,
    ) -> Result<Control, SimError> {
        // The reaction at the accepted state (the segment observer made sure `rhs` was last
        // evaluated there).
        if let Some(st) = rhs.borrow().last {
            if self.consistency.record(st) {
                self.consistency.failed = Some((step.t_new, st));
                return Ok(Control::Stop);
            }
            self.record_rank(mode, step.t_new, step.x_new, st.rank);
        }
        self.set_state(step.x_new);
        self.drift.track(self.model, mode, step.t_new, &self.q, &self.u);
        let o = self.options;
        // A fixed-step method (RK4) has no error control, so its run is held only to the manifold
        // itself: the loosest bound, a residual as large as the coordinates (`simulate/drift.rs`).
        let rtol = if o.method.adaptive() { o.rtol } else { 1.0 };
        let tolerances = (rtol, o.atol, o.drift_limit);
        self.drift.check(self.model, mode, step.t_new, &self.q, &self.u, tolerances)?;
        self.growth.check(self.model, mode, step.t_new, &self.q, &self.u)?;
        self.invariants.track(self.model, step.t_new, &self.q, &self.u);

        // Event functions at the new state.
        self.fns.eval(
            self.model,
            &mut rhs.borrow_mut(),
            mode,
            step.t_new,
            step.x_new,
            true,
            &mut self.g_new,
        )?;
        self.check_reactions(mode, step.t_new)?;
        self.gaps.shift(&mut self.g_new[self.fns.gap_off..self.fns.ev_off]);
        for (n, o) in self.checked_new.iter_mut().zip(self.checked_old.iter_mut()) {
            *o = *o && *n;
        }
        set_directions(
            self.info,
            mode,
            &self.checked_old,
            &self.gaps.watched,
            self.fns.gap_off,
            self.fns.ev_off,
            &mut self.dirs,
        );
        let stop_at = self.locate_ending_crossing(mode, step, rhs, out)?;
        if stop_at.is_none() {
            self.check_penetration(mode, step.t_new, true)?;
        }

        if self.report(mode, step, stop_at, observer, out) == Control::Stop {
            return Ok(Control::Stop);
        }
        self.gaps.arm_opened(&mut self.g_new[self.fns.gap_off..self.fns.ev_off]);
        std::mem::swap(&mut self.g_old, &mut self.g_new);
        std::mem::swap(&mut self.checked_old, &mut self.checked_new);
        Ok(Control::Continue)
    }

    /// At a segment start, after [`check_reactions`](Self::check_reactions) there: its flags are
    /// the first step's `checked_old`.
    pub(crate) fn start_checked(&mut self) {
        std::mem::swap(&mut self.checked_old, &mut self.checked_new);
    }

    /// The declared reactions at the state `fns` was last evaluated at (a segment start, an
    /// accepted state): recorded, which conditions could be checked there (`checked_new`), and
    /// a contact whose reactions cannot produce its constraint force fails the run.
    pub(crate) fn check_reactions(&mut self, mode: usize, t: f64) -> Result<(), SimError> {
        let forces = &self.fns.contact.forces;
        let nc = self.info.modes[mode].conditions.len();
        for v in self.checked_new.iter_mut() {
            *v = false;
        }
        self.checked_new[..nc].copy_from_slice(&forces.checkable()[..nc]);
        let Some((contact, residual)) = self.reactions.record(self.info, mode, &self.fns.contact)
        else {
            return Ok(());
        };
        Err(SimError::ReactionFit {
            contact: self.info.contacts[contact].name,
            residual,
            tol: self.reactions.tol_rel,
            at: StateReport::new(self.model, mode, t, &self.q, &self.u),
        })
    }

    /// A change of the rank of `A` inside the mode (a singular configuration, or leaving one) is an
    /// event: [`EventKind::RankChange`] at the accepted state where it is first seen.
    pub(crate) fn record_rank(&mut self, mode: usize, t: f64, x: &OVector<f64, M::X>, rank: usize) {
        if let Some(before) = self.rank.filter(|&r| r != rank) {
            let (q, u) = self.event_state(x);
            let name = self.info.modes[mode].name;
            self.events.push(Event {
                t,
                kind: EventKind::RankChange,
                name,
                reaction: None,
                from_mode: mode,
                to_mode: mode,
                q,
                u,
                ranks: Some((before, rank)),
                impact: None,
            });
        }
        self.rank = Some(rank);
    }

    /// Locates the crossings of the event functions in the step, earliest first, and records each
    /// as an [`Event`] until one ends the segment; returns that one's time.
    fn locate_ending_crossing(
        &mut self,
        mode: usize,
        step: &Step<'_, M::X>,
        rhs: &RefCell<ModeRhs<'_, M>>,
        out: &mut StepsOutcome,
    ) -> Result<Option<f64>, SimError> {
        let model = self.model;
        let mut t_from = step.t_old;
        self.g_from.copy_from_slice(&self.g_old);
        loop {
            let (fns, xb, gaps) = (&mut self.fns, &mut self.xb, &self.gaps);
            let found = self.locator.locate(
                t_from,
                step.t_new,
                &self.g_from,
                &self.g_new,
                &self.dirs,
                |tau, g| {
                    step.interpolate(tau, xb);
                    fns.eval(model, &mut rhs.borrow_mut(), mode, tau, xb, false, g)?;
                    gaps.shift(&mut g[fns.gap_off..fns.ev_off]);
                    Ok(())
                },
            );
            let crossing = match found {
                Ok(Some(c)) => c,
                Ok(None) => return Ok(None),
                Err(e) => return Err(self.locate_failure(e, mode, step)),
            };
            let outcome = self.record_crossing(mode, step, crossing, out)?;
            if let CrossingOutcome::EndsSegment { t } = outcome {
                return Ok(Some(t));
            }
            // Go on looking for later crossings in the rest of the step.
            t_from = crossing.t;
            self.g_from.copy_from_slice(self.locator.values_after());
            if let CrossingOutcome::Graze { contact } = outcome {
                // The gap is watched with its margin again, from the crossing on.
                self.g_from[crossing.index] += self.gaps.margin[contact];
                self.g_new[crossing.index] += self.gaps.margin[contact];
            }
        }
    }

    fn locate_failure(
        &mut self,
        e: LocateError<SimError>,
        mode: usize,
        step: &Step<'_, M::X>,
    ) -> SimError {
        match e {
            LocateError::Eval(e) => e,
            LocateError::NonFinite { t, .. } => {
                step.interpolate(t, &mut self.xb);
                SimError::NonFinite {
                    what: "event function",
                    at: StateReport::from_state(self.model, mode, t, &self.xb),
                }
            }
            LocateError::InvalidInput(s) => SimError::InvalidInput(s.to_string()),
        }
    }

    /// Records the [`Event`] of `crossing`, and whether it ends the segment: a release (with
    /// `switch`, `out.pending` says where to continue), a closure, a stopping user event. An armed
    /// gap that touches 0 without approaching is a graze: no event.
    fn record_crossing(
        &mut self,
        mode: usize,
        step: &Step<'_, M::X>,
        crossing: Crossing,
        out: &mut StepsOutcome,
    ) -> Result<CrossingOutcome, SimError> {
        let (info, t, i) = (self.info, crossing.t, crossing.index);
        let (gap_off, ev_off) = (self.fns.gap_off, self.fns.ev_off);
        step.interpolate(t, &mut self.xb);
        let (q, u) = self.event_state(&self.xb);
        // Which event, its target mode, and whether the run stops there.
        let (kind, name, reaction, to_mode, stops_run) = if i < gap_off {
            let (reaction, contact, target) = release_of(info, mode, i)?;
            if self.options.switch {
                out.pending = Some(Pending::Release { t, contact, target });
            }
            (
                EventKind::Release,
                info.contacts[contact].name,
                Some(info.reactions[reaction].name),
                target,
                !self.options.switch,
            )
        } else if i < ev_off {
            return self.record_closure(mode, step, t, i - gap_off, out);
        } else {
            let e = &info.events[i - ev_off];
            (EventKind::User, e.name, None, mode, e.stop)
        };
        self.events.push(Event {
            t,
            kind,
            name,
            reaction,
            from_mode: mode,
            to_mode,
            q,
            u,
            ranks: None,
            impact: None,
        });
        if stops_run {
            self.stop_event = Some(self.events.len() - 1);
        }
        Ok(if stops_run || kind == EventKind::Release {
            CrossingOutcome::EndsSegment { t }
        } else {
            CrossingOutcome::Recorded
        })
    }

    /// The crossing at `t` of the watched gap of contact `c`: a closure (an impact at the
    /// segment's end, or with `switch = false` a stop), or a graze.
    ///
    /// A gap not yet armed may have opened beyond `2ε` and closed again within the step (a short
    /// flight that the integrator crossed in one step: the free parabola of a small bounce costs
    /// it no error): then it was armed after all, and the closure is where it returned to 0, not
    /// where it fell below `−ε`.
    fn record_closure(
        &mut self,
        mode: usize,
        step: &Step<'_, M::X>,
        crossing_t: f64,
        c: usize,
        out: &mut StepsOutcome,
    ) -> Result<CrossingOutcome, SimError> {
        let mut t = crossing_t;
        if !self.gaps.armed[c] {
            if let Some(t_zero) = self.reopened_within(step, c, t) {
                self.gaps.armed[c] = true;
                t = t_zero;
            }
        }
        if self.gaps.armed[c] {
            let rate = self.gap_rate(step, c, t);
            if rate.partial_cmp(&-self.gaps.rate_tol) != Some(Ordering::Less) {
                // No approach beyond the run's noise: a graze, not a closure.
                self.gaps.graze(c);
                return Ok(CrossingOutcome::Graze { contact: c });
            }
        }
        if self.options.switch {
            // The impact is resolved, and recorded, at the segment's end.
            let unresolved = !self.gaps.armed[c];
            out.pending = Some(Pending::Closure(Closure { t, contact: c, unresolved }));
            return Ok(CrossingOutcome::EndsSegment { t });
        }
        step.interpolate(t, &mut self.xb);
        let (q, u) = self.event_state(&self.xb);
        self.events.push(Event {
            t,
            kind: EventKind::Contact,
            name: self.info.contacts[c].name,
            reaction: None,
            from_mode: mode,
            to_mode: mode,
            q,
            u,
            ranks: None,
            impact: None,
        });
        self.stop_event = Some(self.events.len() - 1);
        Ok(CrossingOutcome::EndsSegment { t })
    }

    /// Where the gap of contact `c`, not armed at the start of the step, returned to 0 before `t`
    /// after opening beyond twice its margin within the step, if it did: the largest of the gap
    /// at 32 points of the dense output up to `t`, then bisection between it and `t` (to the event
    /// tolerance).
    fn reopened_within(&mut self, step: &Step<'_, M::X>, c: usize, t: f64) -> Option<f64> {
        const SAMPLES: usize = 32;
        let t0 = step.t_old;
        let mut top = (f64::NEG_INFINITY, t0);
        for k in 1..SAMPLES {
            let tau = t0 + (t - t0) * k as f64 / SAMPLES as f64;
            let g = self.gap_at(step, c, tau);
            if g > top.0 {
                top = (g, tau);
            }
        }
        if top.0.partial_cmp(&(2.0 * self.gaps.margin[c])) != Some(Ordering::Greater) {
            return None;
        }
        let tol = self.options.locate.tol_rel * t.abs().max(1.0);
        let (mut lo, mut hi) = (top.1, t);
        while hi - lo > tol {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if self.gap_at(step, c, mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(hi)
    }

    /// The raw gap of contact `c` at `tau` in the step.
    fn gap_at(&mut self, step: &Step<'_, M::X>, c: usize, tau: f64) -> f64 {
        step.interpolate(tau, &mut self.xb);
        split_state(&self.xb, &mut self.q_gap, &mut self.u_gap);
        self.model.gaps(tau, &self.q_gap, &mut self.gaps.values);
        self.gaps.values[c]
    }

    /// `dg/dt` of the gap of contact `c` at `t` in the step, by a central difference on the dense
    /// output over a thousandth of the step (within it).
    fn gap_rate(&mut self, step: &Step<'_, M::X>, c: usize, t: f64) -> f64 {
        let delta = 1e-3 * (step.t_new - step.t_old);
        let (ta, tb) = ((t - delta).max(step.t_old), (t + delta).min(step.t_new));
        if tb.partial_cmp(&ta) != Some(Ordering::Greater) {
            return f64::NAN;
        }
        (self.gap_at(step, c, tb) - self.gap_at(step, c, ta)) / (tb - ta)
    }

    /// The observer for the step: the samples up to its end (or up to the crossing `stop_at`), then
    /// that crossing, or without samples the accepted state. `Stop` ends the segment.
    fn report(
        &mut self,
        mode: usize,
        step: &Step<'_, M::X>,
        stop_at: Option<f64>,
        observer: &mut Observer<'_, M>,
        out: &mut StepsOutcome,
    ) -> Control {
        if self.report_samples(mode, step, stop_at, observer) == Control::Stop {
            out.observer_stop = true;
            return Control::Stop;
        }
        if let Some(t) = stop_at {
            self.report_crossing(mode, step, t, observer, out);
            return Control::Stop;
        }
        if self.options.sample.is_none() {
            self.last_reported = Some(step.t_new);
            if observer(step.t_new, mode, &self.q, &self.u) == Control::Stop {
                out.observer_stop = true;
                return Control::Stop;
            }
        }
        Control::Continue
    }

    /// The sample times in the step, up to `stop_at` (excluded) or the step's end (included);
    /// `Stop` if the observer stopped.
    fn report_samples(
        &mut self,
        mode: usize,
        step: &Step<'_, M::X>,
        stop_at: Option<f64>,
        observer: &mut Observer<'_, M>,
    ) -> Control {
        let Some(dt) = self.options.sample else {
            return Control::Continue;
        };
        let (t0, t_end) = (self.options.t0, self.options.t_end);
        let t_report = stop_at.unwrap_or(step.t_new);
        loop {
            let ts = t0 + self.k_sample as f64 * dt;
            // t_end itself is reported after the integration, exactly once; an event time that
            // ends the segment is reported by `report_crossing`.
            let beyond = if stop_at.is_some() { ts >= t_report } else { ts > t_report };
            if beyond || ts >= t_end - 1e-12 * self.span {
                return Control::Continue;
            }
            step.interpolate(ts, &mut self.x_out);
            split_state(&self.x_out, &mut self.q, &mut self.u);
            self.k_sample += 1;
            if observer(ts, mode, &self.q, &self.u) == Control::Stop {
                return Control::Stop;
            }
        }
    }

    /// The crossing at `t` ends the segment: its state is kept for what follows (`x_event`),
    /// tracked and reported, and the samples at or before it are skipped.
    fn report_crossing(
        &mut self,
        mode: usize,
        step: &Step<'_, M::X>,
        t: f64,
        observer: &mut Observer<'_, M>,
        out: &mut StepsOutcome,
    ) {
        step.interpolate(t, &mut self.x_out);
        self.x_event.copy_from(&self.x_out);
        self.t_event = Some(t);
        split_state(&self.x_out, &mut self.q, &mut self.u);
        self.drift.track(self.model, mode, t, &self.q, &self.u);
        self.invariants.track(self.model, t, &self.q, &self.u);
        if observer(t, mode, &self.q, &self.u) == Control::Stop {
            out.observer_stop = true;
        }
        self.last_reported = Some(t);
        // Skip the samples at or before the event in the next segment.
        if let Some(dt) = self.options.sample {
            while self.options.t0 + self.k_sample as f64 * dt <= t {
                self.k_sample += 1;
            }
        }
    }
}

/// What a located crossing did to the segment.
#[derive(Clone, Copy, Debug, PartialEq)]
enum CrossingOutcome {
    /// A release, a closure or a stopping user event: the segment ends at `t`, the crossing (for
    /// a gap that opened and closed within the step, where it returned to 0).
    EndsSegment { t: f64 },
    /// An event that the segment goes on after (a user event without `stop`).
    Recorded,
    /// An armed gap of `contact` touched 0 without approaching: not a closure.
    Graze { contact: usize },
}
