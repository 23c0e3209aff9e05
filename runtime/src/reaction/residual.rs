//! The consistency residual of a basic solution of `G λ = c` and the test on it: the squared
//! norms of the equilibrated system summed row by row in one order for every backend
//! (`ResidualSums`, `residual_sums`), and the backward error that decides consistency
//! (`consistency`).

use super::error::ReactionError;
use super::stats::{BackwardError, ReactionStats};
use crate::linalg::pivoted_cholesky::PivotedCholesky;
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

/// The stats of a solve of the equilibrated `Ĝ μ = ĉ` with residual norms `res`; or
/// [`ReactionError::Inconsistent`] when the backward error
/// `|Ĝ μ − ĉ| / ((tr Ĝ)² |μ|² + |ĉ|²)^{1/2}` is not at most `tol_rel` (NaN included). (The
/// denominator is the Euclidean combination of the usual `‖Ĝ‖ |μ| + |ĉ|`, within a factor √2
/// of it, so that the test needs no square root.) A backward-stable
/// solve of a consistent system has a backward error of a few ε whatever the condition number
/// (a residual relative to `|c|` alone grows with it and flags consistent, ill-conditioned
/// systems); an inconsistent one leaves the part of `ĉ` outside the range of `Ĝ`, O(1).
///
/// With `tol_rel = ∞` (a [`ModeRhs`](crate::motion::ModeRhs), which never rejects a trial state)
/// only a NaN fails the test, and that is told without the division ([`BackwardError::is_nan`]), so
/// that the right-hand side does not wait for it.
#[inline(always)]
pub(crate) fn consistency(
    res: &Residual2,
    rank: usize,
    rows: usize,
    pivoted: bool,
    tol_rel: f64,
) -> Result<ReactionStats, ReactionError> {
    let (residual_sq, backward) = (res.u2, res.backward());
    let within = if tol_rel == f64::INFINITY {
        !backward.is_nan()
    } else {
        matches!(
            backward.squared().partial_cmp(&(tol_rel * tol_rel)),
            Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
        )
    };
    if !within {
        return Err(ReactionError::Inconsistent {
            residual: residual_sq.sqrt(),
            relative: backward.squared().sqrt(),
            rank,
            rows,
        });
    }
    Ok(ReactionStats { rows, rank, residual_sq, backward, pivoted })
}

/// The squared norms of a solve of `G λ = c` that [`consistency`] needs.
///
/// The equilibrated system is `Ĝ μ = ĉ` with `Ĝ = S G S`, `ĉ = S c`, `λ = S μ`,
/// `S² = diag(w)` ([`PivotScale::Equilibrated`](crate::linalg::PivotScale)); its norms come from
/// `G`, `λ`, `c` and `w` directly, without forming it. The norm of `Ĝ` is its trace (the number
/// of nonzero rows, since `Ĝ` has a unit diagonal): for a positive semi-definite matrix it bounds
/// the 2-norm and the Frobenius norm from above, exceeds the Frobenius norm by at most `√m`, and
/// costs `m` products instead of `m²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Residual2 {
    /// `|Ĝ μ − ĉ|²`, `|ĉ|²`, `(tr Ĝ)²`, `|μ|²` of the equilibrated system.
    pub r2: f64,
    pub c2: f64,
    pub g2: f64,
    pub mu2: f64,
    /// `|G λ − c|²` of the unscaled system.
    pub u2: f64,
}

/// Sums of [`Residual2`] over the rows (shared by the generic and the fixed-size residuals).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct ResidualSums {
    r2: f64,
    c2: f64,
    trace: f64,
    mu2: f64,
    u2: f64,
}

