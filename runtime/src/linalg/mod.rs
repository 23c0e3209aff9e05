//! Small dense linear algebra the runtime needs and nalgebra does not provide in the form needed.
//!
//! - [`pivoted_cholesky`]: a rank-revealing Cholesky with symmetric pivoting (LAPACK `dpstrf`
//!   style) in root-free form `L D L'`, with relative pivots (to the largest diagonal entry, or
//!   equilibrated), plus the unpivoted factorization and the one in a remembered order and rank.
//!   It solves `G λ = c` for a basic solution, which is all the reaction formula (2.5) needs.
//! - [`fixed_cholesky`]: the same factorizations for a size known at compile time, on arrays,
//!   for the reaction kernels of generated code.
//! - [`band_cholesky`]: the unpivoted factorization of a banded `G` in band storage, for the
//!   large blocks of chains (its failure on a small pivot sends the caller to the pivoted one).
//! - [`inverse`](mod@inverse): the inverse of a small dense matrix (Gauss–Jordan, partial
//!   pivoting), for the blocks of `P` the generator leaves to run time;
//! - [`finite`](mod@finite): the vectorizable finiteness test of the hot path;
//! - `lu`: the in-place LU factorization (partial pivoting) of a real or complex matrix, for the
//!   Newton matrices of Radau IIA.
//!
//! The files import each other by file (`super::pivoted_cholesky::…`), never through this
//! module's re-exports, so that no file depends on the folder it is part of.

pub mod band_cholesky;
pub mod finite;
pub mod fixed_cholesky;
pub mod inverse;
pub(crate) mod lu;
pub mod pivoted_cholesky;

pub use band_cholesky::BandCholesky;
pub use finite::all_finite;
pub use fixed_cholesky::FixedCholesky;
pub use inverse::{inverse, invert_in_place};
pub use pivoted_cholesky::{LinalgError, PivotScale, PivotedCholesky};
