//! The dense path of the reaction solve: all `m` rows together, `G = B B'` formed from
//! `B' = L⁻¹A'` and factored with the rank decision of all rows.

use super::error::ReactionError;
use super::rank::{decide_rank, GenericRank, Retry};
use super::residual::{consistency, residual_sums};
use super::solver::{MassFactor, ReactionSolver};
use super::stats::ReactionStats;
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
    /// `λ` and `A'λ` (in `self.solution.reaction`) of all `m` rows solved together.
    pub(crate) fn solve_dense(
        &mut self,
        m: usize,
        chol: &MassFactor<U>,
        a_mat: &OMatrix<f64, C, U>,
        b: &OVector<f64, C>,
    ) -> Result<ReactionStats, ReactionError> {
        let n = self.solution.udot.nrows();

        // c = b − A a
        for i in 0..m {
            let mut s = b[i];
            for j in 0..n {
                s -= a_mat[(i, j)] * self.solution.a_free[j];
            }
            self.solution.c[i] = s;
        }
        // B' = L⁻¹ A' (columns beyond m zeroed so the triangular solve stays finite).
        self.gram.bt.fill(0.0);
        for i in 0..m {
            for j in 0..n {
                self.gram.bt[(j, i)] = a_mat[(i, j)];
            }
        }
        if !chol.solve_l(&self.mass.diag, &mut self.gram.bt) {
            return Err(ReactionError::MassNotPositiveDefinite);
        }
        // G = B B' (leading m × m, symmetric).
        for i in 0..m {
            for j in 0..=i {
                let gij = self.gram.bt.column(i).dot(&self.gram.bt.column(j));
                self.gram.g[(i, j)] = gij;
                self.gram.g[(j, i)] = gij;
            }
        }

        let tol = self.options.rank_tol_rel;
        let mut rr = GenericRank {
            factor: &mut self.gram.factor,
            g: &self.gram.g,
            order: &mut self.gram.order,
            m,
            tol,
        };
        let rank = decide_rank(self.options.method, &mut self.memory.all_rows, m, &mut rr)?;
        self.gram.factor.solve_basic(&self.solution.c, &mut self.solution.lambda);
        let sums = residual_sums(
            &self.gram.g,
            &self.solution.lambda,
            &self.solution.c,
            &self.gram.factor,
            m,
        );
        let (rank, sums) = Retry {
            factor: &mut self.gram.factor,
            factor_retry: &mut self.gram.factor_retry,
            lambda: &mut self.solution.lambda,
            lambda_retry: &mut self.gram.lambda_retry,
            memory: &mut self.memory.all_rows,
            near_singular: &mut self.near_singular,
        }
        .revisit(self.options.method, &self.gram.g, &self.solution.c, m, rank, sums)?;
        let res = sums.finish();
        let stats = consistency(
            &res,
            rank,
            m,
            self.gram.factor.was_pivoted(),
            self.options.consistency_tol_rel,
        )?;

        // A'λ.
        for j in 0..n {
            let mut s = 0.0;
            for i in 0..m {
                s += a_mat[(i, j)] * self.solution.lambda[i];
            }
            self.solution.reaction[j] = s;
        }
        Ok(stats)
    }
}