/// Both backends sum in the same order (so that their figures agree bit for bit):
/// - `add_row` for every row, in row order;
/// - `add_pivot` for the pivot rows in reverse pivot order, the order in which the back
///   substitution produces `λ`, so that the sum waits for the last `λ_i` only;
/// - `add_left_out` for the rows left out, in pivot order, each `(G λ − c)_i` summed over the
///   pivot columns in reverse pivot order too (the other `λ_j` are 0).
impl ResidualSums {
    /// Row `i` of the system: `c_i`, `G_ii` and `w_i`.
    #[inline(always)]
    pub fn add_row(&mut self, c_i: f64, g_ii: f64, w_i: f64) {
        self.c2 += c_i * c_i * w_i;
        self.trace += g_ii * w_i;
    }

    /// A pivot row `i` of the basic solution: `λ_i` and `G_ii` (the other rows have `λ_i = 0`).
    #[inline(always)]
    pub fn add_pivot(&mut self, lambda_i: f64, g_ii: f64) {
        // μ_i = λ_i / s_i, s_i² = w_i = 1/G_ii (1 for a zero row).
        self.mu2 += lambda_i * lambda_i * if g_ii > 0.0 { g_ii } else { 1.0 };
    }

    /// The residual `s = (G λ − c)_i` of a row `i` left out of the basis, with weight `w_i` (on
    /// the pivot rows the residual counts as 0: see `residual_sums`).
    #[inline(always)]
    pub fn add_left_out(&mut self, s: f64, w_i: f64) {
        self.r2 += s * s * w_i;
        self.u2 += s * s;
    }

    pub fn finish(self) -> Residual2 {
        Residual2 {
            r2: self.r2,
            c2: self.c2,
            g2: self.trace * self.trace,
            mu2: self.mu2,
            u2: self.u2,
        }
    }
}

impl Residual2 {
    /// The backward error of [`consistency`].
    pub fn backward(&self) -> BackwardError {
        BackwardError {
            residual_sq: self.r2,
            scale_sq: self.g2 * self.mu2 + self.c2,
            rhs_sq: self.c2,
        }
    }

    /// The square of the backward error of [`consistency`].
    pub fn backward_error_sq(&self) -> f64 {
        self.backward().squared()
    }
}

/// The sums of [`Residual2`] of the basic solution `λ` of `G λ = c` (first `m` rows) from
/// `factor`, unfinished, so that the blocks of a block solve add theirs
/// ([`ResidualSums::merge`]).
///
/// Only the rows the basic solution leaves out contribute to the residual: on the pivot rows it
/// is the round-off of a backward-stable solve by construction, while a left-out row carries the
/// whole consistency condition (1.3), `(G λ − c)_i = 0` for a row that depends on the pivot rows.
/// A full-rank solve is consistent by definition and has residual 0.
pub(crate) fn residual_sums<C: Dim>(
    g: &OMatrix<f64, C, C>,
    lambda: &OVector<f64, C>,
    c: &OVector<f64, C>,
    factor: &PivotedCholesky<C>,
    m: usize,
) -> ResidualSums
where
    DefaultAllocator: Allocator<C, C> + Allocator<C>,
{
    let w = factor.weights();
    let (pivots, left_out) = factor.perm().split_at(factor.rank());
    let mut sums = ResidualSums::default();
    for i in 0..m {
        sums.add_row(c[i], g[(i, i)], w[i]);
    }
    for &i in pivots.iter().rev() {
        sums.add_pivot(lambda[i], g[(i, i)]);
    }
    for &i in left_out {
        let mut s = -c[i];
        for &j in pivots.iter().rev() {
            s += g[(i, j)] * lambda[j];
        }
        sums.add_left_out(s, w[i]);
    }
    sums
}

impl ResidualSums {
    /// The sums of two disjoint sets of rows together (the trace too: `tr Ĝ` of a block
    /// diagonal `Ĝ` is the sum of the blocks').
    pub(crate) fn merge(&mut self, o: &ResidualSums) {
        self.r2 += o.r2;
        self.c2 += o.c2;
        self.trace += o.trace;
        self.mu2 += o.mu2;
        self.u2 += o.u2;
    }
}
