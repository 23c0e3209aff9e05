//! The reaction of ideal constraints (seed paper §2; docs/design/reactions.md).
//!
//! Given `M u̇ = F + A'λ` and `A u̇ = b` (the first `m` rows of `C`-sized storage):
//! free accelerations `a = M⁻¹F`, residual `c = b − A a`, `G = A M⁻¹ A'`, then
//! `A'λ = A' G⁺ c` (2.5) and `u̇ = a + M⁻¹ A'λ`.
//!
//! How it is computed, and why:
//! - `M = L L'` by nalgebra's `Cholesky` (fixed-size: no allocation); `G = B B'` with
//!   `B' = L⁻¹ A'` obtained by a triangular solve, never by inverting `M`.
//! - `G⁺ c` is never formed. When the system is consistent every solution of `G λ = c` gives the
//!   same `A'λ` (if `G d = 0` then `|L⁻¹ A' d|² = d'G d = 0`, so `A'd = 0`), so the basic solution of
//!   a rank-revealing pivoted Cholesky of `G` (root-free, `L D L'`) gives exactly the paper's
//!   reaction (2.5). With full row rank this *is* (2.6).
//! - Pivots are measured on the equilibrated `S G S` (`S = diag(G_ii^{-1/2})`) without forming it
//!   ([`PivotScale::Equilibrated`](crate::linalg::PivotScale::Equilibrated)), so that the rank
//!   decision does not depend on the scale of each constraint row.
//! - The previous call's decision (pivot order and rank) is tried first ([`PivotMemory`]): along a
//!   motion in one mode it rarely changes, and checking it costs no pivot search.
//! - The consistency residual `|G λ − c|` (of the rows the basic solution leaves out) is always
//!   computed and reported; an inconsistent constraint set is an error
//!   ([`ReactionError::Inconsistent`]), never hidden.
//!
//! The files, bottom to top (each imports only files listed before it, never this module):
//!
//! - `options`, `error`, `stats`: [`ReactionOptions`] and [`ReactionMethod`], [`ReactionError`],
//!   [`ReactionStats`] with its [`BackwardError`];
//! - `residual`: the consistency residual of a basic solution, summed in one order for every
//!   backend, and the consistency test;
//! - `rank`: the rank decision with its [`PivotMemory`], and its revisit below the tolerance;
//! - `solver`: [`ReactionSolver`], its storage and entry points, which hand the rows to
//!   `dense` (all rows together) or `blocks` (block by block, with `band` for a large block of
//!   small bandwidth);
//! - `kernel`: the run-time step of a reaction kernel formed at build time (`G` and `c` from
//!   generated code, the rank decision here, on arrays); generated code calls it through
//!   `crate::__private`.
//!
//! The solver reads the model's description ([`ModelInfo`](crate::model::ModelInfo), its row
//! blocks) but not the [`Model`](crate::model::Model) trait, which sits above: the constructor
//! from a model, [`ReactionSolver::for_model`], and the inputs evaluated from one
//! ([`ReactionInputs`](crate::model::ReactionInputs)) are in `model/reaction_inputs.rs`.

mod band;
mod blocks;
mod dense;
mod error;
pub(crate) mod kernel;
mod options;
mod rank;
mod residual;
mod solver;
mod stats;

pub use band::{takes_band, takes_band_shape, BAND_MIN_ROWS};
pub use error::ReactionError;
pub use options::{ReactionMethod, ReactionOptions};
pub use rank::{PivotMemory, REMEMBERED_ROWS};
pub use solver::{MassInput, ReactionSolver, RowsInput};
pub use stats::{BackwardError, ReactionStats};
