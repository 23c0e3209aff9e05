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
//!   ([`PivotScale::Equilibrated`]), so that the rank decision does not depend on the scale of
//!   each constraint row.
//! - The previous call's decision (pivot order and rank) is tried first ([`PivotMemory`]): along a
//!   motion in one mode it rarely changes, and checking it costs no pivot search.
//! - The consistency residual `|G λ − c|` (of the rows the basic solution leaves out) is always
//!   computed and reported; an inconsistent constraint set is an error
//!   ([`ReactionError::Inconsistent`]), never hidden.

use crate::linalg::pivoted_cholesky::{is_above, pivot_weight};
use crate::linalg::{BandCholesky, LinalgError, PivotScale, PivotedCholesky};
use crate::model::RowBlock;
use nalgebra::allocator::Allocator;
use nalgebra::{Cholesky, DefaultAllocator, Dim, OMatrix, OVector, U1};
use std::fmt;

/// Which formula to use for `λ`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ReactionMethod {
    /// The previous call's rank decision first ([`PivotMemory`]: the identity order at full rank,
    /// (2.6), when there is none), the greedy pivoted factorization (2.5) when it no longer holds.
    #[default]
    Auto,
    /// (2.6) only: an error ([`ReactionError::RankDeficient`]) if `G` is (numerically) singular.
    FullRank,
    /// (2.5) always, through the pivoted Cholesky.
    PseudoInverse,
}

/// Tolerances and method of the reaction computation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReactionOptions {
    /// Pivots of the equilibrated `G` (unit diagonal, [`PivotScale::Equilibrated`]) at or below
    /// `rank_tol_rel` are treated as zero (rank decision).
    ///
    /// Default `1e-12`. Why: forming `G = B B'` and eliminating costs a relative round-off of
    /// about `m · ε ≈ 1e-15` of `max G_ii`, which is what a truly dependent row leaves as its Schur
    /// pivot; `1e-12` keeps three orders of margin above that. Pivots of `G` are squares of those of
    /// `B` (`cond G = cond B²`), so a row is declared dependent when its independent part relative
    /// to the others is below about `1e-6`: a constraint set that close to redundancy is redundant for
    /// all practical purposes, and treating it as independent would produce a `λ` amplified by 1e12.
    pub rank_tol_rel: f64,
    /// A backward error of the solve ([`ReactionStats::residual_rel`]) above this is reported as
    /// [`ReactionError::Inconsistent`]. Default `1e-8`.
    pub consistency_tol_rel: f64,
    pub method: ReactionMethod,
}

impl Default for ReactionOptions {
    fn default() -> Self {
        Self { rank_tol_rel: 1e-12, consistency_tol_rel: 1e-8, method: ReactionMethod::Auto }
    }
}

/// Failures of the reaction computation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReactionError {
    /// A NaN or infinity in the named input (`"M"`, `"F"`, `"A"`, `"b"`) or intermediate (`"G"`).
    NonFinite { quantity: &'static str },
    /// The Cholesky factorization of `M` failed.
    MassNotPositiveDefinite,
    /// `G λ = c` has no solution: the constraints at acceleration level contradict each other.
    Inconsistent { residual: f64, relative: f64, rank: usize, rows: usize },
    /// [`ReactionMethod::FullRank`] was asked for but `A` does not have full row rank.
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

/// Figures of one reaction computation.
///
/// The residuals are kept squared, and the backward error as its numerator and denominator:
/// their square roots and the quotient are taken only when they are read
/// ([`residual`](Self::residual), [`residual_rel`](Self::residual_rel)). A square root or a
/// division at the end of the solve costs a noticeable part of a small right-hand side, which
/// needs neither: the figures are read at accepted states only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReactionStats {
    /// Active rows `m`.
    pub rows: usize,
    /// Numerical rank of `A` (of `G`).
    pub rank: usize,
    /// `|G λ − c|₂²`.
    pub residual_sq: f64,
    /// The backward error of the equilibrated system ([`residual_rel`](Self::residual_rel)).
    pub backward: BackwardError,
    /// Whether formula (2.5) was used: a pivot search in this call, or rows left out of the basis.
    pub pivoted: bool,
}

impl ReactionStats {
    /// The figures of a mode without constraint rows.
    pub const UNCONSTRAINED: ReactionStats = ReactionStats {
        rows: 0,
        rank: 0,
        residual_sq: 0.0,
        backward: BackwardError { residual_sq: 0.0, scale_sq: 0.0, rhs_sq: 0.0 },
        pivoted: false,
    };

    /// `|G λ − c|₂`.
    pub fn residual(&self) -> f64 {
        self.residual_sq.sqrt()
    }

    /// The backward error `|Ĝ μ − ĉ| / ((tr Ĝ)² |μ|² + |ĉ|²)^{1/2}` of the equilibrated system
    /// (0 when all are 0): a few ε for a consistent solve, O(1) for contradictory constraints.
    pub fn residual_rel(&self) -> f64 {
        self.residual_rel_sq().sqrt()
    }

    /// The square of [`residual_rel`](Self::residual_rel).
    pub fn residual_rel_sq(&self) -> f64 {
        self.backward.squared()
    }

    /// The residual against the right-hand side alone, `|Ĝ μ − ĉ| / |ĉ|` (equilibrated; 0 when
    /// both are 0, infinite for a residual with `ĉ = 0`): the error of the constraint
    /// accelerations `A u̇ − b` relative to what they should be. Unlike the backward error it is
    /// not made small by a huge `λ`: near a singular configuration a solve can be backward stable
    /// and still leave the constraint accelerations wrong by O(1).
    pub fn residual_rhs_rel(&self) -> f64 {
        let b = &self.backward;
        if b.rhs_sq > 0.0 {
            (b.residual_sq / b.rhs_sq).sqrt()
        } else if b.residual_sq == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }
}

/// The backward error of [`consistency`] as the squares of its numerator, `|Ĝ μ − ĉ|²`, and
/// denominator, `(tr Ĝ)² |μ|² + |ĉ|²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BackwardError {
    pub residual_sq: f64,
    pub scale_sq: f64,
    /// `|ĉ|²`, the right-hand side's part of `scale_sq`.
    pub rhs_sq: f64,
}

impl BackwardError {
    /// The squared backward error: the quotient, 0 for a zero residual over a zero (or NaN)
    /// scale, infinite for a nonzero one.
    pub fn squared(&self) -> f64 {
        if self.scale_sq > 0.0 {
            self.residual_sq / self.scale_sq
        } else if self.residual_sq == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }

