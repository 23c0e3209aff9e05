//! The block path of the reaction solve: a mode whose rows fall into blocks that `G` does not
//! couple ([`ModeInfo::blocks`](crate::model::ModeInfo::blocks)) is solved block by block, each
//! row over its own pattern, with one consistency test over all rows
//! (docs/design/reactions.md#blocks). A block of one row is a division; a large block of small
//! bandwidth takes the band path (`band.rs`); any other block the dense factorization with its
//! own rank decision.

use super::band::{pattern_dot, takes_band, BlockPath};
use super::error::ReactionError;
use super::options::ReactionMethod;
use super::rank::{decide_rank, GenericRank, PivotMemory, Retry};
use super::residual::{consistency, residual_sums, ResidualSums};
use super::solver::{MassFactor, ReactionSolver};
use super::stats::ReactionStats;
use crate::linalg::pivoted_cholesky::{is_above, pivot_weight, PivotScale};
use crate::model::info::RowBlock;
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

impl<U: Dim, C: Dim> ReactionSolver<U, C>
where
    DefaultAllocator: Allocator<U, U>
        + Allocator<U>
        + Allocator<C>
        + Allocator<C, C>
        + Allocator<U, C>
        + Allocator<C, U>,
{
    /// `λ` and `A'λ` (in `self.solution.reaction`, zero on entry) block by block. Each block's `G`
    /// is formed in the leading entries of `self.gram.g` over the block's columns only, as the
    /// dense solve forms it (`B' = L⁻¹A'` restricted to the block: `L` has no entry between
    /// components of `M`, so the forward substitution over the block's columns in their order is
    /// the dense one's, less its zero terms).
    pub(crate) fn solve_blocks(
        &mut self,
        blocks: &[RowBlock],
        m: usize,
        chol: &MassFactor<U>,
        b: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        if self.memory.blocks.len() < blocks.len() {
            // Only for a model whose `ModelInfo` was not the one the solver was sized for.
            self.memory.blocks.resize(blocks.len(), PivotMemory::new());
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
                let a_row = &self.blockwise.a_packed[a_base + off..a_base + off + pat.len()];
                let mut s = b[i];
                for (&j, &a_ij) in pat.iter().zip(a_row) {
                    s -= a_ij * self.solution.a_free[j];
                }
                self.solution.c[i] = s;
                self.blockwise.c[bi] = s;
                for (p, &j) in pat.iter().enumerate() {
                    let mut x = a_row[p];
                    if let Some(l) = l {
                        for (pl, &jl) in pat[..p].iter().enumerate() {
                            x -= l[(j, jl)] * self.blockwise.bt_packed[off + pl];
                        }
                        x /= l[(j, j)];
                    } else {
                        x *= self.mass.inv_sqrt[j];
                    }
                    self.blockwise.bt_packed[off + p] = x;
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
                // Dense within the block: `G` in the leading entries of `self.gram.g` (from the
                // band if the band path formed it and met a small pivot).
                self.form_block_g(block, matches!(path, BlockPath::DenseFromBand));
                let mut rr = GenericRank {
                    factor: &mut self.gram.factor,
                    g: &self.gram.g,
                    order: &mut self.gram.order,
                    m: mb,
                    tol,
                };
                let rank_b = decide_rank(method, &mut self.memory.blocks[k], mb, &mut rr)?;
                self.gram.factor.solve_basic_leading(&self.blockwise.c, &mut self.blockwise.lambda);
                // The block's own revisit: its rows, its backward error.
                let block_sums = residual_sums(
                    &self.gram.g,
                    &self.blockwise.lambda,
                    &self.blockwise.c,
                    &self.gram.factor,
                    mb,
                );
                let (rank_b, block_sums) = Retry {
                    factor: &mut self.gram.factor,
                    factor_retry: &mut self.gram.factor_retry,
                    lambda: &mut self.blockwise.lambda,
                    lambda_retry: &mut self.gram.lambda_retry,
                    memory: &mut self.memory.blocks[k],
                    near_singular: &mut self.near_singular,
                }
                .revisit(
                    method,
                    &self.gram.g,
                    &self.blockwise.c,
                    mb,
                    rank_b,
                    block_sums,
                )?;
                pivoted |= self.gram.factor.was_pivoted();
                (rank_b, block_sums)
            };
            sums.merge(&block_sums);
            rank += rank_b;
            // λ of the block's rows, and their part of A'λ (each row's pattern only: every
            // other entry of the row is a structural zero). Rows in ascending order, as the
            // dense sum takes them.
            for (bi, &i) in rows.iter().enumerate() {
                let l = self.blockwise.lambda[bi];
                self.solution.lambda[i] = l;
                let (pat, off) = (block.row_pattern(bi), a_base + block.pattern_start(bi));
                for (&j, &a_ij) in pat.iter().zip(&self.blockwise.a_packed[off..]) {
                    self.solution.reaction[j] += a_ij * l;
                }
            }
        }
        consistency(&sums.finish(), rank, m, pivoted, self.options.consistency_tol_rel)
    }

    /// Sizes `a_packed` and each block's storage for `blocks` (only for a model whose
    /// `ModelInfo` was not the one the solver was sized for); the entries of all their patterns.
    pub(crate) fn size_for_blocks(&mut self, blocks: &[RowBlock]) -> usize {
        let total: usize = blocks.iter().map(|bl| bl.pattern_len()).sum();
        if self.blockwise.a_packed.len() < total {
            self.blockwise.a_packed.resize(total, 0.0);
        }
        for block in blocks {
            if self.blockwise.bt_packed.len() < block.pattern_len() {
                self.reserve_block(block);
            }
        }
        total
    }

    /// Copies each block's rows of `A` over their patterns into `a_packed` (block after block);
    /// whether all are finite.
    pub(crate) fn gather_a(&mut self, blocks: &[RowBlock], a_mat: &OMatrix<f64, C, U>) -> bool {
        self.size_for_blocks(blocks);
        let mut finite = true;
        let mut k = 0;
        for block in blocks {
            for (bi, &i) in block.rows.iter().enumerate() {
                for &j in block.row_pattern(bi) {
                    let x = a_mat[(i, j)];
                    finite &= x.is_finite();
                    self.blockwise.a_packed[k] = x;
                    k += 1;
                }
            }
        }
        finite
    }

    /// `A` over the blocks' row patterns as the caller packed it, into `a_packed`; whether all
    /// its entries are finite.
    pub(crate) fn load_packed_a(&mut self, blocks: &[RowBlock], packed: &[f64]) -> bool {
        let total = self.size_for_blocks(blocks);
        assert!(
            packed.len() >= total,
            "ReactionSolver: {} entries of A over row patterns, the blocks have {total}",
            packed.len()
        );
        self.blockwise.a_packed[..total].copy_from_slice(&packed[..total]);
        self.blockwise.a_packed[..total].iter().all(|x| x.is_finite())
    }

    /// A block of one row with a pivot above the tolerance: `G` is the scalar `|B'|²` and
    /// `λ = c / G`, as the factorization would give it (the same weight, pivot test, reciprocal
    /// and sums). `None` for a longer block, or a row whose pivot is not above `tol` (zero:
    /// the general path decides it).
    #[inline(always)]
    pub(crate) fn solve_single_row(
        &mut self,
        block: &RowBlock,
        tol: f64,
    ) -> Option<(usize, ResidualSums)> {
        if block.rows.len() != 1 {
            return None;
        }
        let x = &self.blockwise.bt_packed[..block.pattern_len()];
        let mut g = 0.0;
        for &v in x {
            g += v * v;
        }
        let w = pivot_weight(PivotScale::Equilibrated, g, g);
        if !is_above(g * w, tol) || !g.is_finite() {
            return None;
        }
        let c = self.blockwise.c[0];
        let lambda = c * (1.0 / g);
        self.blockwise.lambda[0] = lambda;
        let mut sums = ResidualSums::default();
        sums.add_row(c, g, w);
        sums.add_pivot(lambda, g);
        Some((1, sums))
    }

    /// `G` of `block` in the leading `rows × rows` of `self.gram.g`: from the band when the band
    /// path formed it (`from_band`), else by products over the rows' patterns.
    pub(crate) fn form_block_g(&mut self, block: &RowBlock, from_band: bool) {
        let mb = block.rows.len();
        for bi in 0..mb {
            let (pi, oi) = (block.row_pattern(bi), block.pattern_start(bi));
            for bj in 0..=bi {
                let gij = if from_band {
                    self.blockwise.band.g(bi, bj)
                } else {
                    let (pj, oj) = (block.row_pattern(bj), block.pattern_start(bj));
                    pattern_dot(
                        pi,
                        &self.blockwise.bt_packed[oi..],
                        pj,
                        &self.blockwise.bt_packed[oj..],
                    )
                };
                self.gram.g[(bi, bj)] = gij;
                self.gram.g[(bj, bi)] = gij;
            }
        }
    }

    /// Storage for `block` (its packed `B'`, and its band if it takes the band path): the
    /// allocation `solve_in_blocks` would otherwise make at its first call with it.
    pub(crate) fn reserve_block(&mut self, block: &RowBlock) {
        let len = block.pattern_len();
        if self.blockwise.bt_packed.len() < len {
            self.blockwise.bt_packed.resize(len, 0.0);
        }
        if takes_band(block) {
            self.blockwise.band.reserve(block.rows.len(), block.bandwidth);
        }
    }
}
