//! Constraint stabilization: what keeps a numerical solution on the constraint manifold, which
//! the reaction formula alone only enforces at acceleration level (`A u̇ = b`), so that position
//! and velocity residuals drift with the integration error.
//!
//! - [`Stabilization::Auto`] (the default): as `None`, except that an accepted state is projected
//!   (as with `Projection`) where the reaction solve shows the drift amplified: where the
//!   constraint accelerations come out wrong by more than [`AUTO_PROJECTION_TOL`] of themselves
//!   (`ReactionStats::residual_rhs_rel`). That happens near a singular configuration of redundant
//!   constraints, where `λ` along a nearly dependent row is the drift divided by a vanishing
//!   pivot; on the manifold the same solve is exact, so projecting there carries the motion
//!   through the rank drop (the redundant parallelogram through its horizontal); and where the
//!   drift has grown to [`AUTO_DRIFT_PROJECTION`] of the bound a run may not exceed (the slow,
//!   secular drift of a long run; `simulate/drift.rs`).
//! - [`Stabilization::None`]: the drift is only tracked (every run summary reports it).
//! - [`Stabilization::Baumgarte`]: the acceleration-level constraints are replaced by stable
//!   linear differential equations of the residuals, `φ̈ + 2α φ̇ + β² φ = 0` for position
//!   constraints and `ṙ + α r = 0` for velocity constraints, i.e. `A u̇ = b − 2α r − β² φ` on
//!   position rows and `A u̇ = b − α r` on velocity rows ([`baumgarte_correct`]). Cheap, but the
//!   gains trade drift against stiffness: `α, β` large make the system stiff (the residuals decay
//!   at rate `α`, an eigenvalue the integrator has to resolve).
//! - [`Stabilization::Projection`]: after every accepted step the state is projected onto `φ = 0`
//!   and then `r = 0` with minimum change in the `M` metric ([`crate::projection`]).

use crate::projection::ProjectionOptions;
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector};
use std::fmt;

/// `Stabilization::Auto` projects an accepted state whose constraint accelerations are wrong by
/// more than this, relative to themselves. A well-posed motion stays far below it (the seed's S1
/// and S2 at default tolerances: 2e-10 and 3e-10, see `CONSISTENCY_RHS_TOL`); a drift amplified
/// near a singular configuration reaches O(1).
pub const AUTO_PROJECTION_TOL: f64 = 1e-6;

/// `Stabilization::Auto` also projects an accepted state once the drift at the last one passed
/// this fraction of the bound a run may not exceed (`simulate/drift.rs`): the secular drift of a
/// long run is then taken back long before it could stop the run.
pub const AUTO_DRIFT_PROJECTION: f64 = 0.1;

/// How the drift off the constraint manifold is controlled.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Stabilization {
    /// Projection only where the drift is amplified (see the module documentation).
    #[default]
    Auto,
    None,
    Baumgarte {
        /// Damping gain (1/time): `2α` on `φ̇` of position rows, `α` on `r` of velocity rows.
        alpha: f64,
        /// Stiffness gain (1/time): `β²` on `φ`.
        beta: f64,
    },
    Projection(ProjectionOptions),
}

impl Stabilization {
    /// Names on the command line and in reports.
    pub const NAMES: [&'static str; 4] = ["auto", "none", "baumgarte", "projection"];

    pub fn name(&self) -> &'static str {
        match self {
            Stabilization::Auto => "auto",
            Stabilization::None => "none",
            Stabilization::Baumgarte { .. } => "baumgarte",
            Stabilization::Projection(_) => "projection",
        }
    }

    /// Baumgarte with `α = β = gain`: critically damped residual dynamics `(d/dt + α)² φ = 0`.
    pub fn baumgarte(gain: f64) -> Self {
        Stabilization::Baumgarte { alpha: gain, beta: gain }
    }
}

impl fmt::Display for Stabilization {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Stabilization::Baumgarte { alpha, beta } => {
                write!(f, "baumgarte(alpha = {alpha}, beta = {beta})")
            }
            other => f.write_str(other.name()),
        }
    }
}

/// `b ← b − 2α r − β² φ` on position rows and `b ← b − α r` on velocity rows; `position_row[i]`
/// is row `i`'s index into `φ` for a position row (see [`crate::projection`]), `r` the velocity
/// residual of all `m` rows.
pub fn baumgarte_correct<C: Dim>(
    alpha: f64,
    beta: f64,
    position_row: &[Option<usize>],
    phi: &OVector<f64, C>,
    r: &OVector<f64, C>,
    m: usize,
    b: &mut OVector<f64, C>,
) where
    DefaultAllocator: Allocator<C>,
{
    for i in 0..m {
        b[i] -= match position_row[i] {
            Some(p) => 2.0 * alpha * r[i] + beta * beta * phi[p],
            None => alpha * r[i],
        };
    }
}
