//! Tracking the declared invariants (`[[invariants]]`) along a motion: the largest deviation of
//! each from its initial value, and the first time it exceeds its tolerance.
//!
//! [`InvariantCheck::new`] allocates its buffers once; [`InvariantCheck::start`] and
//! [`InvariantCheck::track`] allocate nothing, so they can run at every accepted step.
//!
//! **Relative and absolute tolerances.** An invariant with `absolute = true` holds while
//! `|value − initial| <= tolerance`. A relative one (the default) holds while
//! `|value − initial| <= tolerance · |initial|`. There is deliberately no numeric floor under
//! `|initial|`: the units of an invariant are the model's, so any fixed floor (1e-300, or 1) is
//! arbitrary — a tiny floor turns round-off into huge "relative" deviations, a floor of 1 silently
//! makes the tolerance absolute in whatever units the model uses. A relative tolerance needs a
//! non-zero initial value to mean anything; when the initial value is 0 (or below the smallest
//! normal number, [`f64::MIN_POSITIVE`]) the relative deviation is not defined
//! ([`InvariantReport::max_relative_deviation`] is `None`, nothing is divided by 0) and a relative
//! invariant is reported as failed with [`InvariantProblem::ZeroInitial`], whose message says to
//! declare `absolute = true`. The generator rejects this at build time where it can know it: a
//! relative invariant that is 0 at the model's own consistent initial state (default parameters).
//! An initial value that is not 0 but only round-off (a pendulum released at rest from the
//! horizontal: `m g y` with `y = −l cos(π/2) ≈ −6e-17 l`) is not detectable as such; the report's
//! `initial` shows it, and such an invariant should be declared `absolute`.
//!
//! A value that is not finite (NaN, ±∞) is a failure ([`InvariantProblem::NotFinite`]).

use std::fmt;

use nalgebra::{DefaultAllocator, OVector};

use crate::model::{Model, ModelAllocator, ModelInfo};

/// Why an invariant failed, and when (the time of the first state at which it did).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InvariantProblem {
    /// `|value − initial|` exceeded the tolerance (absolute, or relative to `|initial|`).
    Exceeded { t: f64 },
    /// The value was NaN or infinite (at the initial state too).
    NotFinite { t: f64 },
    /// A relative tolerance with an initial value of 0: not defined; declare `absolute = true`.
    ZeroInitial,
}

/// One invariant over a tracked motion.
#[derive(Clone, Debug, PartialEq)]
pub struct InvariantReport {
    pub name: &'static str,
    /// The value at [`InvariantCheck::start`].
    pub initial: f64,
    /// The largest `|value − reference|` seen (NaN once a value was NaN); the reference is
    /// `initial`, or after an impact the value just after it ([`InvariantCheck::rebase`]).
    pub max_deviation: f64,
    /// The largest `|value − reference| / |reference|` (`max_deviation / |initial|` in a run
    /// without impacts); `None` when `|initial|` is 0 (below [`f64::MIN_POSITIVE`]) or not finite.
    pub max_relative_deviation: Option<f64>,
    /// The time of the state with the largest deviation (the start time if it never moved).
    pub t_max_deviation: f64,
    pub tolerance: f64,
    pub absolute: bool,
    /// `true` when no problem was found.
    pub ok: bool,
    /// The first problem found, if any.
    pub problem: Option<InvariantProblem>,
}

impl fmt::Display for InvariantReport {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        let kind = if self.absolute { "absolute" } else { "relative" };
        write!(
            f,
            "{}: initial {:.6e}, max deviation {:.3e}",
            self.name, self.initial, self.max_deviation
        )?;
        if let Some(r) = self.max_relative_deviation {
            write!(f, " ({r:.3e} relative)")?;
        }
        write!(f, " at t = {}, tolerance {:.1e} ({kind})", self.t_max_deviation, self.tolerance)?;
        match self.problem {
            None => write!(f, ": ok"),
            Some(InvariantProblem::Exceeded { t }) => write!(f, ": EXCEEDED first at t = {t}"),
            Some(InvariantProblem::NotFinite { t }) => write!(f, ": NOT FINITE at t = {t}"),
            Some(InvariantProblem::ZeroInitial) => {
                write!(f, ": the initial value is 0, so a relative tolerance is meaningless; declare `absolute = true`")
            }
        }
    }
}

/// The tracker: evaluates [`Model::invariants`] at the states it is given.
#[derive(Clone, Debug)]
pub struct InvariantCheck {
    tolerance: Vec<f64>,
    absolute: Vec<bool>,
    initial: Vec<f64>,
    /// The value deviations are measured from: the initial one, or the value just after the
    /// last impact ([`InvariantCheck::rebase`]).
    reference: Vec<f64>,
    /// Scratch for one evaluation.
    values: Vec<f64>,
    /// The largest `|value − reference|` (NaN is kept once seen).
    max_dev: Vec<f64>,
    /// The largest `|value − reference| / |reference|` (where the reference is not 0).
    max_rel: Vec<f64>,
    t_max: Vec<f64>,
    problem: Vec<Option<InvariantProblem>>,
    /// Whether `problem` was already returned by `track` (each failure is returned once).
    reported: Vec<bool>,
    started: bool,
    states: usize,
}

