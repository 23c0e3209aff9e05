//! Rank-revealing Cholesky factorization with symmetric pivoting of a symmetric positive
//! semi-definite matrix, in its root-free form `P' G P = L D L'` (`L` unit lower triangular), and
//! the basic solution of `G λ = c`.
//!
//! Why not a pseudo-inverse: for the reaction of ideal constraints only `A'λ` matters, and when
//! `G λ = c` is consistent every solution `λ` gives the same `A'λ` (seed paper, (2.5); docs/design/reactions.md#formula).
//! A pivoted Cholesky reveals the rank `r` (the leading `r` pivots are the "independent" rows)
//! and gives the basic solution `λ = P [L11^{-T} D11^{-1} L11^{-1} (P'c)_{1..r}; 0]` in `O(m² r)`
//! operations, with no SVD and no iteration that could fail to terminate.
//! nalgebra's `pseudo_inverse` is avoided on purpose: absolute cutoff, SVD failures on some
//! rank-deficient inputs (nalgebra #1172), and no return on NaN input.
//!
//! Why root-free: `L D L'` is `L L'` with the square roots moved into `D`. The pivots, the rank
//! decision and the solution are the same in exact arithmetic, and each elimination step loses a
//! square root from the chain of dependent operations that bounds the speed at these sizes.
//!
//! **How a pivot is measured** ([`PivotScale`]): the pivot `d_i` (a diagonal entry of the current
//! Schur complement) is compared as `ρ_i = d_i · w_i`, with `w_i = 1 / max_j G_jj`
//! ([`PivotScale::Largest`]) or `w_i = 1 / G_ii` ([`PivotScale::Equilibrated`]). The second gives
//! exactly the pivots of the equilibrated matrix `S G S`, `S = diag(G_ii^{-1/2})` (a diagonal
//! scaling commutes with Schur complements), without forming it: the rank decision then does not
//! depend on the scale of each row, and Cholesky's rounding errors are invariant under diagonal
//! scaling anyway (van der Sluis), so nothing is lost by factorizing `G` itself.
//!
//! Only the leading `m × m` block of the `C × C` storage is used, so one workspace sized for the
//! largest mode serves every mode.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};
use std::fmt;

/// Failures of the factorizations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinalgError {
    /// An entry of the input (row, column) is NaN or infinite.
    NonFinite { row: usize, col: usize },
    /// The unpivoted factorization met a relative pivot `ρ ≤ tol_rel` (see [`PivotScale`]) at
    /// elimination step `index`; `max_diag` is the largest diagonal entry of `G`.
    SmallPivot { index: usize, pivot: f64, max_diag: f64 },
}

impl fmt::Display for LinalgError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            LinalgError::NonFinite { row, col } => write!(f, "non-finite entry at ({row}, {col})"),
            LinalgError::SmallPivot { index, pivot, max_diag } => write!(
                f,
                "relative pivot {pivot:e} at step {index} is below the tolerance (largest diagonal entry {max_diag:e})"
            ),
        }
    }
}

impl std::error::Error for LinalgError {}

/// What a pivot is measured against (module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PivotScale {
    /// `ρ_i = d_i / max_j G_jj`: the tolerance is relative to the largest diagonal entry.
    #[default]
    Largest,
    /// `ρ_i = d_i / G_ii`: the pivots of the equilibrated `S G S` (a zero row has weight 1 and
    /// pivot 0).
    Equilibrated,
}

/// The weight `w_i` of row `i` under `scale` (`max_diag` = the largest diagonal entry of `G`).
#[inline(always)]
pub(crate) fn pivot_weight(scale: PivotScale, g_ii: f64, max_diag: f64) -> f64 {
    match scale {
        PivotScale::Largest if max_diag > 0.0 => 1.0 / max_diag,
        PivotScale::Largest => 0.0,
        PivotScale::Equilibrated if g_ii > 0.0 => 1.0 / g_ii,
        PivotScale::Equilibrated => 1.0,
    }
}

/// `x > y`, false if either is NaN.
#[inline(always)]
pub(crate) fn is_above(x: f64, y: f64) -> bool {
    matches!(x.partial_cmp(&y), Some(std::cmp::Ordering::Greater))
}

