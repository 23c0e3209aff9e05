//! The run-time step of a kernel that solves all rows of a mode together
//! ([`solve_kernel`], [`solve_kernel_expecting`]): the rank decision of `G λ = c` on arrays of
//! the mode's size, with the remembered decision tried first on locals only, and the residual
//! summed as the generic solver sums it.

use super::context::KernelContext;
use crate::linalg::finite::all_finite;
use crate::linalg::fixed_cholesky::{solve_ordered, FixedCholesky};
use crate::linalg::pivoted_cholesky::{LinalgError, PivotScale};
use crate::reaction::error::ReactionError;
use crate::reaction::options::{ReactionMethod, ReactionOptions};
use crate::reaction::rank::{
    decide_rank, revisit_rank, PivotMemory, RankRevealing, RANK_TOL_FLOOR, REMEMBERED_ROWS,
};
use crate::reaction::residual::{consistency, ResidualSums};
use crate::reaction::stats::ReactionStats;

/// `λ` (a basic solution) of `G λ = c`, `G` symmetric positive semi-definite `R × R`, with the rank
/// decision and consistency check of
/// [`ReactionSolver::solve`](crate::reaction::ReactionSolver::solve).
pub fn solve_kernel<const R: usize>(
    g: &[[f64; R]; R],
    c: &[f64; R],
    ctx: &mut KernelContext,
) -> Result<([f64; R], ReactionStats), ReactionError> {
    let out = if !all_finite(c) {
        Err(ReactionError::NonFinite { quantity: "c" })
    } else if let Some(solved) = (ctx.options.method == ReactionMethod::Auto
        && R <= REMEMBERED_ROWS)
        .then(|| solve_remembered(g, c, ctx))
        .flatten()
    {
        Ok(solved)
    } else {
        solve_deciding(g, c, ctx)
    };
    ctx.remember(out)
}

/// [`solve_kernel`] for a mode whose rank decision is expected to be `order` with rank `rank`:
/// generated code passes the decision its mode had at the model's initial state, found at build
/// time. While the remembered decision ([`PivotMemory`]) is that one, the solve below runs with
/// the order as constants, inlined into the kernel: `G` need not go through memory, and no
/// index is looked up at run time. The numbers are those of [`solve_kernel`] bit for bit (the
/// same functions on the same order); any other decision, or a failure, goes to it.
#[inline(always)]
pub fn solve_kernel_expecting<const R: usize>(
    g: &[[f64; R]; R],
    c: &[f64; R],
    ctx: &mut KernelContext,
    order: &[usize; R],
    rank: usize,
) -> Result<([f64; R], ReactionStats), ReactionError> {
    if ctx.options.method == ReactionMethod::Auto && ctx.memory.holds(order, rank) && all_finite(c)
    {
        if let Some(solved) = solve_in_order(g, c, ctx, order, rank) {
            return ctx.remember(Ok(solved));
        }
    }
    solve_kernel(g, c, ctx)
}

/// The common case of [`ReactionMethod::Auto`], apart so that it runs on locals only: the
/// remembered decision ([`PivotMemory`]) holds, needs no revisit and passes the consistency test.
/// `None` in every other case, for [`solve_deciding`], which repeats the same steps (bit for bit:
/// the same functions on the same numbers) and takes the decision afresh, revisits it, or names
/// the error. Why apart: the factor of a greedy pivoted factorization is indexed by run-time
/// pivots and has to live in memory; this one is indexed by constants only (every loop of the
/// factorization, the solve and the residual has constant bounds), so that the compiler keeps it
/// in registers. On the seed's S2 the solve takes half the time it takes through the factor struct.
#[inline(always)]
fn solve_remembered<const R: usize>(
    g: &[[f64; R]; R],
    c: &[f64; R],
    ctx: &mut KernelContext,
) -> Option<([f64; R], ReactionStats)> {
    let (order, rank) = ctx.memory.recall(R);
    let order: [usize; R] = std::array::from_fn(|k| order[k] as usize);
    solve_in_order(g, c, ctx, &order, rank)
}

