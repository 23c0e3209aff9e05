//! The reaction from a reduced system built at build time: generated code that knows `M` is
//! diagonal or constant forms `G = A M⁻¹ A'` and `c = b − A M⁻¹ F` symbolically (structural zeros
//! of `A` never multiplied, `M⁻¹` never factorized per call) and hands them here, with the mode's
//! row count `R` fixed, for the only step that needs a run-time decision: the rank of `G`.
//!
//! The decision and the numbers are those of [`ReactionSolver`](crate::ReactionSolver): the same
//! [`ReactionOptions`], the same factorization pivot for pivot ([`FixedCholesky`]), the same basic
//! solution and consistency residual. `λ` comes back to the generated code, which forms
//! `u̇ = M⁻¹F + M⁻¹A'λ` and `A'λ` from the nonzeros of `M⁻¹A'` and `A` it already has.

use crate::linalg::{FixedCholesky, LinalgError, PivotScale};
use crate::reaction::{
    consistency, decide_rank, revisit_rank, PivotMemory, RankRevealing, ReactionError, ReactionOptions, ReactionStats, Residual2, ResidualSums,
    RANK_TOL_FLOOR,
};

/// What persists between calls of a reduced solve: the options and the previous rank decision
/// ([`PivotMemory`], which [`ReactionMethod::Auto`](crate::ReactionMethod::Auto) tries first).
#[derive(Clone, Copy, Debug)]
pub struct ReducedContext {
    pub options: ReactionOptions,
    pub memory: PivotMemory,
    /// Solves in which a pivot below `rank_tol_rel` was kept (see `ReactionSolver::near_singular`).
    pub near_singular: usize,
}

impl ReducedContext {
    pub fn new(options: ReactionOptions) -> Self {
        Self { options, memory: PivotMemory::new(), near_singular: 0 }
    }
}

/// `λ` (a basic solution) of `G λ = c`, `G` symmetric positive semi-definite `R × R`, with the
/// rank decision and consistency check of [`ReactionSolver::solve`](crate::ReactionSolver::solve).
pub fn solve_reduced<const R: usize>(
    g: &[[f64; R]; R],
    c: &[f64; R],
    ctx: &mut ReducedContext,
) -> Result<([f64; R], ReactionStats), ReactionError> {
    if !c.iter().all(|x| x.is_finite()) {
        return Err(ReactionError::NonFinite { quantity: "c" });
    }
    // Pivots measured on the equilibrated system, as in `ReactionSolver::solve`.
    let tol = ctx.options.rank_tol_rel;
    let mut factor = FixedCholesky::<R>::with_scale(PivotScale::Equilibrated);
    let mut rank = decide_rank(ctx.options.method, &mut ctx.memory, R, &mut FixedRank { factor: &mut factor, g, tol })?;
    let mut lambda = factor.solve_basic(c);
    let mut res = residual2(g, &lambda, c, &factor);
    if revisit_rank(ctx.options.method, rank, R, factor.dropped_pivot(), &res) {
        // As in `ReactionSolver::solve`: keep a pivot between the floor and the tolerance when
        // dropping it leaves the system inconsistent.
        let mut kept = FixedCholesky::<R>::with_scale(PivotScale::Equilibrated);
        let rank_kept = kept.factor_pivoted(g, RANK_TOL_FLOOR).map_err(|_| ReactionError::NonFinite { quantity: "G" })?;
        let lambda_kept = kept.solve_basic(c);
        let res_kept = residual2(g, &lambda_kept, c, &kept);
        if rank_kept > rank && res_kept.backward_error_sq() < res.backward_error_sq() {
            (lambda, rank, res, factor) = (lambda_kept, rank_kept, res_kept, kept);
            ctx.memory.remember(factor.perm(), rank);
            ctx.near_singular += 1;
        }
    }
    Ok((lambda, consistency(&res, rank, R, factor.was_pivoted(), ctx.options.consistency_tol_rel)?))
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

/// [`Residual2`] of the basic solution `λ` of `G λ = c` from `factor` (as `reaction::residual2`).
fn residual2<const R: usize>(g: &[[f64; R]; R], lambda: &[f64; R], c: &[f64; R], factor: &FixedCholesky<R>) -> Residual2 {
    let (w, rank) = (factor.weights(), factor.rank());
    let mut left_out = [true; R];
    for k in 0..R {
        if k < rank {
            left_out[factor.perm()[k]] = false;
        }
    }
    let mut sums = ResidualSums::default();
    for i in 0..R {
        let mut s = 0.0;
        if left_out[i] {
            s = -c[i];
            for j in 0..R {
                s += g[i][j] * lambda[j];
            }
        }
        sums.add_row(s, c[i], lambda[i], g[i][i], w[i]);
    }
    sums.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reaction::ReactionMethod;

    #[test]
    fn inconsistent_system_is_an_error() {
        // Two equal rows, different right-hand sides.
        let g = [[1.0, 1.0], [1.0, 1.0]];
        let mut ctx = ReducedContext::new(ReactionOptions::default());
        let err = solve_reduced(&g, &[1.0, 2.0], &mut ctx).unwrap_err();
        assert!(matches!(err, ReactionError::Inconsistent { rank: 1, rows: 2, .. }), "{err:?}");
        let (lambda, st) = solve_reduced(&g, &[1.0, 1.0], &mut ctx).unwrap();
        assert_eq!((st.rank, st.pivoted), (1, true));
        assert!((lambda[0] + lambda[1] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn nearly_dependent_rows_keep_their_pivot() {
        // Relative Schur pivot 2.5e-13: below the rank tolerance, above the floor; dropping it
        // would leave the system inconsistent.
        let e = 2.5e-13;
        let g = [[1.0, 1.0], [1.0, 1.0 + e]];
        let mut ctx = ReducedContext::new(ReactionOptions::default());
        let (lambda, st) = solve_reduced(&g, &[1.0, 2.0], &mut ctx).unwrap();
        assert_eq!((st.rank, ctx.near_singular), (2, 1));
        assert!((lambda[1] - 1.0 / e).abs() < 1e-3 / e, "{lambda:?}");
        // At round-off (below the floor) the rows count as dependent: inconsistent.
        let g = [[1.0, 1.0], [1.0, 1.0 + 1e-15]];
        assert!(matches!(solve_reduced(&g, &[1.0, 2.0], &mut ctx), Err(ReactionError::Inconsistent { rank: 1, .. })));
    }

    #[test]
    fn full_rank_method_rejects_dependent_rows() {
        let g = [[1.0, 1.0], [1.0, 1.0]];
        let mut ctx = ReducedContext::new(ReactionOptions { method: ReactionMethod::FullRank, ..Default::default() });
        assert_eq!(solve_reduced(&g, &[1.0, 1.0], &mut ctx).unwrap_err(), ReactionError::RankDeficient { rank: 1, rows: 2 });
    }

    #[test]
    fn non_finite_input_is_named() {
        let mut ctx = ReducedContext::new(ReactionOptions::default());
        assert_eq!(solve_reduced(&[[f64::NAN]], &[1.0], &mut ctx).unwrap_err(), ReactionError::NonFinite { quantity: "G" });
        assert_eq!(solve_reduced(&[[1.0]], &[f64::INFINITY], &mut ctx).unwrap_err(), ReactionError::NonFinite { quantity: "c" });
    }
}
