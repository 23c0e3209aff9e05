//! Every default setting of a run, in one place: [`SimOptions::default`](crate::SimOptions) and
//! [`IntegratorOptions::default`](crate::integrate::IntegratorOptions) are made of these, and a
//! front end (the command line) should take its defaults from here too.
//!
//! The step size control settings are Hairer's (`dopri5.f`); Radau5 lowers `FAC_MAX` to its own
//! limit of 8 and ignores `BETA`, see [`integrate::radau5`](crate::integrate::radau5).

/// Relative tolerance of the adaptive methods.
pub const RTOL: f64 = 1e-8;
/// Absolute tolerance of the adaptive methods.
pub const ATOL: f64 = 1e-10;
/// With `atol = 0` (pure relative control), the fraction of the run's largest coordinate (or
/// velocity) below which a component's error is controlled absolutely: `atol / rtol` of the
/// defaults, so that at unit scale `atol = 0` and the defaults agree.
pub const RELATIVE_FLOOR: f64 = ATOL / RTOL;
/// Attempted steps (accepted and rejected) allowed for a whole run.
pub const MAX_STEPS: usize = 10_000_000;
/// Largest step: none (the whole interval).
pub const H_MAX: f64 = f64::INFINITY;
/// Smallest step: none (only the round-off of `t` limits it).
pub const H_MIN: f64 = 0.0;
/// Safety factor on the step size prediction.
pub const SAFETY: f64 = 0.9;
/// Smallest step size ratio `h_new / h`.
pub const FAC_MIN: f64 = 0.2;
/// Largest step size ratio `h_new / h`.
pub const FAC_MAX: f64 = 10.0;
/// PI control exponent (Hairer's `BETA`).
pub const BETA: f64 = 0.04;
/// How far beyond the image of the tolerances a constraint residual may grow over a run before
/// the run stops as off the manifold ([`SimOptions::drift_limit`](crate::SimOptions::drift_limit)).
pub const DRIFT_LIMIT: f64 = 1e3;
/// How far a run's state may grow beyond what the motion at its start explains before the run
/// stops as blown up ([`SimOptions::growth_limit`](crate::SimOptions::growth_limit)).
pub const GROWTH_LIMIT: f64 = 1e6;
/// Start of a run.
pub const T0: f64 = 0.0;
/// End of a run.
pub const T_END: f64 = 1.0;
/// A unilateral condition below `−CONDITION_TOL · (1 + max_j |x_j|)` at the start of a segment
/// releases at once ([`SimOptions::condition_tol`](crate::SimOptions::condition_tol)).
pub const CONDITION_TOL: f64 = 1e-9;
/// The gap a released contact must open before it is monitored for re-contact
/// ([`SimOptions::gap_tol`](crate::SimOptions::gap_tol)).
pub const GAP_TOL: f64 = 1e-9;
