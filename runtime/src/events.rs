//! Locating the first zero crossing of a set of event functions inside an accepted step.
//!
//! The functions are evaluated at any `τ ∈ [t_old, t_new]` by a caller's closure (in
//! [`simulate`](crate::simulate()): dense interpolation of the step, reaction solve, decomposition
//! `H x = A'λ`). The method is the Illinois variant of regula falsi over all triggered functions at
//! once (as in SUNDIALS' root finding): the trial point is the earliest secant estimate among the
//! functions that change sign in the bracket; the bracket end that is retained repeatedly has its
//! weight halved (superlinear convergence), and a bisection is forced whenever two iterations did
//! not halve the bracket. Every iteration keeps a bracket `[ta, tb]` with the earliest crossing
//! inside it; the result is `tb`, where the crossing has happened, within
//! [`LocateOptions::tol_rel`]` · max(1, |t|)` of the crossing.

#![allow(clippy::needless_range_loop)] // index loops over several parallel buffers

use std::fmt;

/// Which sign change of a function counts as its event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// From `≥ 0` to `< 0` (a unilateral condition that stops holding, a gap that closes).
    Falling,
    /// Any sign change, from nonzero to zero or the other sign (user events).
    Either,
    /// Not monitored (its value is never read; it may be NaN).
    Ignore,
}

impl Direction {
    /// Whether the function crosses between values `a` (earlier) and `b` (later).
    pub fn triggered(self, a: f64, b: f64) -> bool {
        match self {
            Direction::Falling => a >= 0.0 && b < 0.0,
            Direction::Either => (a > 0.0 && b <= 0.0) || (a < 0.0 && b >= 0.0),
            Direction::Ignore => false,
        }
    }
}

/// Settings of [`locate_first`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocateOptions {
    /// The bracket is narrowed to `tol_rel · max(1, |t|)`. Default `1e-12`.
    pub tol_rel: f64,
    /// Iterations allowed (evaluations of the functions). Default 200: bisection alone narrows
    /// any step of a finite double interval to the tolerance in fewer.
    pub max_iterations: usize,
}

impl Default for LocateOptions {
    fn default() -> Self {
        Self { tol_rel: 1e-12, max_iterations: 200 }
    }
}

/// The located crossing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// The end of the final bracket where the crossing has happened.
    pub t: f64,
    /// The other end (before the crossing); `t − t_before ≤ tolerance` unless `converged` is false.
    pub t_before: f64,
    /// The function whose crossing it is (if several cross in the final bracket: the one with the
    /// earliest secant estimate).
    pub index: usize,
    /// Evaluations made.
    pub iterations: usize,
    /// Whether the bracket reached the tolerance within the iteration cap.
    pub converged: bool,
}

/// Failures of [`locate_first`].
#[derive(Clone, Debug, PartialEq)]
pub enum LocateError<E> {
    /// A monitored function is NaN/inf at `t` (or at an end of the step).
    NonFinite { t: f64, index: usize },
    /// The evaluation closure failed.
    Eval(E),
    /// Bad arguments.
    InvalidInput(&'static str),
}

impl<E: fmt::Display> fmt::Display for LocateError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LocateError::NonFinite { t, index } => {
                write!(f, "event function {index} is not finite at t = {t}")
            }
            LocateError::Eval(e) => write!(f, "{e}"),
            LocateError::InvalidInput(s) => write!(f, "invalid input: {s}"),
        }
    }
}

impl<E: fmt::Debug + fmt::Display> std::error::Error for LocateError<E> {}

/// Buffers of the root finder (allocated once).
#[derive(Clone, Debug, Default)]
pub struct EventLocator {
    pub options: LocateOptions,
    ga: Vec<f64>,
    gb: Vec<f64>,
    gm: Vec<f64>,
}

impl EventLocator {
    pub fn new(functions: usize, options: LocateOptions) -> Self {
        Self {
            options,
            ga: vec![0.0; functions],
            gb: vec![0.0; functions],
            gm: vec![0.0; functions],
        }
    }

    /// The values at [`Crossing::t`] of the last successful [`locate`](Self::locate).
    pub fn values_after(&self) -> &[f64] {
        &self.gb
    }

