//! The reaction kernel of a mode whose rows fall into blocks that `G = A M⁻¹ A'` does not couple
//! (`ModeInfo::blocks`, found at build time): generated code forms each block's `G` and `c` in
//! fixed-size arrays of the block's size and solves them here one after the other, as
//! [`ReactionSolver::solve_in_blocks`](crate::reaction::ReactionSolver::solve_in_blocks) does from
//! the numeric `A`:
//!
//! - a block of one row whose pivot is above the tolerance is a division;
//! - any other block takes the rank decision of the dense kernel on its own rows, with its own
//!   [`PivotMemory`] (`KernelContext::block_memory`) and its own revisit of a dropped pivot;
//! - the residual sums of all blocks are added up for **one** consistency test over all rows
//!   ([`finish_kernel_blocks`]).
//!
//! The result is formula (2.5) of the whole mode (docs/design/reactions.md#blocks): the
//! factorization of a block-diagonal `G` is the blocks' factorizations side by side, and its
//! basic solution theirs. The cost is the blocks' (30 pendulums: 30 divisions, not a 30 × 30
//! factorization), and a rank drop in one block leaves the others' decisions alone.

use super::context::KernelContext;
use super::solve::{deciding, in_order, Solved};
use crate::linalg::finite::all_finite;
use crate::linalg::pivoted_cholesky::{is_above, pivot_weight, PivotScale};
use crate::reaction::error::ReactionError;
use crate::reaction::options::ReactionMethod;
use crate::reaction::rank::REMEMBERED_ROWS;
use crate::reaction::residual::{consistency, ResidualSums};
use crate::reaction::stats::ReactionStats;

/// The blocks of a mode solved so far: their ranks, whether any used formula (2.5), and their
/// residual sums, for the consistency test over all rows ([`finish_kernel_blocks`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct KernelBlocks {
    rank: usize,
    rows: usize,
    pivoted: bool,
    sums: ResidualSums,
}

impl KernelBlocks {
    pub fn new() -> Self {
        Self::default()
    }
}

/// `λ` of block `k` of a mode (`G λ = c` over the block's `B` rows), with the rank decision of
/// [`solve_kernel`](super::solve_kernel) on the block alone and block `k`'s memory
/// (`k < REMEMBERED_ROWS`); its figures are added to `blocks`. An error ends the mode's solve
/// (and forgets the last `λ`, [`KernelContext::lambda`]).
pub fn solve_kernel_block<const B: usize>(
    g: &[[f64; B]; B],
    c: &[f64; B],
    ctx: &mut KernelContext,
    k: usize,
    blocks: &mut KernelBlocks,
) -> Result<[f64; B], ReactionError> {
    let solved = solve_block(g, c, ctx, k, None);
    blocks.add(ctx, solved)
}

/// [`solve_kernel_block`] for a block whose rank decision is expected to be `order` with rank
/// `rank` (its decision at the model's initial state, found at build time): while block `k`
/// remembers that one, the solve runs with the order as constants, as
/// [`solve_kernel_expecting`](super::solve_kernel_expecting) does for a whole mode. The same
/// numbers bit for bit.
#[inline(always)]
pub fn solve_kernel_block_expecting<const B: usize>(
    g: &[[f64; B]; B],
    c: &[f64; B],
    ctx: &mut KernelContext,
    k: usize,
    blocks: &mut KernelBlocks,
    order: &[usize; B],
    rank: usize,
) -> Result<[f64; B], ReactionError> {
    let solved = solve_block(g, c, ctx, k, Some((order, rank)));
    blocks.add(ctx, solved)
}