/// Whether a candidate pivot `d` replaces the current choice `best`: only when it is larger by a
/// relative margin. Candidates within round-off of each other keep the earlier row, so that the
/// choice does not depend on the last bits of `G`: an equilibrated `G` has a unit diagonal, a
/// tie at the first step, and the build-time kernel and the generic solve (whose `G` differ by
/// round-off) must pick the same rows.
#[inline(always)]
pub(crate) fn prefer_pivot(d: f64, best: f64) -> bool {
    d > best * (1.0 + PIVOT_TIE_REL)
}

/// The relative margin of [`prefer_pivot`]: far above the round-off of forming `G`, far below any
/// difference that matters for stability (any pivot within a factor 2 of the largest would do).
const PIVOT_TIE_REL: f64 = 1e-9;

/// The factorization in a remembered order ([`PivotedCholesky::factor_ordered`]) keeps a pivot
/// that is at least this fraction of the largest remaining one. Why a margin rather than the
/// largest: the order then survives the slow change of `G` along a motion (the basis of the basic
/// solution does not flip between rows of nearly equal pivots, and no search or swap is needed),
/// while `|L_ik| ≤ (1/KEEP_ORDER_REL)^{1/2}` in the equilibrated sense keeps the factorization as
/// well behaved as the greedy one for rank revelation.
pub const KEEP_ORDER_REL: f64 = 0.5;

/// Whether the remembered pivot `rho` (relative) still holds against the largest remaining
/// relative pivot `largest_rest`: above the tolerance, and (when rows are dropped) within
/// [`KEEP_ORDER_REL`] of the largest.
#[inline(always)]
pub(crate) fn keeps_order(rho: f64, largest_rest: f64, tol_rel: f64, deficient: bool) -> bool {
    is_above(rho, tol_rel) && (!deficient || rho >= KEEP_ORDER_REL * largest_rest)
}

/// Workspace for factorizing `G` (leading `m × m` of `C × C`) and solving `G λ = c`.
///
/// Allocated once (`new`); `factor_*` and `solve_basic` never allocate. The permutation lives
/// in a `Vec<usize>` sized at construction and never resized.
///
/// The arithmetic is that of [`FixedCholesky`](super::FixedCholesky), element for element, so
/// the generic solve and the reaction kernels of generated code make the same decisions.
#[derive(Clone, Debug)]
pub struct PivotedCholesky<C: Dim>
where
    DefaultAllocator: Allocator<C, C> + Allocator<C>,
{
    /// Strictly below the diagonal of the first `rank` columns: `L`; on the diagonal: `D` (then
    /// the trailing Schur complement); the strictly upper part of the trailing block mirrors the
    /// lower one, so that rows and columns can be swapped wholesale.
    factor: OMatrix<f64, C, C>,
    /// `w` of the rows in pivot order ([`PivotScale`]), and of `G` in its own order.
    weight_perm: OVector<f64, C>,
    weight: OVector<f64, C>,
    /// `1 / D_kk` for the first `rank` pivots (one division per pivot, not per use).
    inv_d: OVector<f64, C>,
    perm: Vec<usize>,
    work: OVector<f64, C>,
    scale: PivotScale,
    m: usize,
    rank: usize,
    max_diag: f64,
    pivoted: bool,
}