    /// The first crossing in `[t_old, t_new]` of the functions with values `g_old`, `g_new` at the
    /// ends, `eval(τ, g)` filling all of them at `τ`; `None` if no function is triggered at the ends
    /// (see [`Direction::triggered`]). Allocation-free when the sizes fit the buffers.
    pub fn locate<E, F>(
        &mut self,
        t_old: f64,
        t_new: f64,
        g_old: &[f64],
        g_new: &[f64],
        directions: &[Direction],
        mut eval: F,
    ) -> Result<Option<Crossing>, LocateError<E>>
    where
        F: FnMut(f64, &mut [f64]) -> Result<(), E>,
    {
        let n = directions.len();
        if g_old.len() < n || g_new.len() < n {
            return Err(LocateError::InvalidInput("fewer values than directions"));
        }
        if !(t_old.is_finite() && t_new.is_finite() && t_new >= t_old) {
            return Err(LocateError::InvalidInput("need finite t_old <= t_new"));
        }
        if self.ga.len() < n {
            self.ga.resize(n, 0.0);
            self.gb.resize(n, 0.0);
            self.gm.resize(n, 0.0);
        }
        for i in 0..n {
            if directions[i] == Direction::Ignore {
                continue;
            }
            if !g_old[i].is_finite() {
                return Err(LocateError::NonFinite { t: t_old, index: i });
            }
            if !g_new[i].is_finite() {
                return Err(LocateError::NonFinite { t: t_new, index: i });
            }
        }
        self.ga[..n].copy_from_slice(&g_old[..n]);
        self.gb[..n].copy_from_slice(&g_new[..n]);
        let (mut ta, mut tb) = (t_old, t_new);
        if !(0..n).any(|i| directions[i].triggered(self.ga[i], self.gb[i])) {
            return Ok(None);
        }
        let tol = self.options.tol_rel * t_old.abs().max(t_new.abs()).max(1.0);
        // Weight of `ga` in the secant (Illinois): < 1 after tb moved repeatedly, > 1 after ta did.
        let mut alpha = 1.0;
        let mut last_side = 0i8; // +1: tb moved last, −1: ta moved last
        let mut widths = [f64::INFINITY; 2]; // bracket widths one and two iterations ago
        let mut iterations = 0;
        let mut converged = true;
        while tb - ta > tol {
            if iterations >= self.options.max_iterations {
                converged = false;
                break;
            }
            let width = tb - ta;
            let bisect = width > 0.5 * widths[1];
            let tm = if bisect {
                0.5 * (ta + tb)
            } else {
                // Earliest secant estimate among the triggered functions.
                let mut est = tb;
                for i in 0..n {
                    if directions[i].triggered(self.ga[i], self.gb[i]) {
                        let (a, b) = (self.ga[i], self.gb[i]);
                        let denom = b - alpha * a;
                        let e = if denom != 0.0 { tb - b * width / denom } else { 0.5 * (ta + tb) };
                        if e.is_finite() && e < est {
                            est = e;
                        }
                    }
                }
                // Keep the trial point strictly inside, at least tol/2 from either end.
                est.clamp(ta + 0.5 * tol, tb - 0.5 * tol)
            };
            widths = [width, widths[0]];
            iterations += 1;
            eval(tm, &mut self.gm[..n]).map_err(LocateError::Eval)?;
            for i in 0..n {
                if directions[i] != Direction::Ignore && !self.gm[i].is_finite() {
                    return Err(LocateError::NonFinite { t: tm, index: i });
                }
            }
            if (0..n).any(|i| directions[i].triggered(self.ga[i], self.gm[i])) {
                tb = tm;
                std::mem::swap(&mut self.gb, &mut self.gm);
                alpha = if last_side == 1 { alpha * 0.5 } else { 1.0 };
                last_side = 1;
            } else {
                ta = tm;
                std::mem::swap(&mut self.ga, &mut self.gm);
                alpha = if last_side == -1 { alpha * 2.0 } else { 1.0 };
                last_side = -1;
            }
        }
        // The function of the crossing: earliest secant estimate in the final bracket.
        let mut index = usize::MAX;
        let mut best = f64::INFINITY;
        for i in 0..n {
            if directions[i].triggered(self.ga[i], self.gb[i]) {
                let (a, b) = (self.ga[i], self.gb[i]);
                let e = if b != a { tb - b * (tb - ta) / (b - a) } else { tb };
                if index == usize::MAX || e < best {
                    best = e;
                    index = i;
                }
            }
        }
        debug_assert!(index != usize::MAX, "the bracket always holds a triggered function");
        Ok(Some(Crossing { t: tb, t_before: ta, index, iterations, converged }))
    }
}

/// One-shot [`EventLocator::locate`] with default options (allocates its buffers).
pub fn locate_first<E, F>(
    t_old: f64,
    t_new: f64,
    g_old: &[f64],
    g_new: &[f64],
    directions: &[Direction],
    eval: F,
) -> Result<Option<Crossing>, LocateError<E>>
where
    F: FnMut(f64, &mut [f64]) -> Result<(), E>,
{
    EventLocator::new(directions.len(), LocateOptions::default())
        .locate(t_old, t_new, g_old, g_new, directions, eval)
}
