//! Time integration: the methods, and what they share.
//!
//! - [`rk4`]: the classical Runge–Kutta method of order 4, fixed step, cubic Hermite dense output;
//! - [`runge_kutta`]: the driver of the explicit adaptive methods, one step loop (FSAL, error
//!   control, dense output, the observer) for every [`tableau::Tableau`]; the methods are data:
//!   - [`dopri5`]: Dormand–Prince 5(4), adaptive, FSAL, 4th-order dense output (Hairer, Nørsett &
//!     Wanner, *Solving ODEs I*, code `dopri5.f`);
//!   - [`dop853`]: Dormand–Prince 8(5,3), adaptive, 7th-order dense output (`dop853.f`);
//! - [`radau5`]: Radau IIA of order 5, implicit and L-stable, for stiff systems, with a Jacobian
//!   by finite differences and the collocation polynomial as dense output (*Solving ODEs II*,
//!   `radau5.f`).
//!
//! Every method implements [`Integrator`]: `integrate(t0, x0, t_end, rhs, observer)`, calling the
//! [`StepObserver`] after every accepted step with a [`Step`] (the new state and the step's dense
//! output). The observer may first move the accepted state ([`StepObserver::project`], e.g. onto
//! the constraint manifold); the method then evaluates `f` there again before going on.
//!
//! What the methods share is in files of its own, which the methods import (never this module):
//! the interface above and the observer's calls (private module `interface`), the settings,
//! failures and names of the methods (`options`), and for the adaptive methods Hairer's step size
//! controller, the count of attempted steps and the step size underflow check (`step_control`).

pub mod dop853;
pub mod dopri5;
mod interface;
mod options;
pub mod radau5;
pub mod rk4;
pub mod runge_kutta;
mod step_control;
pub mod tableau;

pub use dop853::Dop853;
pub use dopri5::Dopri5;
pub use radau5::Radau5;
pub use rk4::Rk4;
pub use runge_kutta::{ExplicitMethod, RungeKutta};
pub use tableau::Tableau;

pub use interface::{
    on_step, Control, DenseOutput, IntegrationStats, Integrator, OnStep, Outcome, Step,
    StepObserver,
};
pub use options::{IntegrateError, IntegratorOptions, Method};