impl<C: Dim> PivotedCholesky<C>
where
    DefaultAllocator: Allocator<C, C> + Allocator<C>,
{
    /// Storage for matrices up to `c × c`, pivots measured by [`PivotScale::Largest`].
    pub fn new(c: C) -> Self {
        Self::with_scale(c, PivotScale::Largest)
    }

    /// Storage for matrices up to `c × c`, pivots measured by `scale`.
    pub fn with_scale(c: C, scale: PivotScale) -> Self {
        let n = c.value();
        Self {
            factor: OMatrix::zeros_generic(c, c),
            weight_perm: OVector::zeros_generic(c, nalgebra::U1),
            weight: OVector::zeros_generic(c, nalgebra::U1),
            inv_d: OVector::zeros_generic(c, nalgebra::U1),
            perm: (0..n).collect(),
            work: OVector::zeros_generic(c, nalgebra::U1),
            scale,
            m: 0,
            rank: 0,
            max_diag: 0.0,
            pivoted: false,
        }
    }

    /// Copies the leading block of `g`, checks it for NaN and infinities, sets the weights and
    /// the identity permutation.
    fn start(&mut self, g: &OMatrix<f64, C, C>, m: usize) -> Result<(), LinalgError> {
        assert!(m <= g.nrows() && m <= self.factor.nrows(), "factor: m exceeds the storage");
        self.m = m;
        self.rank = 0;
        let mut max_diag = 0.0f64;
        for j in 0..m {
            for i in 0..m {
                let x = g[(i, j)];
                if !x.is_finite() {
                    return Err(LinalgError::NonFinite { row: i, col: j });
                }
                self.factor[(i, j)] = x;
            }
            max_diag = max_diag.max(g[(j, j)]);
        }
        for i in 0..m {
            let w = pivot_weight(self.scale, g[(i, i)], max_diag);
            self.weight[i] = w;
            self.weight_perm[i] = w;
            self.perm[i] = i;
        }
        self.max_diag = max_diag;
        Ok(())
    }

    /// Elimination step `k` with pivot `D_kk = a_kk` (already in place): `L` below it, the
    /// trailing block updated (lower triangle, then mirrored). The per-element arithmetic is
    /// `FixedCholesky`'s: `a_ij −= (a_ik a_jk) / D_kk`, the product formed before the reciprocal
    /// of the pivot is needed, so that the chain from one pivot to the next is a division, a
    /// product and a difference (rather than two products: `l_ik = a_ik / D_kk`, then `l_ik a_jk`).
    fn eliminate(&mut self, k: usize, mirror: bool) {
        let (a, m) = (&mut self.factor, self.m);
        let inv = 1.0 / a[(k, k)];
        self.inv_d[k] = inv;
        for i in k + 1..m {
            // A zero `a_ik` changes nothing (`(0 · a_jk) / D_kk` is 0 for a finite pivot and row).
            if a[(i, k)] != 0.0 {
                for j in k + 1..=i {
                    a[(i, j)] -= (a[(i, k)] * a[(j, k)]) * inv;
                }
            }
        }
        for i in k + 1..m {
            a[(i, k)] *= inv;
            if mirror {
                for j in k + 1..i {
                    a[(j, i)] = a[(i, j)];
                }
            }
        }
    }

    /// Rank-revealing factorization of the leading `m × m` block of `g` (copied; `g` is kept):
    /// elimination stops when the largest remaining relative pivot is `≤ tol_rel`; the count
    /// of accepted pivots is the rank, which is returned.
    pub fn factor_pivoted(
        &mut self,
        g: &OMatrix<f64, C, C>,
        m: usize,
        tol_rel: f64,
    ) -> Result<usize, LinalgError> {
        self.start(g, m)?;
        self.pivoted = true;
        for k in 0..m {
            // Pivot: the largest relative diagonal entry of the current Schur complement.
            let (a, w) = (&self.factor, &self.weight_perm);
            let mut p = k;
            let mut best = a[(k, k)] * w[k];
            for j in k + 1..m {
                let rho = a[(j, j)] * w[j];
                if prefer_pivot(rho, best) {
                    (p, best) = (j, rho);
                }
            }
            // Not strictly above the tolerance: also catches a zero matrix, a negative round-off
            // pivot, and a NaN tolerance.
            if !is_above(best, tol_rel) {
                break;
            }
            if p != k {
                self.factor.swap_rows(k, p);
                self.factor.swap_columns(k, p);
                self.weight_perm.swap_rows(k, p);
                self.perm.swap(k, p);
            }
            self.eliminate(k, true);
            self.rank = k + 1;
        }
        Ok(self.rank)
    }

    /// Unpivoted factorization (formula (2.6), the full-rank fast path). Fails with
    /// [`LinalgError::SmallPivot`] as soon as a relative pivot is `≤ tol_rel`, so that the caller
    /// can fall back to [`factor_pivoted`](Self::factor_pivoted) on a (nearly) rank-deficient
    /// matrix instead of producing a huge, meaningless `λ`. On success the rank is `m`.
    pub fn factor_unpivoted(
        &mut self,
        g: &OMatrix<f64, C, C>,
        m: usize,
        tol_rel: f64,
    ) -> Result<(), LinalgError> {
        self.start(g, m)?;
        self.pivoted = false;
        for k in 0..m {
            let rho = self.factor[(k, k)] * self.weight_perm[k];
            if !is_above(rho, tol_rel) {
                self.rank = 0;
                return Err(LinalgError::SmallPivot {
                    index: k,
                    pivot: rho,
                    max_diag: self.max_diag,
                });
            }
            self.eliminate(k, false);
        }
        self.rank = m;
        Ok(())
    }

    /// Factorization in the pivot order `order` (a permutation of `0..m`) with the rank `rank`
    /// of an earlier decision, without a pivot search: accepted (`true`) when each of the `rank`
    /// pivots is above `tol_rel` and, if `rank < m`, at least [`KEEP_ORDER_REL`] of the largest
    /// remaining one, and the pivots left out are all `≤ tol_rel`; that is a rank decision as
    /// valid as [`factor_pivoted`](Self::factor_pivoted)'s. `false` leaves the storage to be
    /// overwritten by another factorization.
    pub fn factor_ordered(
        &mut self,
        g: &OMatrix<f64, C, C>,
        m: usize,
        order: &[usize],
        rank: usize,
        tol_rel: f64,
    ) -> Result<bool, LinalgError> {
        assert!(
            order.len() == m && rank <= m,
            "factor_ordered: order of {} rows, rank {rank}, for {m} rows",
            order.len()
        );
        self.start(g, m)?;
        // (2.6) when full-rank, whatever the order; (2.5) with rows left out.
        self.pivoted = rank < m;
        // Gather P'GP (lower triangle), the weights with it.
        for j in 0..m {
            for i in j..m {
                self.factor[(i, j)] = g[(order[i], order[j])];
            }
            self.weight_perm[j] = self.weight[order[j]];
            self.perm[j] = order[j];
        }
        let deficient = rank < m;
        for k in 0..rank {
            let (a, w) = (&self.factor, &self.weight_perm);
            let largest_rest = (k + 1..m).map(|j| a[(j, j)] * w[j]).fold(0.0, f64::max);
            if !keeps_order(a[(k, k)] * w[k], largest_rest, tol_rel, deficient) {
                return Ok(false);
            }
            self.eliminate(k, false);
        }
        self.rank = rank;
        Ok(self.dropped_pivot() <= tol_rel)
    }

    /// The basic solution of `G λ = c` from the last factorization: `λ` is zero outside the pivot
    /// set. Writes `lambda[0..m]`; rows below are set to zero.
    pub fn solve_basic(&mut self, c: &OVector<f64, C>, lambda: &mut OVector<f64, C>) {
        lambda.fill(0.0);
        self.solve_basic_leading(c, lambda);
    }

    /// [`solve_basic`](Self::solve_basic) writing only the first `rows()` entries of `lambda`
    /// (the others are left as they are), so that a block of a few rows of a large system costs
    /// its own rows only.
    pub fn solve_basic_leading(&mut self, c: &OVector<f64, C>, lambda: &mut OVector<f64, C>) {
        let (m, r) = (self.m, self.rank);
        let l = &self.factor;
        let z = &mut self.work;
        // Forward: L11 y = (P'c)_{1..r}, then z = D11⁻¹ y.
        for i in 0..r {
            let mut s = c[self.perm[i]];
            for k in 0..i {
                s -= l[(i, k)] * z[k];
            }
            z[i] = s;
        }
        for i in 0..r {
            z[i] *= self.inv_d[i];
        }
        // Backward: L11' x = z (x overwrites z). Each row subtracts the newest `x_k` (the row
        // just below) last, so that the chain from one row to the next is one product and one
        // difference; the older terms are summed while it is computed.
        for i in (0..r).rev() {
            let mut s = z[i];
            for k in (i + 1..r).rev() {
                s -= l[(k, i)] * z[k];
            }
            z[i] = s;
        }
        for i in r..m {
            lambda[self.perm[i]] = 0.0;
        }
        for i in 0..r {
            lambda[self.perm[i]] = z[i];
        }
        debug_assert!(m <= lambda.nrows());
    }

    /// Rank found by the last factorization.
    pub fn rank(&self) -> usize {
        self.rank
    }
    /// Size of the last factorized block.
    pub fn rows(&self) -> usize {
        self.m
    }
    /// The permutation of the last factorization (first `rows()` entries are meaningful; the first
    /// `rank()` are the pivot rows; the identity after an unpivoted one).
    pub fn perm(&self) -> &[usize] {
        &self.perm[..self.m]
    }
    /// Largest diagonal entry of the last factorized `G`.
    pub fn max_diag(&self) -> f64 {
        self.max_diag
    }
    /// The weights `w_i` of the rows of `G` ([`PivotScale`]; first `rows()` entries).
    pub fn weights(&self) -> &OVector<f64, C> {
        &self.weight
    }
    /// Whether the last factorization was the pivoted one.
    pub fn was_pivoted(&self) -> bool {
        self.pivoted
    }
    /// The largest relative pivot ([`PivotScale`]) the last pivoted factorization left out (of
    /// the trailing Schur complement); 0 if none was left out.
    pub fn dropped_pivot(&self) -> f64 {
        (self.rank..self.m).map(|j| self.factor[(j, j)] * self.weight_perm[j]).fold(0.0, f64::max)
    }
    /// The pivots `D_kk` of the first `rank()` steps, in pivot order.
    pub fn pivot(&self, k: usize) -> f64 {
        assert!(k < self.rank, "pivot {k} of rank {}", self.rank);
        self.factor[(k, k)]
    }
    /// `L_ik` (`i > k`, `k < rank()`) of the unit lower triangular factor.
    pub fn l(&self, i: usize, k: usize) -> f64 {
        assert!(k < self.rank && i > k && i < self.m, "L({i}, {k}) outside the factor");
        self.factor[(i, k)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3, U3};

    #[test]
    fn full_rank_3x3() {
        let g = Matrix3::new(4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0);
        let y = Vector3::new(1.0, -2.0, 0.5);
        let c = g * y;
        let mut pc = PivotedCholesky::new(U3);
        assert_eq!(pc.factor_pivoted(&g, 3, 1e-12).unwrap(), 3);
        let mut lambda = Vector3::zeros();
        pc.solve_basic(&c, &mut lambda);
        assert!((lambda - y).norm() < 1e-13);
        pc.factor_unpivoted(&g, 3, 1e-12).unwrap();
        pc.solve_basic(&c, &mut lambda);
        assert!((lambda - y).norm() < 1e-13);
    }

    #[test]
    fn zero_matrix_has_rank_zero() {
        let g = Matrix3::zeros();
        let mut pc = PivotedCholesky::new(U3);
        assert_eq!(pc.factor_pivoted(&g, 3, 1e-12).unwrap(), 0);
        let mut lambda = Vector3::repeat(7.0);
        pc.solve_basic(&Vector3::zeros(), &mut lambda);
        assert_eq!(lambda, Vector3::zeros());
        assert!(matches!(
            pc.factor_unpivoted(&g, 3, 1e-12),
            Err(LinalgError::SmallPivot { index: 0, .. })
        ));
    }

    #[test]
    fn nan_is_an_error() {
        let mut g = Matrix3::identity();
        g[(1, 2)] = f64::NAN;
        let mut pc = PivotedCholesky::new(U3);
        assert_eq!(pc.factor_pivoted(&g, 3, 1e-12), Err(LinalgError::NonFinite { row: 1, col: 2 }));
        // Outside the leading block it does not matter.
        assert_eq!(pc.factor_pivoted(&g, 1, 1e-12), Ok(1));
    }

    #[test]
    fn leading_block_only() {
        let mut g = Matrix3::identity() * 2.0;
        g[(2, 2)] = f64::INFINITY;
        let mut pc = PivotedCholesky::new(U3);
        assert_eq!(pc.factor_pivoted(&g, 2, 1e-12).unwrap(), 2);
        let mut lambda = Vector3::zeros();
        pc.solve_basic(&Vector3::new(2.0, 4.0, 99.0), &mut lambda);
        assert!((lambda - Vector3::new(1.0, 2.0, 0.0)).norm() < 1e-15);
        assert_eq!(lambda[2], 0.0);
    }
}