/// The stats of the mode whose blocks `blocks` holds, from one consistency test over all their rows
/// ([`ReactionSolver::solve_in_blocks`](crate::reaction::ReactionSolver::solve_in_blocks) makes the
/// same), and `λ` of all of them (`lambda`, the mode's rows) kept as the last one.
pub fn finish_kernel_blocks(
    blocks: &KernelBlocks,
    lambda: &[f64],
    ctx: &mut KernelContext,
) -> Result<ReactionStats, ReactionError> {
    debug_assert_eq!(blocks.rows, lambda.len(), "finish_kernel_blocks: rows of the blocks");
    let out = consistency(
        &blocks.sums.finish(),
        blocks.rank,
        lambda.len(),
        blocks.pivoted,
        ctx.options.consistency_tol_rel,
    );
    ctx.remember_lambda(out.is_ok().then_some(lambda));
    out
}

impl KernelBlocks {
    /// Adds the figures of a solved block; on an error, forgets the last `λ` of `ctx`.
    #[inline(always)]
    fn add<const B: usize>(
        &mut self,
        ctx: &mut KernelContext,
        solved: Result<Solved<B>, ReactionError>,
    ) -> Result<[f64; B], ReactionError> {
        match solved {
            Ok(s) => {
                self.rank += s.rank;
                self.rows += B;
                self.pivoted |= s.pivoted;
                self.sums.merge(&s.sums);
                Ok(s.lambda)
            }
            Err(e) => {
                ctx.remember_lambda(None);
                Err(e)
            }
        }
    }
}

/// One block's basic solution, before the consistency test: the steps of
/// `ReactionSolver::solve_blocks` on a block (a single row first, then the rank decision with
/// the block's memory, tried in the `expected` decision or the remembered one first).
#[inline(always)]
fn solve_block<const B: usize>(
    g: &[[f64; B]; B],
    c: &[f64; B],
    ctx: &mut KernelContext,
    k: usize,
    expected: Option<(&[usize; B], usize)>,
) -> Result<Solved<B>, ReactionError> {
    assert!(k < REMEMBERED_ROWS, "solve_kernel_block: block {k} of a mode with a kernel");
    if !all_finite(c) {
        return Err(ReactionError::NonFinite { quantity: "c" });
    }
    let (options, tol) = (ctx.options, ctx.options.rank_tol_rel);
    if B == 1 {
        if let Some(single) = single_row(g[0][0], c[0], tol, options.method) {
            // `B == 1`: the arrays are of one entry.
            return Ok(Solved {
                lambda: std::array::from_fn(|_| single.0),
                rank: 1,
                pivoted: single.1,
                sums: single.2,
            });
        }
    }
    let memory = &mut ctx.block_memory[k];
    if options.method == ReactionMethod::Auto {
        let solved = match expected {
            Some((order, rank)) if memory.holds(order, rank) => in_order(g, c, tol, order, rank),
            // Another decision remembered, or none expected: the remembered one, as
            // `solve_kernel` tries it.
            _ => {
                let (order, rank) = memory.recall(B);
                let order: [usize; B] = std::array::from_fn(|i| usize::from(order[i]));
                in_order(g, c, tol, &order, rank)
            }
        };
        if let Some(solved) = solved {
            return Ok(solved);
        }
    }
    deciding(g, c, options, memory, &mut ctx.near_singular)
}

/// A block of one row with a pivot `g` above the tolerance: `λ = c / g`, as the factorization
/// would give it (the same weight, pivot test, reciprocal and sums) and as
/// `ReactionSolver::solve_single_row` computes it; `(λ, pivoted, sums)`. `None` for a pivot
/// that is not above `tol` or not finite: the rank decision takes it.
#[inline(always)]
fn single_row(
    g: f64,
    c: f64,
    tol: f64,
    method: ReactionMethod,
) -> Option<(f64, bool, ResidualSums)> {
    let w = pivot_weight(PivotScale::Equilibrated, g, g);
    if !is_above(g * w, tol) || !g.is_finite() {
        return None;
    }
    let lambda = c * (1.0 / g);
    let mut sums = ResidualSums::default();
    sums.add_row(c, g, w);
    sums.add_pivot(lambda, g);
    Some((lambda, method == ReactionMethod::PseudoInverse, sums))
}