    /// Whether [`squared`](Self::squared) is NaN, told without the division: only a quotient
    /// can be (the other branches are constants), and `x / y` with `y > 0` is NaN exactly when
    /// `x` is NaN or both are infinite.
    pub fn is_nan(&self) -> bool {
        self.scale_sq > 0.0
            && (self.residual_sq.is_nan()
                || (self.residual_sq.is_infinite() && self.scale_sq.is_infinite()))
    }
}

fn all_finite<R: Dim, C: Dim>(a: &OMatrix<f64, R, C>, rows: usize) -> bool
where
    DefaultAllocator: Allocator<R, C>,
{
    (0..a.ncols()).all(|j| (0..rows).all(|i| a[(i, j)].is_finite()))
}

/// Modes of up to this many rows remember the pivot order of their last rank decision
/// ([`PivotMemory`]); larger ones remember only whether it was full-rank.
pub const REMEMBERED_ROWS: usize = 32;

/// The rank decision of the previous call, which [`ReactionMethod::Auto`] tries first.
///
/// Why: along a motion in one mode the rank of `A` and a good set of pivot rows rarely change.
/// Refactorizing `G` in the remembered order ([`PivotedCholesky::factor_ordered`]) and checking
/// that the decision still holds costs no pivot search and no swap, and keeps the basic
/// solution's basis from flipping between rows of nearly equal pivots. A decision that no longer
/// holds (a pivot fell to the tolerance or below [`KEEP_ORDER_REL`](crate::linalg::pivoted_cholesky::KEEP_ORDER_REL)
/// of the largest, or a dropped row came back) is made afresh by the greedy pivoted factorization.
/// With nothing remembered, the order tried is the identity at full rank: formula (2.6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PivotMemory {
    order: [u8; REMEMBERED_ROWS],
    /// Rows of the remembered decision (0: none).
    rows: usize,
    rank: usize,
    /// Modes of more than [`REMEMBERED_ROWS`] rows: whether the last decision dropped rows.
    last_deficient: bool,
}

impl Default for PivotMemory {
    fn default() -> Self {
        Self::new()
    }
}

impl PivotMemory {
    pub const fn new() -> Self {
        Self { order: [0; REMEMBERED_ROWS], rows: 0, rank: 0, last_deficient: false }
    }

    /// The order and rank to try for `rows` rows: the remembered ones, or (none remembered for
    /// this row count) the identity at full rank.
    #[inline(always)]
    pub(crate) fn recall(&mut self, rows: usize) -> (&[u8], usize) {
        if self.rows != rows {
            for (k, o) in self.order.iter_mut().enumerate().take(rows) {
                *o = k as u8;
            }
            (self.rows, self.rank) = (rows, rows);
        }
        (&self.order[..rows], self.rank)
    }

    /// The remembered decision: the pivot order (row indices) and the rank; `None` when none
    /// is remembered (or the mode has more than [`REMEMBERED_ROWS`] rows).
    pub fn decision(&self) -> Option<(Vec<usize>, usize)> {
        (self.rows > 0)
            .then(|| (self.order[..self.rows].iter().map(|&o| usize::from(o)).collect(), self.rank))
    }

    /// Whether the remembered decision is `order` with rank `rank`.
    #[inline(always)]
    pub fn holds<const R: usize>(&self, order: &[usize; R], rank: usize) -> bool {
        R <= REMEMBERED_ROWS
            && self.rows == R
            && self.rank == rank
            && (0..R).all(|k| usize::from(self.order[k]) == order[k])
    }

    pub(crate) fn remember(&mut self, perm: &[usize], rank: usize) {
        for (o, &p) in self.order.iter_mut().zip(perm) {
            *o = p as u8;
        }
        (self.rows, self.rank) = (perm.len(), rank);
    }
}

/// The factorizations a rank decision chooses from ([`decide_rank`]), on one matrix `G`.
pub(crate) trait RankRevealing {
    /// Unpivoted; [`LinalgError::SmallPivot`] on a pivot at the tolerance.
    fn unpivoted(&mut self) -> Result<(), LinalgError>;
    /// In `order` (row indices) with rank `rank`; whether the decision holds.
    fn ordered(&mut self, order: &[u8], rank: usize) -> Result<bool, LinalgError>;
    /// Greedy pivoted; the rank.
    fn pivoted(&mut self) -> Result<usize, LinalgError>;
    /// The permutation of the last factorization.
    fn perm(&self) -> &[usize];
}

/// The rank decision of `method` on one matrix `G` of `rows` rows, shared by
/// [`ReactionSolver::solve`] and the fixed-size [`solve_kernel`](crate::kernel::solve_kernel).
/// [`ReactionMethod::Auto`] tries the remembered decision first ([`PivotMemory`], updated here).
pub(crate) fn decide_rank(
    method: ReactionMethod,
    memory: &mut PivotMemory,
    rows: usize,
    f: &mut impl RankRevealing,
) -> Result<usize, ReactionError> {
    let to_reaction_err = |e: LinalgError| match e {
        LinalgError::NonFinite { .. } => ReactionError::NonFinite { quantity: "G" },
        LinalgError::SmallPivot { .. } => {
            unreachable!("pivoted factorization does not fail on small pivots")
        }
    };
    let rank = match method {
        ReactionMethod::PseudoInverse => f.pivoted().map_err(to_reaction_err)?,
        ReactionMethod::FullRank => match f.unpivoted() {
            Ok(()) => rows,
            Err(LinalgError::SmallPivot { .. }) => {
                let rank = f.pivoted().map_err(to_reaction_err)?;
                return Err(ReactionError::RankDeficient { rank, rows });
            }
            Err(e) => return Err(to_reaction_err(e)),
        },
        ReactionMethod::Auto if rows <= REMEMBERED_ROWS => {
            let (order, rank_try) = memory.recall(rows);
            if f.ordered(order, rank_try).map_err(to_reaction_err)? {
                rank_try
            } else {
                let rank = f.pivoted().map_err(to_reaction_err)?;
                memory.remember(f.perm(), rank);
                rank
            }
        }
        ReactionMethod::Auto => {
            let fast = if memory.last_deficient {
                None
            } else {
                match f.unpivoted() {
                    Ok(()) => Some(rows),
                    Err(LinalgError::SmallPivot { .. }) => None,
                    Err(e) => return Err(to_reaction_err(e)),
                }
            };
            let rank = match fast {
                Some(r) => r,
                None => f.pivoted().map_err(to_reaction_err)?,
            };
            memory.last_deficient = rank < rows;
            rank
        }
    };
    Ok(rank)
}

/// Pivots below this relative size are taken for round-off of exactly dependent rows: eliminating
/// `m ≲ 10` rows of `G = B B'` leaves about `m·ε ≈ 2e-15` of `max G_ii` where a row depends on the
/// others; keeping such a pivot would amplify the drift's inconsistency by its inverse.
pub(crate) const RANK_TOL_FLOOR: f64 = 1e-13;

