//! Time integration.
//!
//! - [`dopri5`]: adaptive explicit Runge–Kutta Dormand–Prince 5(4) with FSAL and 4th-order dense
//!   output (Hairer, Nørsett & Wanner, *Solving ODEs I*, code `dopri5.f`).

pub mod dopri5;

pub use dopri5::{Control, Dopri5, Dopri5Options, IntegrateError, IntegrationStats, Outcome, Step};
