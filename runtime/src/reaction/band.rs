//! The band path of the block solve: a large block of small bandwidth ([`takes_band`]) is
//! factored in band storage without pivoting while its pivots stay above the tolerance
//! ([`BandCholesky`](crate::linalg::BandCholesky)), in `m w²` instead of `m³/3`; a small pivot
//! sends it back to the dense pivoted factorization. Also what the block paths share: what a
//! block's own path did (`BlockPath`) and the product of two rows over their patterns.

use super::error::ReactionError;
use super::options::ReactionMethod;
use super::rank::REMEMBERED_ROWS;
use super::residual::ResidualSums;
use super::solver::ReactionSolver;
use crate::linalg::pivoted_cholesky::LinalgError;
use crate::model::info::RowBlock;
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim};

/// What a block's own path (one row, band storage) did with it.
pub(crate) enum BlockPath {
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
/// order ([`PivotMemory`](super::PivotMemory)), which the band path, unpivoted, does not have.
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
pub(crate) fn pattern_dot(pa: &[usize], x: &[f64], pb: &[usize], y: &[f64]) -> f64 {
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

impl<U: Dim, C: Dim> ReactionSolver<U, C>
where
    DefaultAllocator: Allocator<U, U>
        + Allocator<U>
        + Allocator<C>
        + Allocator<C, C>
        + Allocator<U, C>
        + Allocator<C, U>,
{
    /// A large block of small bandwidth ([`takes_band`]) factored in band storage without
    /// pivoting, as the dense solve of a large block tries first (`Auto` when the block's last
    /// decision kept all rows, and `FullRank`). After a pivot at or below the tolerance
    /// ([`BlockPath::DenseFromBand`]) the block's memory says deficient, so that `Auto` goes straight
    /// to the pivoted factorization.
    pub(crate) fn solve_banded(
        &mut self,
        block: &RowBlock,
        k: usize,
        method: ReactionMethod,
        tol: f64,
    ) -> Result<BlockPath, ReactionError> {
        if !takes_band(block)
            || method == ReactionMethod::PseudoInverse
            || (method == ReactionMethod::Auto && self.memory.blocks[k].last_deficient)
        {
            return Ok(BlockPath::Dense);
        }
        let (mb, w) = (block.rows.len(), block.bandwidth);
        self.blockwise.band.start(mb, w);
        for bi in 0..mb {
            let (pi, oi) = (block.row_pattern(bi), block.pattern_start(bi));
            for bj in bi.saturating_sub(w)..=bi {
                let (pj, oj) = (block.row_pattern(bj), block.pattern_start(bj));
                let g = pattern_dot(
                    pi,
                    &self.blockwise.bt_packed[oi..],
                    pj,
                    &self.blockwise.bt_packed[oj..],
                );
                self.blockwise.band.set(bi, bj, g);
            }
        }
        match self.blockwise.band.factor(tol) {
            Ok(()) => {}
            Err(LinalgError::NonFinite { .. }) => {
                return Err(ReactionError::NonFinite { quantity: "G" });
            }
            Err(LinalgError::SmallPivot { .. }) => {
                self.memory.blocks[k].last_deficient = true;
                return Ok(BlockPath::DenseFromBand);
            }
        }
        self.blockwise.band.solve(
            &self.blockwise.c.as_slice()[..mb],
            &mut self.blockwise.lambda.as_mut_slice()[..mb],
        );
        self.memory.blocks[k].last_deficient = false;
        self.banded += 1;
        // `residual_sums` of a full-rank factorization in the identity order.
        let mut sums = ResidualSums::default();
        for bi in 0..mb {
            sums.add_row(
                self.blockwise.c[bi],
                self.blockwise.band.g(bi, bi),
                self.blockwise.band.weight(bi),
            );
        }
        for bi in (0..mb).rev() {
            sums.add_pivot(self.blockwise.lambda[bi], self.blockwise.band.g(bi, bi));
        }
        Ok(BlockPath::Solved((mb, sums)))
    }
}