/// A rank decision below the row count is revisited when the basic solution leaves a backward
/// error ([`consistency`]) above this: the pivot that was dropped carried a part of `c`.
pub(crate) const DROPPED_RESIDUAL_REL: f64 = 1e-12;

/// Whether the rank `rank < rows` decided at `tol_rel` should be revisited at
/// [`RANK_TOL_FLOOR`]: constraints that are nearly dependent (a Schur pivot between
/// `RANK_TOL_FLOOR` and `rank_tol_rel`, e.g. a linkage close to a singular configuration) but not
/// redundant. Dropping such a pivot would make the system inconsistent (the error, or a wrong
/// reaction); keeping it gives the reaction of the independent constraints, with `λ` amplified by
/// the large condition number, which is what the equations say there. Exactly redundant rows (the
/// seed's S1) have pivots at round-off, below the floor, and keep their rank: `dropped_pivot`
/// (the largest pivot left out, relative) tells without refactorizing, so that the redundant
/// modes pay nothing for this.
/// (`res` is the residual of the decision.)
#[inline(always)]
pub(crate) fn revisit_rank(
    method: ReactionMethod,
    rank: usize,
    rows: usize,
    dropped_pivot: f64,
    res: &Residual2,
) -> bool {
    method != ReactionMethod::FullRank
        && rank < rows
        && dropped_pivot > RANK_TOL_FLOOR
        && res.backward_error_sq() > DROPPED_RESIDUAL_REL * DROPPED_RESIDUAL_REL
}

/// The stats of a solve of the equilibrated `Ĝ μ = ĉ` with residual norms `res`; or
/// [`ReactionError::Inconsistent`] when the backward error
/// `|Ĝ μ − ĉ| / ((tr Ĝ)² |μ|² + |ĉ|²)^{1/2}` is not at most `tol_rel` (NaN included). (The
/// denominator is the Euclidean combination of the usual `‖Ĝ‖ |μ| + |ĉ|`, within a factor √2
/// of it, so that the test needs no square root.) A backward-stable
/// solve of a consistent system has a backward error of a few ε whatever the condition number
/// (a residual relative to `|c|` alone grows with it and flags consistent, ill-conditioned
/// systems); an inconsistent one leaves the part of `ĉ` outside the range of `Ĝ`, O(1).
///
/// With `tol_rel = ∞` (a [`ModeRhs`](crate::ModeRhs), which never rejects a trial state) only
/// a NaN fails the test, and that is told without the division
/// ([`BackwardError::is_nan`]), so that the right-hand side does not wait for it.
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

/// What [`revisit_rank`] may change in a generic solve of one system (all rows, or a block):
/// its factor and `λ`, their spares, the rank memory and the count of kept pivots.
struct Retry<'a, C: Dim>
where
    DefaultAllocator: Allocator<C, C> + Allocator<C>,
{
    factor: &'a mut PivotedCholesky<C>,
    factor_retry: &'a mut PivotedCholesky<C>,
    lambda: &'a mut OVector<f64, C>,
    lambda_retry: &'a mut OVector<f64, C>,
    memory: &'a mut PivotMemory,
    near_singular: &'a mut usize,
}

impl<C: Dim> Retry<'_, C>
where
    DefaultAllocator: Allocator<C, C> + Allocator<C>,
{
    /// The decision `rank` on the leading `m × m` of `g` (with residual `sums`), or, when a
    /// dropped pivot carried part of `c` ([`revisit_rank`]), the one at [`RANK_TOL_FLOOR`] if it
    /// keeps more rows and leaves a smaller backward error; then the factor and `λ` are swapped
    /// in, remembered and counted. Otherwise the first decision stands, with its factor.
    fn revisit(
        self,
        method: ReactionMethod,
        g: &OMatrix<f64, C, C>,
        c: &OVector<f64, C>,
        m: usize,
        rank: usize,
        sums: ResidualSums,
    ) -> Result<(usize, ResidualSums), ReactionError> {
        let res = sums.finish();
        if !revisit_rank(method, rank, m, self.factor.dropped_pivot(), &res) {
            return Ok((rank, sums));
        }
        let to_err = |_| ReactionError::NonFinite { quantity: "G" };
        let rank_kept = self.factor_retry.factor_pivoted(g, m, RANK_TOL_FLOOR).map_err(to_err)?;
        self.factor_retry.solve_basic(c, self.lambda_retry);
        let kept = residual_sums(g, self.lambda_retry, c, self.factor_retry, m);
        if rank_kept > rank && kept.finish().backward_error_sq() < res.backward_error_sq() {
            std::mem::swap(self.lambda, self.lambda_retry);
            std::mem::swap(self.factor, self.factor_retry);
            self.memory.remember(self.factor.perm(), rank_kept);
            *self.near_singular += 1;
            return Ok((rank_kept, kept));
        }
        Ok((rank, sums))
    }
}

/// [`RankRevealing`] on the generic factorization of the leading `m × m` block of `g`.
struct GenericRank<'a, C: Dim>
where
    DefaultAllocator: Allocator<C, C> + Allocator<C>,
{
    factor: &'a mut PivotedCholesky<C>,
    g: &'a OMatrix<f64, C, C>,
    /// Storage for an order as `factor_ordered` takes it (`C` entries).
    order: &'a mut [usize],
    m: usize,
    tol: f64,
}

impl<C: Dim> RankRevealing for GenericRank<'_, C>
where
    DefaultAllocator: Allocator<C, C> + Allocator<C>,
{
    fn unpivoted(&mut self) -> Result<(), LinalgError> {
        self.factor.factor_unpivoted(self.g, self.m, self.tol)
    }
    fn ordered(&mut self, order: &[u8], rank: usize) -> Result<bool, LinalgError> {
        for (o, &r) in self.order.iter_mut().zip(order) {
            *o = r as usize;
        }
        self.factor.factor_ordered(self.g, self.m, &self.order[..self.m], rank, self.tol)
    }
    fn pivoted(&mut self) -> Result<usize, LinalgError> {
        self.factor.factor_pivoted(self.g, self.m, self.tol)
    }
    fn perm(&self) -> &[usize] {
        self.factor.perm()
    }
}

/// What a block's own path (one row, band storage) did with it.
enum BlockPath {
    /// Solved: its rank and residual sums, `λ` in `lambda_block`.
    Solved((usize, ResidualSums)),
    /// Not a block for the path: the dense factorization takes it.
    Dense,
    /// The band factorization met a pivot at or below the tolerance: the block's `G` is in the
    /// band, for the dense pivoted factorization.
    DenseFromBand,
}