/// The solve of [`solve_remembered`] in the decision `order`, `rank` (the remembered one).
#[inline(always)]
fn solve_in_order<const R: usize>(
    g: &[[f64; R]; R],
    c: &[f64; R],
    ctx: &KernelContext,
    order: &[usize; R],
    rank: usize,
) -> Option<([f64; R], ReactionStats)> {
    let solved = in_order(g, c, ctx.options.rank_tol_rel, order, rank)?;
    let stats = solved.stats(ctx.options.consistency_tol_rel).ok()?;
    Some((solved.lambda, stats))
}

/// [`solve_kernel`] with the rank decision of [`decide_rank`].
#[inline(never)]
fn solve_deciding<const R: usize>(
    g: &[[f64; R]; R],
    c: &[f64; R],
    ctx: &mut KernelContext,
) -> Result<([f64; R], ReactionStats), ReactionError> {
    let solved = deciding(g, c, ctx.options, &mut ctx.memory, &mut ctx.near_singular)?;
    Ok((solved.lambda, solved.stats(ctx.options.consistency_tol_rel)?))
}

/// A basic solution of one system `G λ = c` (a mode's rows, or one block of them) before the
/// consistency test, which a block solve makes once over all blocks: `λ`, the rank, whether
/// formula (2.5) was used, and the unfinished residual sums.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Solved<const R: usize> {
    pub lambda: [f64; R],
    pub rank: usize,
    pub pivoted: bool,
    pub sums: ResidualSums,
}

impl<const R: usize> Solved<R> {
    /// The consistency test of the system by itself ([`consistency`]).
    #[inline(always)]
    fn stats(&self, tol_rel: f64) -> Result<ReactionStats, ReactionError> {
        consistency(&self.sums.finish(), self.rank, R, self.pivoted, tol_rel)
    }
}

/// The basic solution in the decision `order`, `rank`, when it holds and needs no revisit
/// ([`revisit_rank`]); `None` otherwise, for [`deciding`], which repeats the same steps.
#[inline(always)]
pub(crate) fn in_order<const R: usize>(
    g: &[[f64; R]; R],
    c: &[f64; R],
    tol: f64,
    order: &[usize; R],
    rank: usize,
) -> Option<Solved<R>> {
    let solved = solve_ordered(g, c, order, rank, tol, PivotScale::Equilibrated).ok()??;
    let sums = residual_sums(g, &solved.lambda, c, &solved.weights, order, rank);
    if revisit_rank(ReactionMethod::Auto, rank, R, solved.dropped_pivot, &sums.finish()) {
        return None;
    }
    // `factor_ordered` counts a decision as pivoted when it leaves rows out.
    Some(Solved { lambda: solved.lambda, rank, pivoted: rank < R, sums })
}

/// The basic solution with the rank decision of [`decide_rank`] (`memory` tried first and
/// updated), revisited as `ReactionSolver::solve` revisits it (`near_singular` counts a kept
/// pivot).
#[inline(never)]
pub(crate) fn deciding<const R: usize>(
    g: &[[f64; R]; R],
    c: &[f64; R],
    options: ReactionOptions,
    memory: &mut PivotMemory,
    near_singular: &mut usize,
) -> Result<Solved<R>, ReactionError> {
    // Pivots measured on the equilibrated system, as in `ReactionSolver::solve`.
    let tol = options.rank_tol_rel;
    let mut factor = FixedCholesky::<R>::with_scale(PivotScale::Equilibrated);
    let mut rank =
        decide_rank(options.method, memory, R, &mut FixedRank { factor: &mut factor, g, tol })?;
    let mut lambda = factor.solve_basic(c);
    let mut sums = residual_sums(g, &lambda, c, factor.weights(), factor.perm(), factor.rank());
    if revisit_rank(options.method, rank, R, factor.dropped_pivot(), &sums.finish()) {
        // As in `ReactionSolver::solve`: keep a pivot between the floor and the tolerance when
        // dropping it leaves the system inconsistent.
        let mut kept = FixedCholesky::<R>::with_scale(PivotScale::Equilibrated);
        let rank_kept = kept
            .factor_pivoted(g, RANK_TOL_FLOOR)
            .map_err(|_| ReactionError::NonFinite { quantity: "G" })?;
        let lambda_kept = kept.solve_basic(c);
        let sums_kept = residual_sums(g, &lambda_kept, c, kept.weights(), kept.perm(), kept.rank());
        if rank_kept > rank
            && sums_kept.finish().backward_error_sq() < sums.finish().backward_error_sq()
        {
            (lambda, rank, sums, factor) = (lambda_kept, rank_kept, sums_kept, kept);
            memory.remember(factor.perm(), rank);
            *near_singular += 1;
        }
    }
    Ok(Solved { lambda, rank, pivoted: factor.was_pivoted(), sums })
}

