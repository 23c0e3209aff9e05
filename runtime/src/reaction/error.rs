//! The failures of the reaction solve ([`ReactionError`]).

use std::fmt;

/// Failures of the reaction computation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReactionError {
    /// A NaN or infinity in the named input (`"M"`, `"F"`, `"A"`, `"b"`) or intermediate (`"G"`).
    NonFinite { quantity: &'static str },
    /// The Cholesky factorization of `M` failed.
    MassNotPositiveDefinite,
    /// `G λ = c` has no solution: the constraints at acceleration level contradict each other.
    Inconsistent { residual: f64, relative: f64, rank: usize, rows: usize },
    /// [`ReactionMethod::FullRank`](super::ReactionMethod::FullRank) was asked for but `A` does not
    /// have full row rank.
    RankDeficient { rank: usize, rows: usize },
}

impl fmt::Display for ReactionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ReactionError::NonFinite { quantity } => write!(f, "non-finite value in {quantity}"),
            ReactionError::MassNotPositiveDefinite => write!(f, "mass matrix M is not positive definite"),
            ReactionError::Inconsistent { residual, relative, rank, rows } => write!(
                f,
                "inconsistent constraints: |G λ − c| = {residual:e} (backward error {relative:e}), rank {rank} of {rows} rows"
            ),
            ReactionError::RankDeficient { rank, rows } => {
                write!(f, "constraint matrix A is rank-deficient (rank {rank} of {rows} rows); formula (2.6) does not apply")
            }
        }
    }
}

impl std::error::Error for ReactionError {}
