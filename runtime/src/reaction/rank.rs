//! The rank decision of `G`: the remembered decision of the previous call ([`PivotMemory`]), the
//! choice between the unpivoted, the remembered and the greedy pivoted factorization
//! (`decide_rank`, on any factorization that reveals the rank, `RankRevealing`), and its revisit
//! at a lower tolerance when a dropped pivot carried part of `c` (`revisit_rank`, `Retry`). Shared
//! by the solver and the fixed-size kernel of generated code.

use super::error::ReactionError;
use super::options::ReactionMethod;
use super::residual::{residual_sums, Residual2, ResidualSums};
use crate::linalg::pivoted_cholesky::{LinalgError, PivotedCholesky};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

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
    pub(crate) last_deficient: bool,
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
/// [`ReactionSolver::solve`] and the fixed-size `solve_kernel` of the kernel.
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

/// What [`revisit_rank`] may change in a generic solve of one system (all rows, or a block):
/// its factor and `λ`, their spares, the rank memory and the count of kept pivots.
pub(crate) struct Retry<'a, C: Dim>
where
    DefaultAllocator: Allocator<C, C> + Allocator<C>,
{
    pub(crate) factor: &'a mut PivotedCholesky<C>,
    pub(crate) factor_retry: &'a mut PivotedCholesky<C>,
    pub(crate) lambda: &'a mut OVector<f64, C>,
    pub(crate) lambda_retry: &'a mut OVector<f64, C>,
    pub(crate) memory: &'a mut PivotMemory,
    pub(crate) near_singular: &'a mut usize,
}

impl<C: Dim> Retry<'_, C>
where
    DefaultAllocator: Allocator<C, C> + Allocator<C>,
{
    /// The decision `rank` on the leading `m × m` of `g` (with residual `sums`), or, when a
    /// dropped pivot carried part of `c` ([`revisit_rank`]), the one at [`RANK_TOL_FLOOR`] if it
    /// keeps more rows and leaves a smaller backward error; then the factor and `λ` are swapped
    /// in, remembered and counted. Otherwise the first decision stands, with its factor.
    pub(crate) fn revisit(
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
pub(crate) struct GenericRank<'a, C: Dim>
where
    DefaultAllocator: Allocator<C, C> + Allocator<C>,
{
    pub(crate) factor: &'a mut PivotedCholesky<C>,
    pub(crate) g: &'a OMatrix<f64, C, C>,
    /// Storage for an order as `factor_ordered` takes it (`C` entries).
    pub(crate) order: &'a mut [usize],
    pub(crate) m: usize,
    pub(crate) tol: f64,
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
