//! Dormand–Prince 5(4), following Hairer's `dopri5.f`: the same coefficients, error norm, PI step
//! size control (`EXPO1 = 0.2 − 0.75·β`), initial step heuristic (`HINIT` with order 5) and dense
//! output (`CONTD5`), as data ([`TABLEAU`]) of the driver in [`super::runge_kutta`].
//!
//! FSAL, and the error estimate uses stage 7 = `f(t_new, x_new)`: 1 evaluation of `f` at the
//! start, 1 in `HINIT` (without `h0`), 6 per attempted step, 1 after each projection.
//!
//! Generic over the state dimension `X`; all stage vectors live in the [`Dopri5`] workspace, so
//! [`Integrator::integrate`](super::Integrator::integrate) does not allocate for fixed sizes.
//! Integration is forward in time only.

use super::runge_kutta::{ExplicitMethod, RungeKutta};
use super::tableau::{DenseForm, DenseTableau, ErrorEstimate, Tableau};

// Butcher tableau (Dormand & Prince 1980; as in dopri5.f).
const C2: f64 = 0.2;
const C3: f64 = 0.3;
const C4: f64 = 0.8;
const C5: f64 = 8.0 / 9.0;
// C6 = C7 = 1.
const A21: f64 = 0.2;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error estimate: 5th minus 4th order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output (Shampine's 4th-order interpolant, as in dopri5.f).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Dormand–Prince 5(4) (`dopri5.f`).
pub const TABLEAU: Tableau = Tableau {
    order: 5,
    stages: &[
        (C2, &[(0, A21)]),
        (C3, &[(0, A31), (1, A32)]),
        (C4, &[(0, A41), (1, A42), (2, A43)]),
        (C5, &[(0, A51), (1, A52), (2, A53), (3, A54)]),
        (1.0, &[(0, A61), (1, A62), (2, A63), (3, A64), (4, A65)]),
    ],
    // dopri5.f: Y1(I)=Y(I)+H*A21*K1(I).
    prescale_single_terms: true,
    b: &[(0, A71), (2, A73), (3, A74), (4, A75), (5, A76)],
    // Stage 7 (index 6) is the FSAL stage f(t_new, x_new).
    error: ErrorEstimate::Embedded(&[(0, E1), (2, E3), (3, E4), (4, E5), (5, E6), (6, E7)]),
    expo: (0.2, 0.75),
    dense: DenseTableau {
        form: DenseForm::Contd5,
        stages: &[],
        rows: &[&[(0, D1), (2, D3), (3, D4), (4, D5), (5, D6), (6, D7)]],
    },
};

/// The method of [`Dopri5`].
#[derive(Clone, Copy, Debug)]
pub struct Dopri5Method;

impl ExplicitMethod for Dopri5Method {
    const TABLEAU: &'static Tableau = &TABLEAU;
}

/// Workspace of the Dormand–Prince 5(4) integrator.
pub type Dopri5<X> = RungeKutta<X, Dopri5Method>;