impl InvariantCheck {
    /// Buffers for the invariants of `model` (the only allocation).
    pub fn new<M: Model>(model: &M) -> Self
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let info = model.info().invariants;
        let n = info.len();
        InvariantCheck {
            tolerance: info.iter().map(|i| i.tolerance).collect(),
            absolute: info.iter().map(|i| i.absolute).collect(),
            initial: vec![0.0; n],
            reference: vec![0.0; n],
            values: vec![0.0; n],
            max_dev: vec![0.0; n],
            max_rel: vec![0.0; n],
            t_max: vec![0.0; n],
            problem: vec![None; n],
            reported: vec![false; n],
            started: false,
            states: 0,
        }
    }

    /// The number of invariants.
    pub fn len(&self) -> usize {
        self.initial.len()
    }

    pub fn is_empty(&self) -> bool {
        self.initial.is_empty()
    }

    /// States seen since [`InvariantCheck::start`], the initial one included.
    pub fn states(&self) -> usize {
        self.states
    }

    /// Records the initial values at `(t, q, u)` and forgets everything tracked before. A
    /// non-finite initial value, or a relative invariant whose initial value is 0, is a problem
    /// from here on; the next [`InvariantCheck::track`] returns it.
    pub fn start<M: Model>(
        &mut self,
        model: &M,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
    ) where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        model.invariants(t, q, u, &mut self.initial);
        self.reference.copy_from_slice(&self.initial);
        for i in 0..self.initial.len() {
            let v = self.initial[i];
            self.max_dev[i] = 0.0;
            self.max_rel[i] = 0.0;
            self.t_max[i] = t;
            self.reported[i] = false;
            if !v.is_finite() {
                self.max_dev[i] = f64::NAN;
            }
            self.problem[i] = self.unusable_reference(i, v, t);
        }
        self.started = true;
        self.states = 1;
    }

    /// Evaluates the invariants at `(t, q, u)` and updates their largest deviations. Returns
    /// `Some(i)` the first time invariant `i` fails (exceeds its tolerance, is not finite, or was
    /// found unusable by `start`); each failure is returned once, the lowest index first when
    /// several fail at the same state (the others at the following calls, or in the report).
    /// Before any `start`, the first call starts instead (and returns what `start` found only
    /// from the next call on).
    pub fn track<M: Model>(
        &mut self,
        model: &M,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
    ) -> Option<usize>
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        if !self.started {
            self.start(model, t, q, u);
            return None;
        }
        model.invariants(t, q, u, &mut self.values);
        self.states += 1;
        for i in 0..self.values.len() {
            let (v, v0) = (self.values[i], self.reference[i]);
            let dev = (v - v0).abs();
            if dev.is_nan() {
                if !self.max_dev[i].is_nan() {
                    self.max_dev[i] = f64::NAN;
                    self.t_max[i] = t;
                }
            } else if dev > self.max_dev[i] {
                self.max_dev[i] = dev;
                self.t_max[i] = t;
            }
            let rel = dev / v0.abs();
            let worse = rel.is_nan() || rel > self.max_rel[i];
            if v0.abs() >= f64::MIN_POSITIVE && !self.max_rel[i].is_nan() && worse {
                self.max_rel[i] = rel;
            }
            if self.problem[i].is_some() {
                continue;
            }
            let allowed =
                if self.absolute[i] { self.tolerance[i] } else { self.tolerance[i] * v0.abs() };
            if !v.is_finite() {
                self.problem[i] = Some(InvariantProblem::NotFinite { t });
            } else if dev > allowed {
                self.problem[i] = Some(InvariantProblem::Exceeded { t });
            }
        }
        let first = self.problem.iter().zip(&self.reported).position(|(p, r)| p.is_some() && !r);
        if let Some(i) = first {
            self.reported[i] = true;
        }
        first
    }

    /// After an impact at `(t, q, u⁺)`: deviations are measured from the values there on. An
    /// invariant of the smooth motion (the energy) may jump at an impact, by what the impact law
    /// says (the run reports the jump with the impact); it must hold again from there. A relative
    /// invariant that is 0 after the impact cannot be checked any more, and is a problem then.
    pub fn rebase<M: Model>(
        &mut self,
        model: &M,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
    ) where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        if !self.started {
            return;
        }
        model.invariants(t, q, u, &mut self.reference);
        for i in 0..self.reference.len() {
            if self.problem[i].is_none() {
                self.problem[i] = self.unusable_reference(i, self.reference[i], t);
            }
        }
    }

    /// Why invariant `i` cannot be checked against the value `v` it had at `t`, if it cannot:
    /// `v` is not finite, or 0 for a relative tolerance.
    fn unusable_reference(&self, i: usize, v: f64, t: f64) -> Option<InvariantProblem> {
        if !v.is_finite() {
            Some(InvariantProblem::NotFinite { t })
        } else if !self.absolute[i] && v.abs() < f64::MIN_POSITIVE {
            Some(InvariantProblem::ZeroInitial)
        } else {
            None
        }
    }

    /// Whether every invariant holds so far.
    pub fn ok(&self) -> bool {
        self.problem.iter().all(Option::is_none)
    }

    /// One report per invariant; `info` is the tracked model's ([`Model::info`]), for the names.
    pub fn report(&self, info: &ModelInfo) -> Vec<InvariantReport> {
        assert_eq!(info.invariants.len(), self.len(), "the ModelInfo of another model");
        info.invariants
            .iter()
            .enumerate()
            .map(|(i, inv)| {
                let initial = self.initial[i];
                let scale = initial.abs();
                let relative =
                    (scale.is_finite() && scale >= f64::MIN_POSITIVE).then_some(self.max_rel[i]);
                InvariantReport {
                    name: inv.name,
                    initial,
                    max_deviation: self.max_dev[i],
                    max_relative_deviation: relative,
                    t_max_deviation: self.t_max[i],
                    tolerance: self.tolerance[i],
                    absolute: self.absolute[i],
                    ok: self.problem[i].is_none(),
                    problem: self.problem[i],
                }
            })
            .collect()
    }
}