/// Blocks of more rows than this take the band path when their bandwidth is small enough
/// ([`takes_band`]). Smaller blocks keep the dense factorization with its remembered pivot
/// order ([`PivotMemory`]), which the band path, unpivoted, does not have.
pub const BAND_MIN_ROWS: usize = REMEMBERED_ROWS;

/// Whether `block` is factored in band storage: more than [`BAND_MIN_ROWS`] rows and a
/// bandwidth `w` with `4 (w + 1) ≤ rows`, where `m w²` is at most a sixteenth of the dense
/// `m³`.
pub fn takes_band(block: &RowBlock) -> bool {
    takes_band_shape(block.rows.len(), block.bandwidth)
}

/// [`takes_band`] of a block of `rows` rows and bandwidth `bandwidth` (for the generator,
/// which decides whether to emit a single block).
pub const fn takes_band_shape(rows: usize, bandwidth: usize) -> bool {
    rows > BAND_MIN_ROWS && 4 * (bandwidth + 1) <= rows
}

/// `Σ x_p y_q` over the columns the ascending patterns `pa` (values `x`) and `pb` (values `y`)
/// share, in ascending order: the dense product over all columns less its zero terms.
#[inline(always)]
fn pattern_dot(pa: &[usize], x: &[f64], pb: &[usize], y: &[f64]) -> f64 {
    if std::ptr::eq(pa, pb) {
        let mut s = 0.0;
        for p in 0..pa.len() {
            s += x[p] * y[p];
        }
        return s;
    }
    let (mut p, mut q, mut s) = (0, 0, 0.0);
    while p < pa.len() && q < pb.len() {
        match pa[p].cmp(&pb[q]) {
            std::cmp::Ordering::Less => p += 1,
            std::cmp::Ordering::Greater => q += 1,
            std::cmp::Ordering::Equal => {
                s += x[p] * y[q];
                p += 1;
                q += 1;
            }
        }
    }
    s
}

