//! What the adaptive methods share around their steps: Hairer's step size controller (the limits
//! of the step size ratio, the PI formula of `dopri5.f`/`dop853.f`, the I formula of `radau5.f`),
//! the count of attempted steps and the step size underflow check.

use super::options::{IntegrateError, IntegratorOptions};

/// Hairer's step size controller. A controller works with the quotient `q = h/h_new`, limited to
/// `[1/fac_max, 1/fac_min]`, so that `h_new/h ∈ [fac_min, fac_max]`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepControl {
    /// Exponent of the error (`EXPO1`: `1/(order + 1)` less the PI term's share).
    expo: f64,
    /// Exponent of the previous error (PI control; 0: I control).
    beta: f64,
    safety: f64,
    fac_min: f64,
    fac_max: f64,
    h_max: f64,
}

impl StepControl {
    /// The controller of `options` with error exponent `expo`, PI exponent `beta`, upper ratio
    /// limit `fac_max` (a method may lower the user's) and largest step `h_max`.
    pub(crate) fn new(
        options: &IntegratorOptions,
        expo: f64,
        beta: f64,
        fac_max: f64,
        h_max: f64,
    ) -> Self {
        Self { expo, beta, safety: options.safety, fac_min: options.fac_min, fac_max, h_max }
    }

    /// `q` within `[1/fac_max, 1/fac_min]`.
    pub(crate) fn limit(&self, q: f64) -> f64 {
        q.clamp(1.0 / self.fac_max, 1.0 / self.fac_min)
    }

    /// PI control (`dopri5.f`, `dop853.f`): `q = err^expo / err_old^β / safety`, limited.
    pub(crate) fn pi_quotient(&self, err: f64, err_old: f64) -> f64 {
        self.limit(err.powf(self.expo) / err_old.powf(self.beta) / self.safety)
    }

    /// I control with a given safety factor (`radau5.f`): `q = err^expo / safety`, limited.
    pub(crate) fn i_quotient(&self, err: f64, safety: f64) -> f64 {
        self.limit(err.powf(self.expo) / safety)
    }

    /// The quotient after a rejected step (`dopri5.f`, `dop853.f`): `err^expo / safety`, shrinking
    /// no more than by `fac_min`; a NaN error counts as the largest shrink.
    pub(crate) fn reject_quotient(&self, err: f64) -> f64 {
        if err.is_finite() {
            (err.powf(self.expo) / self.safety).min(1.0 / self.fac_min)
        } else {
            1.0 / self.fac_min
        }
    }

    /// The next step after an accepted step of `h`: `h_new` at most `h_max`, and no growth right
    /// after a rejection.
    pub(crate) fn bound(&self, h_new: f64, h: f64, after_reject: bool) -> f64 {
        let h_new = h_new.min(self.h_max);
        if after_reject {
            h_new.min(h)
        } else {
            h_new
        }
    }
}

/// Attempted steps (accepted and rejected), against [`IntegratorOptions::max_steps`].
pub(crate) struct Attempts {
    done: usize,
    max: usize,
}

impl Attempts {
    pub(crate) fn new(options: &IntegratorOptions) -> Self {
        Self { done: 0, max: options.max_steps }
    }

    /// Counts the next attempt from `t`, or [`IntegrateError::TooManySteps`] if `max_steps` were
    /// made.
    pub(crate) fn next<E>(&mut self, t: f64) -> Result<(), IntegrateError<E>> {
        if self.done >= self.max {
            return Err(IntegrateError::TooManySteps { t, steps: self.done });
        }
        self.done += 1;
        Ok(())
    }
}

/// [`IntegrateError::StepSizeUnderflow`] if the step `h` from `t` is below the round-off of `t`
/// (`0.1·|h| ≤ |t|·ε`) or below `h_min` (or NaN).
pub(crate) fn check_step_size<E>(t: f64, h: f64, h_min: f64) -> Result<(), IntegrateError<E>> {
    if 0.1 * h.abs() > t.abs() * f64::EPSILON && h >= h_min {
        Ok(())
    } else {
        Err(IntegrateError::StepSizeUnderflow { t, h })
    }
}