/// [`RankRevealing`] on a fixed-size factorization of `g`.
struct FixedRank<'a, const R: usize> {
    factor: &'a mut FixedCholesky<R>,
    g: &'a [[f64; R]; R],
    tol: f64,
}

impl<const R: usize> RankRevealing for FixedRank<'_, R> {
    fn unpivoted(&mut self) -> Result<(), LinalgError> {
        self.factor.factor_unpivoted(self.g, self.tol)
    }
    fn ordered(&mut self, order: &[u8], rank: usize) -> Result<bool, LinalgError> {
        let order: [usize; R] = std::array::from_fn(|k| order[k] as usize);
        self.factor.factor_ordered(self.g, &order, rank, self.tol)
    }
    fn pivoted(&mut self) -> Result<usize, LinalgError> {
        self.factor.factor_pivoted(self.g, self.tol)
    }
    fn perm(&self) -> &[usize] {
        self.factor.perm()
    }
}

/// The sums of `Residual2` of the basic solution `λ` of `G λ = c` with the row weights `w`,
/// whose pivot rows are the first `rank` of `perm` (as `reaction::residual_sums`), unfinished.
#[inline(always)]
pub(crate) fn residual_sums<const R: usize>(
    g: &[[f64; R]; R],
    lambda: &[f64; R],
    c: &[f64; R],
    w: &[f64; R],
    perm: &[usize; R],
    rank: usize,
) -> ResidualSums {
    let mut sums = ResidualSums::default();
    for i in 0..R {
        sums.add_row(c[i], g[i][i], w[i]);
    }
    // In the order of `ResidualSums` (masked loops, so that their bounds are constants).
    for t in (0..R).rev() {
        if t < rank {
            sums.add_pivot(lambda[perm[t]], g[perm[t]][perm[t]]);
        }
    }
    for (t, &i) in perm.iter().enumerate() {
        if t >= rank {
            let mut s = -c[i];
            for u in (0..R).rev() {
                if u < rank {
                    s += g[i][perm[u]] * lambda[perm[u]];
                }
            }
            sums.add_left_out(s, w[i]);
        }
    }
    sums
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inconsistent_system_is_an_error() {
        // Two equal rows, different right-hand sides.
        let g = [[1.0, 1.0], [1.0, 1.0]];
        let mut ctx = KernelContext::new(ReactionOptions::default());
        let err = solve_kernel(&g, &[1.0, 2.0], &mut ctx).unwrap_err();
        assert!(matches!(err, ReactionError::Inconsistent { rank: 1, rows: 2, .. }), "{err:?}");
        let (lambda, st) = solve_kernel(&g, &[1.0, 1.0], &mut ctx).unwrap();
        assert_eq!((st.rank, st.pivoted), (1, true));
        assert!((lambda[0] + lambda[1] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn nearly_dependent_rows_keep_their_pivot() {
        // Relative Schur pivot 2.5e-13: below the rank tolerance, above the floor; dropping it
        // would leave the system inconsistent.
        let e = 2.5e-13;
        let g = [[1.0, 1.0], [1.0, 1.0 + e]];
        let mut ctx = KernelContext::new(ReactionOptions::default());
        let (lambda, st) = solve_kernel(&g, &[1.0, 2.0], &mut ctx).unwrap();
        assert_eq!((st.rank, ctx.near_singular), (2, 1));
        assert!((lambda[1] - 1.0 / e).abs() < 1e-3 / e, "{lambda:?}");
        // At round-off (below the floor) the rows count as dependent: inconsistent.
        let g = [[1.0, 1.0], [1.0, 1.0 + 1e-15]];
        assert!(matches!(
            solve_kernel(&g, &[1.0, 2.0], &mut ctx),
            Err(ReactionError::Inconsistent { rank: 1, .. })
        ));
    }

    /// The fixed-size residual and the generic one (`reaction::residual_sums`) sum in the same
    /// order: the same figures, bit for bit, for every rank of `G` and for consistent and
    /// inconsistent `c`, from the same factorization.
    #[test]
    fn fixed_and_generic_residuals_agree_bit_for_bit() {
        use crate::linalg::PivotedCholesky;
        use nalgebra::{Matrix5, Vector5};
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut checked = [0usize; 6];
        for trial in 0..200 {
            // G = B B' with rows r.. of B combinations of the first r: rank r (r = 0 … 5).
            let r = trial % 6;
            let mut b = [[0.0; 6]; 5];
            for i in 0..5 {
                let w: [f64; 5] = std::array::from_fn(|_| next());
                b[i] = if i < r {
                    std::array::from_fn(|_| next())
                } else {
                    std::array::from_fn(|j| (0..r).map(|k| w[k] * b[k][j]).sum())
                };
            }
            let g: [[f64; 5]; 5] = std::array::from_fn(|i| {
                std::array::from_fn(|j| (0..6).map(|k| b[i][k] * b[j][k]).sum())
            });
            let y: [f64; 5] = std::array::from_fn(|_| next());
            let mut c: [f64; 5] = std::array::from_fn(|i| (0..5).map(|j| g[i][j] * y[j]).sum());
            if trial % 2 == 1 {
                c[4] += 0.5;
            }
            let mut fixed = FixedCholesky::<5>::with_scale(PivotScale::Equilibrated);
            let rank = fixed.factor_pivoted(&g, 1e-12).unwrap();
            let lambda = fixed.solve_basic(&c);
            let ours = residual_sums(&g, &lambda, &c, fixed.weights(), fixed.perm(), rank).finish();

            let gm = Matrix5::from_fn(|i, j| g[i][j]);
            let cv = Vector5::from_column_slice(&c);
            let mut generic =
                PivotedCholesky::with_scale(nalgebra::Const::<5>, PivotScale::Equilibrated);
            assert_eq!(generic.factor_pivoted(&gm, 5, 1e-12).unwrap(), rank);
            let mut lv = Vector5::zeros();
            generic.solve_basic(&cv, &mut lv);
            assert_eq!(lv.as_slice(), &lambda[..], "trial {trial}");
            let theirs =
                crate::reaction::residual::residual_sums(&gm, &lv, &cv, &generic, 5).finish();
            assert_eq!(ours, theirs, "trial {trial}, rank {rank}");
            checked[rank] += 1;
        }
        assert!(checked.iter().all(|&n| n > 0), "every rank reached: {checked:?}");
    }

    #[test]
    fn full_rank_method_rejects_dependent_rows() {
        let g = [[1.0, 1.0], [1.0, 1.0]];
        let mut ctx = KernelContext::new(ReactionOptions {
            method: ReactionMethod::FullRank,
            ..Default::default()
        });
        assert_eq!(
            solve_kernel(&g, &[1.0, 1.0], &mut ctx).unwrap_err(),
            ReactionError::RankDeficient { rank: 1, rows: 2 }
        );
    }

    /// The fast paths (`solve_remembered`, and `solve_kernel_expecting` whatever decision it
    /// expects) and the full decision (`solve_deciding`) give the same `λ`, stats and memory, bit
    /// for bit, on every call along a path where the rank decision
    /// persists, changes (a dependent row becomes independent and dependent again), is revisited
    /// (a nearly dependent row, whose pivot lies between the floor and the tolerance) and fails
    /// (an inconsistent `c`).
    #[test]
    fn remembered_decisions_take_the_same_steps_as_a_full_decision() {
        // G = B B' with B 4 × 5; row 3 of B is 0.7 row 0 − 0.4 row 2 + d e₅.
        let system = |s: f64, d: f64, offset: f64| -> ([[f64; 4]; 4], [f64; 4]) {
            let b0 = [1.0, 0.2 * s, -0.5, 0.1, 0.0];
            let b1 = [0.3, 1.0, 0.4 * s.cos(), 0.0, -0.2];
            let b2 = [0.0, -0.3, 1.0, 0.5 * s.sin(), 0.1];
            let b3: [f64; 5] =
                std::array::from_fn(|j| 0.7 * b0[j] - 0.4 * b2[j] + if j == 4 { d } else { 0.0 });
            let b = [b0, b1, b2, b3];
            let g: [[f64; 4]; 4] = std::array::from_fn(|i| {
                std::array::from_fn(|j| (0..5).map(|k| b[i][k] * b[j][k]).sum())
            });
            // Consistent, c = G y, but for `offset` on the last row.
            let y = [0.5, -1.0, 0.25, 2.0];
            let mut c: [f64; 4] = std::array::from_fn(|i| (0..4).map(|j| g[i][j] * y[j]).sum());
            c[3] += offset;
            (g, c)
        };
        let at = |k: usize| -> (f64, f64) {
            let s = k as f64 * 0.01;
            // Independent for s < 1, nearly dependent at 1 ≤ s < 1.1 (a relative pivot of about
            // 2.5e-13, and a part of c along it: revisited), dependent for 1.1 ≤ s < 2 and
            // inconsistent at a few points there, independent again after.
            let d = match s {
                s if s < 1.0 => 0.3 * (1.0 - s) + 0.01,
                s if s < 1.1 => 5e-7,
                s if s < 2.0 => 0.0,
                s => 0.1 * (s - 2.0) + 0.01,
            };
            let offset = match s {
                s if (1.0..1.1).contains(&s) => 1e-6,
                s if (1.5..1.55).contains(&s) => 1e-3,
                _ => 0.0,
            };
            (d, offset)
        };
        let mut fast = KernelContext::new(ReactionOptions::default());
        let mut full = fast;
        // With an expected decision: the identity at full rank, the decision of the dependent
        // stretch, and one that never holds.
        let mut expecting = [fast; 3];
        // The decision remembered along the path in the middle of the dependent stretch.
        let dependent = {
            let mut ctx = fast;
            for k in 0..=145 {
                let (d, offset) = at(k);
                let (g, c) = system(k as f64 * 0.01, d, offset);
                let _ = solve_kernel(&g, &c, &mut ctx);
            }
            let (order, rank) = ctx.memory.decision().unwrap();
            (std::array::from_fn(|k| order[k]), rank)
        };
        assert_eq!(dependent.1, 3);
        let expected: [([usize; 4], usize); 3] = [([0, 1, 2, 3], 4), dependent, ([3, 2, 1, 0], 2)];
        let mut held = [0; 3];
        let (mut full_rank, mut deficient, mut errors) = (0, 0, 0);
        for k in 0..=300 {
            let s = k as f64 * 0.01;
            let (d, offset) = at(k);
            let (g, c) = system(s, d, offset);
            let a = solve_kernel(&g, &c, &mut fast);
            let b = solve_deciding(&g, &c, &mut full);
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "s = {s}");
            assert_eq!(
                (fast.memory, fast.near_singular),
                (full.memory, full.near_singular),
                "s = {s}"
            );
            for ((ctx, (order, rank)), held) in expecting.iter_mut().zip(&expected).zip(&mut held) {
                *held += usize::from(ctx.memory.holds(order, *rank));
                let e = solve_kernel_expecting(&g, &c, ctx, order, *rank);
                assert_eq!(
                    format!("{e:?}"),
                    format!("{b:?}"),
                    "s = {s}, expecting {order:?} at rank {rank}"
                );
                assert_eq!(
                    (ctx.memory, ctx.near_singular),
                    (full.memory, full.near_singular),
                    "s = {s}"
                );
            }
            match a {
                Ok((_, st)) if st.rank == 4 => full_rank += 1,
                Ok(_) => deficient += 1,
                Err(_) => errors += 1,
            }
        }
        assert!(full_rank > 0 && deficient > 0 && errors > 0, "{full_rank} {deficient} {errors}");
        assert!(fast.near_singular > 0, "no revisited decision");
        // The expected decisions held along stretches of the path (the last one never).
        assert!(held[0] > 50 && held[1] > 50 && held[2] == 0, "{held:?}");
    }

    #[test]
    fn non_finite_input_is_named() {
        let mut ctx = KernelContext::new(ReactionOptions::default());
        assert_eq!(
            solve_kernel(&[[f64::NAN]], &[1.0], &mut ctx).unwrap_err(),
            ReactionError::NonFinite { quantity: "G" }
        );
        assert_eq!(
            solve_kernel(&[[1.0]], &[f64::INFINITY], &mut ctx).unwrap_err(),
            ReactionError::NonFinite { quantity: "c" }
        );
    }
}