/// `M` as the caller has it: the matrix, or the diagonal of an `M` diagonal by structure
/// ([`Model::diagonal_mass`](crate::Model::diagonal_mass)).
#[derive(Clone, Copy, Debug)]
pub enum MassInput<'a, U: Dim>
where
    DefaultAllocator: Allocator<U, U> + Allocator<U>,
{
    Matrix(&'a OMatrix<f64, U, U>),
    Diagonal(&'a OVector<f64, U>),
}

/// The mode's rows of `A` as the caller has them: the first `m` rows of the matrix, or each
/// block's rows over their patterns, block after block
/// ([`Model::constraint_accel_packed`](crate::Model::constraint_accel_packed)).
#[derive(Clone, Copy, Debug)]
pub enum RowsInput<'a, C: Dim, U: Dim>
where
    DefaultAllocator: Allocator<C, U>,
{
    Matrix(&'a OMatrix<f64, C, U>),
    Packed(&'a [f64]),
}

/// Workspace computing the reaction for systems with `U` velocities and up to `C` rows.
/// Construct once; [`ReactionSolver::solve`] does not allocate (for `Dyn` sizes too: `M` is
/// factored in recycled storage), except on its error paths.
#[derive(Clone, Debug)]
pub struct ReactionSolver<U: Dim, C: Dim>
where
    DefaultAllocator:
        Allocator<U, U> + Allocator<U> + Allocator<C> + Allocator<C, C> + Allocator<U, C>,
{
    pub options: ReactionOptions,
    chol: Option<Cholesky<f64, U>>,
    /// Storage for the next factorization of `M` (the previous factor's, recycled), so that
    /// `solve` does not allocate for `Dyn` sizes either.
    spare: Option<OMatrix<f64, U, U>>,
    /// A second buffer, used once: by the second call, when the first factor is still kept.
    reserve: Option<OMatrix<f64, U, U>>,
    /// `B' = L⁻¹ A'` (first `m` columns).
    bt: OMatrix<f64, U, C>,
    g: OMatrix<f64, C, C>,
    /// The factorization of `G`, pivots measured on the equilibrated system, and one for a
    /// revisited rank decision ([`revisit_rank`]).
    factor: PivotedCholesky<C>,
    factor_retry: PivotedCholesky<C>,
    a_free: OVector<f64, U>,
    c: OVector<f64, C>,
    lambda: OVector<f64, C>,
    /// `λ` of a revisited rank decision ([`revisit_rank`]).
    lambda_retry: OVector<f64, C>,
    /// Solves in which a pivot below `rank_tol_rel` was kept (nearly dependent constraints).
    pub near_singular: usize,
    /// Blocks solved in band storage ([`takes_band`]), for reports and tests.
    pub banded: usize,
    /// The diagonal of a diagonal `M` (`diagonal_mass`), and `1/√M_jj` (block solve).
    mass_diag: OVector<f64, U>,
    mass_inv_sqrt: OVector<f64, U>,
    reaction: OVector<f64, U>,
    udot: OVector<f64, U>,
    tmp_u: OVector<f64, U>,
    rows: usize,
    memory: PivotMemory,
    /// Work storage of [`GenericRank`] (`C` entries, allocated once).
    order: Vec<usize>,
    /// `M` is diagonal by structure (known at build time): divide instead of factorizing.
    pub diagonal_mass: bool,
    /// Per block of [`solve_in_blocks`](Self::solve_in_blocks), its last rank decision
    /// (sized once for the model's mode with the most blocks).
    block_memory: Vec<PivotMemory>,
    /// A block's `c` and `λ` (leading entries), and `λ` of a revisited block decision.
    c_block: OVector<f64, C>,
    lambda_block: OVector<f64, C>,
    /// A block's rows of `B' = L⁻¹A'`, each over its pattern, one after the other
    /// ([`RowBlock::pattern_start`]; sized once for the model's largest block).
    bt_packed: Vec<f64>,
    /// All blocks' rows of `A` over their patterns, block after block (sized once for the
    /// model's mode with the most).
    a_packed: Vec<f64>,
    /// `G` of a large banded block, and its factorization.
    band: BandCholesky,
}

/// `M` as the solve uses it: its Cholesky factor, or (diagonal by structure) itself.
enum MassFactor<U: Dim>
where
    DefaultAllocator: Allocator<U, U>,
{
    Dense(Cholesky<f64, U>),
    Diagonal,
}

impl<U: Dim> MassFactor<U>
where
    DefaultAllocator: Allocator<U, U> + Allocator<U>,
{
    /// `v ← M⁻¹ v` (`diag`: the diagonal of a diagonal `M`).
    fn solve_m(&self, diag: &OVector<f64, U>, v: &mut OVector<f64, U>) {
        match self {
            MassFactor::Dense(chol) => chol.solve_mut(v),
            MassFactor::Diagonal => {
                for i in 0..v.nrows() {
                    v[i] /= diag[i];
                }
            }
        }
    }

    /// `X ← L⁻¹ X` with `M = L L'` (`L = M^{1/2}` for a diagonal `M`); `false` if singular.
    fn solve_l<C: Dim>(&self, diag: &OVector<f64, U>, x: &mut OMatrix<f64, U, C>) -> bool
    where
        DefaultAllocator: Allocator<U, C>,
    {
        match self {
            MassFactor::Dense(chol) => chol.l_dirty().solve_lower_triangular_mut(x),
            MassFactor::Diagonal => {
                for i in 0..x.nrows() {
                    let s = 1.0 / diag[i].sqrt();
                    for j in 0..x.ncols() {
                        x[(i, j)] *= s;
                    }
                }
                true
            }
        }
    }
}

impl<U: Dim, C: Dim> ReactionSolver<U, C>
where
    DefaultAllocator: Allocator<U, U>
        + Allocator<U>
        + Allocator<C>
        + Allocator<C, C>
        + Allocator<U, C>
        + Allocator<C, U>,
{
    pub fn new(u: U, c: C, options: ReactionOptions) -> Self {
        Self {
            options,
            chol: None,
            spare: Some(OMatrix::zeros_generic(u, u)),
            reserve: Some(OMatrix::zeros_generic(u, u)),
            bt: OMatrix::zeros_generic(u, c),
            g: OMatrix::zeros_generic(c, c),
            factor: PivotedCholesky::with_scale(c, PivotScale::Equilibrated),
            factor_retry: PivotedCholesky::with_scale(c, PivotScale::Equilibrated),
            a_free: OVector::zeros_generic(u, U1),
            c: OVector::zeros_generic(c, U1),
            lambda: OVector::zeros_generic(c, U1),
            lambda_retry: OVector::zeros_generic(c, U1),
            near_singular: 0,
            banded: 0,
            mass_diag: OVector::zeros_generic(u, U1),
            mass_inv_sqrt: OVector::zeros_generic(u, U1),
            reaction: OVector::zeros_generic(u, U1),
            udot: OVector::zeros_generic(u, U1),
            tmp_u: OVector::zeros_generic(u, U1),
            rows: 0,
            memory: PivotMemory::new(),
            order: vec![0; c.value()],
            diagonal_mass: false,
            block_memory: Vec::new(),
            c_block: OVector::zeros_generic(c, U1),
            lambda_block: OVector::zeros_generic(c, U1),
            bt_packed: Vec::new(),
            a_packed: Vec::new(),
            band: BandCholesky::new(PivotScale::Equilibrated),
        }
    }

    /// A solver sized for `model`, using its structure (a diagonal `M` is divided, not factored).
    pub fn for_model<M>(model: &M, options: ReactionOptions) -> Self
    where
        M: crate::Model<U = U, C = C>,
        DefaultAllocator: crate::ModelAllocator<M::Q, U, C, M::X>,
    {
        let d = model.dims();
        let mut solver = Self::new(d.u, d.c, options);
        solver.diagonal_mass = model.info().mass_diagonal;
        if solver.diagonal_mass {
            // A diagonal `M` is divided, never factored: no storage for its factor (`n²`
            // entries each).
            solver.spare = None;
            solver.reserve = None;
        }
        let modes = model.info().modes;
        let blocks = modes.iter().map(|m| m.blocks.len()).max().unwrap_or(0);
        solver.block_memory = vec![PivotMemory::new(); blocks];
        for block in modes.iter().flat_map(|m| m.blocks) {
            solver.reserve_block(block);
        }
        let packed = modes.iter().map(|m| m.packed_len()).max().unwrap_or(0);
        solver.a_packed = vec![0.0; packed];
        solver
    }

    /// Storage for `block` (its packed `B'`, and its band if it takes the band path): the
    /// allocation `solve_in_blocks` would otherwise make at its first call with it.
    fn reserve_block(&mut self, block: &RowBlock) {
        let len = block.pattern_len();
        if self.bt_packed.len() < len {
            self.bt_packed.resize(len, 0.0);
        }
        if takes_band(block) {
            self.band.reserve(block.rows.len(), block.bandwidth);
        }
    }

    /// Computes `λ`, `A'λ` and `u̇` for `M u̇ = F + A'λ`, `A u̇ = b`, using the first `m` rows of
    /// `a_mat` and `b`.
    pub fn solve(
        &mut self,
        m: usize,
        mass: &OMatrix<f64, U, U>,
        force: &OVector<f64, U>,
        a_mat: &OMatrix<f64, C, U>,
        b: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        self.solve_in_blocks(&[], m, mass, force, a_mat, b)
    }

    /// [`solve`](Self::solve) for a mode whose rows fall into `blocks` that `G = A M⁻¹A'` does
    /// not couple ([`ModeInfo::blocks`](crate::ModeInfo::blocks), found at build time from the
    /// structure of `A` and `M`; docs/design/reactions.md#blocks). `G` is formed and factorized
    /// block by block, each row over its own pattern, with the same rank rule, memory and
    /// revisit per block, and one consistency test over all rows: the result is formula (2.5)
    /// of the whole system, in time that grows with the blocks' sizes and bandwidths, not with
    /// the mode's. A block of one row is a division; a large block of small bandwidth is
    /// factored in band storage ([`BandCholesky`]) while its pivots stay above the tolerance.
    /// With `blocks` empty (not known), the dense solve.
    pub fn solve_in_blocks(
        &mut self,
        blocks: &[RowBlock],
        m: usize,
        mass: &OMatrix<f64, U, U>,
        force: &OVector<f64, U>,
        a_mat: &OMatrix<f64, C, U>,
        b: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        self.solve_from(blocks, m, MassInput::Matrix(mass), force, RowsInput::Matrix(a_mat), b)
    }

    /// [`solve_in_blocks`](Self::solve_in_blocks) from `M` and `A` in the form the caller has
    /// them: a diagonal `M` as its diagonal, and `A` over the blocks' row patterns
    /// ([`RowsInput::Packed`], which needs `blocks`). The same operations on the same numbers
    /// as from the matrices, so the same result bit for bit; a large model then never touches
    /// its `n²` entries of `M` nor its `m n` of `A`.
    pub fn solve_from(
        &mut self,
        blocks: &[RowBlock],
        m: usize,
        mass: MassInput<'_, U>,
        force: &OVector<f64, U>,
        a: RowsInput<'_, C, U>,
        b: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        assert!(m <= b.nrows(), "ReactionSolver: {m} rows exceed the storage");
        let blocked = !blocks.is_empty();
        if blocked {
            debug_assert_eq!(blocks.iter().map(|b| b.rows.len()).sum::<usize>(), m);
        }
        assert!(
            blocked || matches!(a, RowsInput::Matrix(_)),
            "ReactionSolver: rows of A over row patterns need the mode's blocks"
        );
        let n = force.nrows();
        self.rows = m;
        let diagonal = self.diagonal_mass || matches!(mass, MassInput::Diagonal(_));
        // A diagonal `M` by structure has zeros off the diagonal: its diagonal is what to check.
        // Its diagonal is read once, into a vector: a large `Dyn` `M` has its diagonal entries
        // a page apart.
        let mass_finite = match mass {
            MassInput::Diagonal(d) => {
                self.mass_diag.copy_from(d);
                self.mass_diag.iter().all(|m| m.is_finite())
            }
            MassInput::Matrix(mass) if diagonal => {
                for i in 0..n {
                    self.mass_diag[i] = mass[(i, i)];
                }
                self.mass_diag.iter().all(|m| m.is_finite())
            }
            MassInput::Matrix(mass) => all_finite(mass, n),
        };
        if !mass_finite {
            return Err(ReactionError::NonFinite { quantity: "M" });
        }
        if !force.iter().all(|v| v.is_finite()) {
            return Err(ReactionError::NonFinite { quantity: "F" });
        }
        let a_finite = match a {
            RowsInput::Packed(packed) => self.load_packed_a(blocks, packed),
            // Each row's pattern of `A`, read once into packed storage, where the blocks' loop
            // reads it: the entries of a row of a large `Dyn` `A` lie a page apart.
            RowsInput::Matrix(a_mat) if blocked => self.gather_a(blocks, a_mat),
            RowsInput::Matrix(a_mat) => all_finite(a_mat, m),
        };
        if !a_finite {
            return Err(ReactionError::NonFinite { quantity: "A" });
        }
        if !(0..m).all(|i| b[i].is_finite()) {
            return Err(ReactionError::NonFinite { quantity: "b" });
        }

        let chol = match mass {
            MassInput::Matrix(mass) if !diagonal => {
                // M = L L', factored in recycled storage (a clone only if an error path, or a
                // solver made for a diagonal `M`, left none).
                let mut work = self
                    .spare
                    .take()
                    .or_else(|| self.reserve.take())
                    .unwrap_or_else(|| mass.clone());
                work.copy_from(mass);
                MassFactor::Dense(
                    Cholesky::new(work).ok_or(ReactionError::MassNotPositiveDefinite)?,
                )
            }
            _ => {
                if !self.mass_diag.iter().all(|&m| m > 0.0) {
                    return Err(ReactionError::MassNotPositiveDefinite);
                }
                if blocked {
                    // `L⁻¹ = M^{-1/2}` for the blocks' `B'`, in one pass over a contiguous
                    // vector.
                    for (s, &m) in self.mass_inv_sqrt.iter_mut().zip(self.mass_diag.iter()) {
                        *s = 1.0 / m.sqrt();
                    }
                }
                MassFactor::Diagonal
            }
        };
        // a = M⁻¹ F
        self.a_free.copy_from(force);
        chol.solve_m(&self.mass_diag, &mut self.a_free);
        self.lambda.fill(0.0);
        self.reaction.fill(0.0);

        if m == 0 {
            self.udot.copy_from(&self.a_free);
            self.store_cholesky(chol);
            return Ok(ReactionStats::UNCONSTRAINED);
        }
        let stats = match a {
            RowsInput::Matrix(a_mat) if !blocked => self.solve_dense(m, &chol, a_mat, b)?,
            _ => self.solve_blocks(blocks, m, &chol, b)?,
        };
        self.tmp_u.copy_from(&self.reaction);
        chol.solve_m(&self.mass_diag, &mut self.tmp_u);
        self.udot.copy_from(&self.a_free);
        self.udot += &self.tmp_u;
        if !self.udot.iter().all(|v| v.is_finite()) {
            return Err(ReactionError::NonFinite { quantity: "u̇" });
        }
        self.store_cholesky(chol);
        Ok(stats)
    }

    /// `λ` and `A'λ` (in `self.reaction`) of all `m` rows solved together.
    fn solve_dense(
        &mut self,
        m: usize,
        chol: &MassFactor<U>,
        a_mat: &OMatrix<f64, C, U>,
        b: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        let n = self.udot.nrows();

        // c = b − A a
        for i in 0..m {
            let mut s = b[i];
            for j in 0..n {
                s -= a_mat[(i, j)] * self.a_free[j];
            }
            self.c[i] = s;
        }
        // B' = L⁻¹ A' (columns beyond m zeroed so the triangular solve stays finite).
        self.bt.fill(0.0);
        for i in 0..m {
            for j in 0..n {
                self.bt[(j, i)] = a_mat[(i, j)];
            }
        }
        if !chol.solve_l(&self.mass_diag, &mut self.bt) {
            return Err(ReactionError::MassNotPositiveDefinite);
        }
        // G = B B' (leading m × m, symmetric).
        for i in 0..m {
            for j in 0..=i {
                let gij = self.bt.column(i).dot(&self.bt.column(j));
                self.g[(i, j)] = gij;
                self.g[(j, i)] = gij;
            }
        }

        let tol = self.options.rank_tol_rel;
        let mut rr =
            GenericRank { factor: &mut self.factor, g: &self.g, order: &mut self.order, m, tol };
        let rank = decide_rank(self.options.method, &mut self.memory, m, &mut rr)?;
        self.factor.solve_basic(&self.c, &mut self.lambda);
        let sums = residual_sums(&self.g, &self.lambda, &self.c, &self.factor, m);
        let (rank, sums) = Retry {
            factor: &mut self.factor,
            factor_retry: &mut self.factor_retry,
            lambda: &mut self.lambda,
            lambda_retry: &mut self.lambda_retry,
            memory: &mut self.memory,
            near_singular: &mut self.near_singular,
        }
        .revisit(self.options.method, &self.g, &self.c, m, rank, sums)?;
        let res = sums.finish();
        let stats = consistency(
            &res,
            rank,
            m,
            self.factor.was_pivoted(),
            self.options.consistency_tol_rel,
        )?;

        // A'λ.
        for j in 0..n {
            let mut s = 0.0;
            for i in 0..m {
                s += a_mat[(i, j)] * self.lambda[i];
            }
            self.reaction[j] = s;
        }
        Ok(stats)
    }

    /// `λ` and `A'λ` (in `self.reaction`, zero on entry) block by block. Each block's `G` is
    /// formed in the leading entries of `self.g` over the block's columns only, as the dense
    /// solve forms it (`B' = L⁻¹A'` restricted to the block: `L` has no entry between
    /// components of `M`, so the forward substitution over the block's columns in their order
    /// is the dense one's, less its zero terms).
    fn solve_blocks(
        &mut self,
        blocks: &[RowBlock],
        m: usize,
        chol: &MassFactor<U>,
        b: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        if self.block_memory.len() < blocks.len() {
            // Only for a model whose `ModelInfo` was not the one the solver was sized for.
            self.block_memory.resize(blocks.len(), PivotMemory::new());
        }
        let tol = self.options.rank_tol_rel;
        let method = self.options.method;
        let (mut rank, mut pivoted) = (0, false);
        let mut sums = ResidualSums::default();
        // `L` of a factored `M` (`None`: diagonal, divided).
        let l = match chol {
            MassFactor::Dense(ch) => Some(ch.l_dirty()),
            MassFactor::Diagonal => None,
        };
        // Where each block's rows start in `a_packed` (as `gather_a` stored them).
        let mut base = 0;
        for (k, block) in blocks.iter().enumerate() {
            let rows = block.rows;
            let a_base = base;
            base += block.pattern_len();
            if rows.is_empty() {
                continue;
            }
            let mb = rows.len();
            // c = b − A a, and B' = L⁻¹A', each row over its pattern (`L` has no entry between
            // components of `M`, so the forward substitution over the pattern in its order is
            // the dense one's, less its zero terms).
            for (bi, &i) in rows.iter().enumerate() {
                let (pat, off) = (block.row_pattern(bi), block.pattern_start(bi));
                let a_row = &self.a_packed[a_base + off..a_base + off + pat.len()];
                let mut s = b[i];
                for (&j, &a_ij) in pat.iter().zip(a_row) {
                    s -= a_ij * self.a_free[j];
                }
                self.c[i] = s;
                self.c_block[bi] = s;
                for (p, &j) in pat.iter().enumerate() {
                    let mut x = a_row[p];
                    if let Some(l) = l {
                        for (pl, &jl) in pat[..p].iter().enumerate() {
                            x -= l[(j, jl)] * self.bt_packed[off + pl];
                        }
                        x /= l[(j, j)];
                    } else {
                        x *= self.mass_inv_sqrt[j];
                    }
                    self.bt_packed[off + p] = x;
                }
            }
            let path = match self.solve_single_row(block, tol) {
                Some(single) => {
                    pivoted |= method == ReactionMethod::PseudoInverse;
                    BlockPath::Solved(single)
                }
                None => self.solve_banded(block, k, method, tol)?,
            };
            let (rank_b, block_sums) = if let BlockPath::Solved(solved) = path {
                solved
            } else {
                // Dense within the block: `G` in the leading entries of `self.g` (from the
                // band if the band path formed it and met a small pivot).
                self.form_block_g(block, matches!(path, BlockPath::DenseFromBand));
                let mut rr = GenericRank {
                    factor: &mut self.factor,
                    g: &self.g,
                    order: &mut self.order,
                    m: mb,
                    tol,
                };
                let rank_b = decide_rank(method, &mut self.block_memory[k], mb, &mut rr)?;
                self.factor.solve_basic_leading(&self.c_block, &mut self.lambda_block);
                // The block's own revisit: its rows, its backward error.
                let block_sums =
                    residual_sums(&self.g, &self.lambda_block, &self.c_block, &self.factor, mb);
                let (rank_b, block_sums) = Retry {
                    factor: &mut self.factor,
                    factor_retry: &mut self.factor_retry,
                    lambda: &mut self.lambda_block,
                    lambda_retry: &mut self.lambda_retry,
                    memory: &mut self.block_memory[k],
                    near_singular: &mut self.near_singular,
                }
                .revisit(method, &self.g, &self.c_block, mb, rank_b, block_sums)?;
                pivoted |= self.factor.was_pivoted();
                (rank_b, block_sums)
            };
            sums.merge(&block_sums);
            rank += rank_b;
            // λ of the block's rows, and their part of A'λ (each row's pattern only: every
            // other entry of the row is a structural zero). Rows in ascending order, as the
            // dense sum takes them.
            for (bi, &i) in rows.iter().enumerate() {
                let l = self.lambda_block[bi];
                self.lambda[i] = l;
                let (pat, off) = (block.row_pattern(bi), a_base + block.pattern_start(bi));
                for (&j, &a_ij) in pat.iter().zip(&self.a_packed[off..]) {
                    self.reaction[j] += a_ij * l;
                }
            }
        }
        consistency(&sums.finish(), rank, m, pivoted, self.options.consistency_tol_rel)
    }

    /// Sizes `a_packed` and each block's storage for `blocks` (only for a model whose
    /// `ModelInfo` was not the one the solver was sized for); the entries of all their patterns.
    fn size_for_blocks(&mut self, blocks: &[RowBlock]) -> usize {
        let total: usize = blocks.iter().map(|bl| bl.pattern_len()).sum();
        if self.a_packed.len() < total {
            self.a_packed.resize(total, 0.0);
        }
        for block in blocks {
            if self.bt_packed.len() < block.pattern_len() {
                self.reserve_block(block);
            }
        }
        total
    }

    /// Copies each block's rows of `A` over their patterns into `a_packed` (block after block);
    /// whether all are finite.
    fn gather_a(&mut self, blocks: &[RowBlock], a_mat: &OMatrix<f64, C, U>) -> bool {
        self.size_for_blocks(blocks);
        let mut finite = true;
        let mut k = 0;
        for block in blocks {
            for (bi, &i) in block.rows.iter().enumerate() {
                for &j in block.row_pattern(bi) {
                    let x = a_mat[(i, j)];
                    finite &= x.is_finite();
                    self.a_packed[k] = x;
                    k += 1;
                }
            }
        }
        finite
    }

    /// `A` over the blocks' row patterns as the caller packed it, into `a_packed`; whether all
    /// its entries are finite.
    fn load_packed_a(&mut self, blocks: &[RowBlock], packed: &[f64]) -> bool {
        let total = self.size_for_blocks(blocks);
        assert!(
            packed.len() >= total,
            "ReactionSolver: {} entries of A over row patterns, the blocks have {total}",
            packed.len()
        );
        self.a_packed[..total].copy_from_slice(&packed[..total]);
        self.a_packed[..total].iter().all(|x| x.is_finite())
    }

    /// A block of one row with a pivot above the tolerance: `G` is the scalar `|B'|²` and
    /// `λ = c / G`, as the factorization would give it (the same weight, pivot test, reciprocal
    /// and sums). `None` for a longer block, or a row whose pivot is not above `tol` (zero:
    /// the general path decides it).
    #[inline(always)]
    fn solve_single_row(&mut self, block: &RowBlock, tol: f64) -> Option<(usize, ResidualSums)> {
        if block.rows.len() != 1 {
            return None;
        }
        let x = &self.bt_packed[..block.pattern_len()];
        let mut g = 0.0;
        for &v in x {
            g += v * v;
        }
        let w = pivot_weight(PivotScale::Equilibrated, g, g);
        if !is_above(g * w, tol) || !g.is_finite() {
            return None;
        }
        let c = self.c_block[0];
        let lambda = c * (1.0 / g);
        self.lambda_block[0] = lambda;
        let mut sums = ResidualSums::default();
        sums.add_row(c, g, w);
        sums.add_pivot(lambda, g);
        Some((1, sums))
    }

    /// A large block of small bandwidth ([`takes_band`]) factored in band storage without
    /// pivoting, as the dense solve of a large block tries first (`Auto` when the block's last
    /// decision kept all rows, and `FullRank`). After a pivot at or below the tolerance
    /// ([`BlockPath::DenseFromBand`]) the block's memory says deficient, so that `Auto` goes straight
    /// to the pivoted factorization.
    fn solve_banded(
        &mut self,
        block: &RowBlock,
        k: usize,
        method: ReactionMethod,
        tol: f64,
    ) -> Result<BlockPath, ReactionError> {
        if !takes_band(block)
            || method == ReactionMethod::PseudoInverse
            || (method == ReactionMethod::Auto && self.block_memory[k].last_deficient)
        {
            return Ok(BlockPath::Dense);
        }
        let (mb, w) = (block.rows.len(), block.bandwidth);
        self.band.start(mb, w);
        for bi in 0..mb {
            let (pi, oi) = (block.row_pattern(bi), block.pattern_start(bi));
            for bj in bi.saturating_sub(w)..=bi {
                let (pj, oj) = (block.row_pattern(bj), block.pattern_start(bj));
                let g = pattern_dot(pi, &self.bt_packed[oi..], pj, &self.bt_packed[oj..]);
                self.band.set(bi, bj, g);
            }
        }
        match self.band.factor(tol) {
            Ok(()) => {}
            Err(LinalgError::NonFinite { .. }) => {
                return Err(ReactionError::NonFinite { quantity: "G" });
            }
            Err(LinalgError::SmallPivot { .. }) => {
                self.block_memory[k].last_deficient = true;
                return Ok(BlockPath::DenseFromBand);
            }
        }
        self.band
            .solve(&self.c_block.as_slice()[..mb], &mut self.lambda_block.as_mut_slice()[..mb]);
        self.block_memory[k].last_deficient = false;
        self.banded += 1;
        // `residual_sums` of a full-rank factorization in the identity order.
        let mut sums = ResidualSums::default();
        for bi in 0..mb {
            sums.add_row(self.c_block[bi], self.band.g(bi, bi), self.band.weight(bi));
        }
        for bi in (0..mb).rev() {
            sums.add_pivot(self.lambda_block[bi], self.band.g(bi, bi));
        }
        Ok(BlockPath::Solved((mb, sums)))
    }

    /// `G` of `block` in the leading `rows × rows` of `self.g`: from the band when the band
    /// path formed it (`from_band`), else by products over the rows' patterns.
    fn form_block_g(&mut self, block: &RowBlock, from_band: bool) {
        let mb = block.rows.len();
        for bi in 0..mb {
            let (pi, oi) = (block.row_pattern(bi), block.pattern_start(bi));
            for bj in 0..=bi {
                let gij = if from_band {
                    self.band.g(bi, bj)
                } else {
                    let (pj, oj) = (block.row_pattern(bj), block.pattern_start(bj));
                    pattern_dot(pi, &self.bt_packed[oi..], pj, &self.bt_packed[oj..])
                };
                self.g[(bi, bj)] = gij;
                self.g[(bj, bi)] = gij;
            }
        }
    }

    /// Keeps `chol` as the last successful factor; the previous one's storage becomes the spare.
    /// (A diagonal `M` has no factor to keep.)
    fn store_cholesky(&mut self, chol: MassFactor<U>) {
        let MassFactor::Dense(chol) = chol else { return };
        if let Some(old) = self.chol.replace(chol) {
            self.spare = Some(old.unpack_dirty());
        }
    }

    /// `u̇` of the last successful [`solve`](Self::solve).
    pub fn udot(&self) -> &OVector<f64, U> {
        &self.udot
    }
    /// The generalized reaction `A'λ` (unique, whatever the rank).
    pub fn reaction(&self) -> &OVector<f64, U> {
        &self.reaction
    }
    /// `λ` (first `rows()` entries; a basic solution: zero outside the pivot rows when rank-deficient).
    pub fn lambda(&self) -> &OVector<f64, C> {
        &self.lambda
    }
    /// Free accelerations `a = M⁻¹F`.
    pub fn free_acceleration(&self) -> &OVector<f64, U> {
        &self.a_free
    }
    /// `c = b − A a` (first `rows()` entries).
    pub fn c(&self) -> &OVector<f64, C> {
        &self.c
    }
    /// `G = A M⁻¹ A'` (leading `rows() × rows()` block).
    pub fn g(&self) -> &OMatrix<f64, C, C> {
        &self.g
    }
    /// The rank decision [`ReactionMethod::Auto`] remembers from the last call.
    pub fn pivot_memory(&self) -> &PivotMemory {
        &self.memory
    }
    /// The rank decision block `k` of the last [`solve_in_blocks`](Self::solve_in_blocks)
    /// remembers: its pivot order (indices into the block's rows) and rank; `None` when it
    /// remembers none (a block of one row solved by division, or of more than
    /// [`REMEMBERED_ROWS`] rows).
    pub fn block_decision(&self, k: usize) -> Option<(Vec<usize>, usize)> {
        self.block_memory.get(k).and_then(PivotMemory::decision)
    }
    /// Rows of the last call.
    pub fn rows(&self) -> usize {
        self.rows
    }
    /// The Cholesky factor of `M` from the last successful call (`None` with `diagonal_mass`,
    /// which divides instead).
    pub fn mass_cholesky(&self) -> Option<&Cholesky<f64, U>> {
        self.chol.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::BackwardError;

    #[test]
    fn backward_error_is_nan_exactly_when_its_quotient_is() {
        let values = [
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            1e-300,
            0.5,
            1.0,
            3.0,
            1e300,
            f64::MAX,
            f64::INFINITY,
            -1.0,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for &residual_sq in &values {
            for &scale_sq in &values {
                let b = BackwardError { residual_sq, scale_sq, rhs_sq: scale_sq };
                assert_eq!(b.is_nan(), b.squared().is_nan(), "{b:?}");
            }
        }
    }
}
