//! The pivoted and unpivoted root-free Cholesky factorizations of
//! [`pivoted_cholesky`](super::pivoted_cholesky), for a matrix whose size `R` is a compile-time
//! constant, on plain arrays.
//!
//! Why a second copy of the same algorithm: generated code knows the number of rows of each mode
//! at build time, so it calls these with `R` fixed. The first eight elimination steps are
//! written out (a macro calls the step with a literal index), so that inside each the loops
//! have constant bounds: the compiler unrolls them and drops the bounds checks, and a 5 × 5
//! factorization costs a fraction of the generic one over `C × C` storage. The arithmetic, the
//! pivot choice and the tolerance test are the same, element for element, as in the generic
//! version (a test checks the results bit for bit), so both backends make the same rank decisions.
//!
//! The steps are free functions on arrays (`ordered_factor`, `basic_solution`, ...), shared by
//! the methods of [`FixedCholesky`] and by [`solve_ordered`], the hot path of a remembered rank
//! decision, which keeps every array a local so that the compiler can hold it in registers.

// Index loops mirror the matrix algorithm, as in `pivoted_cholesky`.
#![allow(clippy::needless_range_loop)]

use super::finite::all_finite;
use super::pivoted_cholesky::{
    is_above, keeps_order, pivot_weight, prefer_pivot, LinalgError, PivotScale, KEEP_ORDER_REL,
};

/// A factorization `P' G P = L D L'` of a symmetric positive semi-definite `R × R` matrix.
#[derive(Clone, Copy, Debug)]
pub struct FixedCholesky<const R: usize> {
    /// As in `PivotedCholesky`: `L` strictly below the diagonal of the first `rank` columns,
    /// `D` (then the trailing Schur complement) on the diagonal, the upper trailing block mirrored
    /// (row-major: `a[i][j]`).
    a: [[f64; R]; R],
    /// `1 / D_kk` for the first `rank` pivots.
    inv_d: [f64; R],
    /// The weights of the rows in pivot order, and of `G` in its own order ([`PivotScale`]).
    weight_perm: [f64; R],
    weight: [f64; R],
    /// Row `k` of the permuted matrix is row `perm[k]` of `G`.
    perm: [usize; R],
    scale: PivotScale,
    rank: usize,
    max_diag: f64,
    pivoted: bool,
}

impl<const R: usize> Default for FixedCholesky<R> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const R: usize> FixedCholesky<R> {
    /// Storage for one factorization (all zero, rank 0), pivots measured by [`PivotScale::Largest`].
    pub fn new() -> Self {
        Self::with_scale(PivotScale::Largest)
    }

    /// Storage for one factorization, pivots measured by `scale`.
    pub fn with_scale(scale: PivotScale) -> Self {
        Self {
            a: [[0.0; R]; R],
            inv_d: [0.0; R],
            weight_perm: [0.0; R],
            weight: [0.0; R],
            perm: std::array::from_fn(|k| k),
            scale,
            rank: 0,
            max_diag: 0.0,
            pivoted: false,
        }
    }

    /// Rank-revealing factorization; elimination stops at the first relative pivot `≤ tol_rel`.
    pub fn pivoted(g: &[[f64; R]; R], tol_rel: f64) -> Result<Self, LinalgError> {
        let mut f = Self::new();
        f.factor_pivoted(g, tol_rel)?;
        Ok(f)
    }

    /// Unpivoted factorization (formula (2.6)); [`LinalgError::SmallPivot`] at the first relative
    /// pivot `≤ tol_rel`.
    pub fn unpivoted(g: &[[f64; R]; R], tol_rel: f64) -> Result<Self, LinalgError> {
        let mut f = Self::new();
        f.factor_unpivoted(g, tol_rel)?;
        Ok(f)
    }

    /// Copies `g`, checks it for NaN and infinities (the error names the first bad entry in
    /// column order, as the generic version does), sets the weights and the identity permutation.
    fn start(&mut self, g: &[[f64; R]; R]) -> Result<(), LinalgError> {
        self.check(g)?;
        self.a = *g;
        for i in 0..R {
            self.weight_perm[i] = self.weight[i];
            self.perm[i] = i;
        }
        Ok(())
    }

    /// The checks and weights of [`start`](Self::start), without the copy.
    #[inline(always)]
    fn check(&mut self, g: &[[f64; R]; R]) -> Result<(), LinalgError> {
        self.rank = 0;
        (self.weight, self.max_diag) = checked_weights(g, self.scale)?;
        Ok(())
    }

    /// Elimination step `k` (pivot in place), as `PivotedCholesky::eliminate`.
    #[inline(always)]
    fn eliminate(&mut self, k: usize, mirror: bool) {
        eliminate(&mut self.a, &mut self.inv_d, k);
        if mirror {
            for i in k + 1..R {
                for j in k + 1..i {
                    self.a[j][i] = self.a[i][j];
                }
            }
        }
    }

    /// Pivoted step `k`: the pivot search, the test, the swap and the elimination; `false` when
    /// the largest remaining relative pivot is not above `tol_rel` (the rank is then `k`).
    #[inline(always)]
    fn pivoted_step(&mut self, k: usize, tol_rel: f64) -> bool {
        let mut p = k;
        let mut best = self.a[k][k] * self.weight_perm[k];
        for j in k + 1..R {
            let rho = self.a[j][j] * self.weight_perm[j];
            if prefer_pivot(rho, best) {
                (p, best) = (j, rho);
            }
        }
        if !is_above(best, tol_rel) {
            return false;
        }
        if p != k {
            self.a.swap(k, p);
            for row in self.a.iter_mut() {
                row.swap(k, p);
            }
            self.weight_perm.swap(k, p);
            self.perm.swap(k, p);
        }
        self.eliminate(k, true);
        true
    }

    /// Unpivoted step `k`; the relative pivot if it is not above `tol_rel`.
    #[inline(always)]
    fn unpivoted_step(&mut self, k: usize, tol_rel: f64) -> Result<(), f64> {
        let rho = self.a[k][k] * self.weight_perm[k];
        if !is_above(rho, tol_rel) {
            return Err(rho);
        }
        self.eliminate(k, false);
        Ok(())
    }

    /// [`pivoted`](Self::pivoted) in this storage (no copies of the factor); returns the rank.
    pub fn factor_pivoted(
        &mut self,
        g: &[[f64; R]; R],
        tol_rel: f64,
    ) -> Result<usize, LinalgError> {
        self.start(g)?;
        self.pivoted = true;
        // Steps 0..8 with a literal index (see the module documentation), then a loop.
        macro_rules! written_out {
            ($($k:literal)*) => {
                'steps: {
                    $(
                        if $k >= R || !self.pivoted_step($k, tol_rel) {
                            break 'steps;
                        }
                        self.rank = $k + 1;
                    )*
                    for k in 8..R {
                        if !self.pivoted_step(k, tol_rel) {
                            break 'steps;
                        }
                        self.rank = k + 1;
                    }
                }
            };
        }
        written_out!(0 1 2 3 4 5 6 7);
        Ok(self.rank)
    }

    /// [`unpivoted`](Self::unpivoted) in this storage.
    pub fn factor_unpivoted(&mut self, g: &[[f64; R]; R], tol_rel: f64) -> Result<(), LinalgError> {
        self.start(g)?;
        self.pivoted = false;
        let small = |index: usize, pivot: f64, max_diag: f64| LinalgError::SmallPivot {
            index,
            pivot,
            max_diag,
        };
        macro_rules! written_out {
            ($($k:literal)*) => {
                $(
                    if $k < R {
                        self.unpivoted_step($k, tol_rel).map_err(|rho| small($k, rho, self.max_diag))?;
                    }
                )*
                for k in 8..R {
                    self.unpivoted_step(k, tol_rel).map_err(|rho| small(k, rho, self.max_diag))?;
                }
            };
        }
        written_out!(0 1 2 3 4 5 6 7);
        self.rank = R;
        Ok(())
    }

    /// As [`PivotedCholesky::factor_ordered`](crate::linalg::PivotedCholesky::factor_ordered): the
    /// factorization in the order `order` with the rank `rank` of an earlier decision, accepted
    /// (`true`) or not. This is the path of a mode whose rank and pivot rows persist along the
    /// motion: no pivot search, no swap, every index a constant.
    #[inline(always)]
    pub fn factor_ordered(
        &mut self,
        g: &[[f64; R]; R],
        order: &[usize; R],
        rank: usize,
        tol_rel: f64,
    ) -> Result<bool, LinalgError> {
        self.check(g)?;
        // (2.6) when full-rank, whatever the order; (2.5) with rows left out.
        self.pivoted = rank < R;
        let (a, w, inv_d, kept) = ordered_factor(g, &self.weight, order, rank, tol_rel);
        (self.a, self.weight_perm, self.inv_d, self.perm, self.rank) = (a, w, inv_d, *order, rank);
        Ok(kept && self.dropped_pivot() <= tol_rel)
    }

    /// The basic solution of `G λ = c`: zero outside the pivot rows.
    #[inline(always)]
    pub fn solve_basic(&self, c: &[f64; R]) -> [f64; R] {
        basic_solution(&self.a, &self.inv_d, &self.perm, self.rank, c)
    }

    pub fn rank(&self) -> usize {
        self.rank
    }
    pub fn perm(&self) -> &[usize; R] {
        &self.perm
    }
    pub fn max_diag(&self) -> f64 {
        self.max_diag
    }
    /// The weights `w_i` of the rows of `G` ([`PivotScale`]).
    pub fn weights(&self) -> &[f64; R] {
        &self.weight
    }
    pub fn was_pivoted(&self) -> bool {
        self.pivoted
    }
    /// The largest relative pivot the last pivoted factorization left out (0 if none was left
    /// out); as [`PivotedCholesky::dropped_pivot`](crate::linalg::PivotedCholesky::dropped_pivot).
    #[inline(always)]
    pub fn dropped_pivot(&self) -> f64 {
        dropped_pivot(&self.a, &self.weight_perm, self.rank)
    }
}

/// The weights of the rows of `g` under `scale`, and its largest diagonal entry; or the first
/// entry (in column order, as the generic version reports it) that is NaN or infinite.
#[inline(always)]
fn checked_weights<const R: usize>(
    g: &[[f64; R]; R],
    scale: PivotScale,
) -> Result<([f64; R], f64), LinalgError> {
    if !all_finite(g.as_flattened()) {
        for j in 0..R {
            for i in 0..R {
                if !g[i][j].is_finite() {
                    return Err(LinalgError::NonFinite { row: i, col: j });
                }
            }
        }
    }
    let max_diag = (0..R).map(|i| g[i][i]).fold(0.0, larger);
    Ok((std::array::from_fn(|i| pivot_weight(scale, g[i][i], max_diag)), max_diag))
}

/// The factorization of `g` in `order` (row `k` of the permuted matrix is row `order[k]`) with
/// `rank` pivots, on locals: `L` below the diagonal and `D` on it (the trailing Schur complement
/// after the pivots), the weights `w` in pivot order, `1 / D_kk`, and whether every pivot kept
/// the order ([`keeps_order`]). The caller tests the left-out pivots ([`dropped_pivot`]).
#[inline(always)]
fn ordered_factor<const R: usize>(
    g: &[[f64; R]; R],
    weight: &[f64; R],
    order: &[usize; R],
    rank: usize,
    tol_rel: f64,
) -> ([[f64; R]; R], [f64; R], [f64; R], bool) {
    assert!(rank <= R, "factor_ordered: rank {rank} of {R} rows");
    // On locals, so that the steps below, whose indices are all constants, keep them in
    // registers.
    let mut a = [[0.0; R]; R];
    for i in 0..R {
        for j in 0..=i {
            a[i][j] = g[order[i]][order[j]];
        }
    }
    let w: [f64; R] = std::array::from_fn(|i| weight[order[i]]);
    let mut inv_d = [0.0; R];
    let deficient = rank < R;
    let mut kept = true;
    macro_rules! written_out {
        ($($k:literal)*) => {
            $(
                if $k < R && $k < rank {
                    kept &= ordered_step(&mut a, &w, &mut inv_d, $k, tol_rel, deficient);
                }
            )*
            for k in 8..rank {
                kept &= ordered_step(&mut a, &w, &mut inv_d, k, tol_rel, deficient);
            }
        };
    }
    written_out!(0 1 2 3 4 5 6 7);
    (a, w, inv_d, kept)
}

/// The largest relative pivot `a_jj w_j` left out after `rank` pivots (0 if none). (A masked loop
/// over all rows rather than `rank..R`, so that every index is a constant.)
#[inline(always)]
fn dropped_pivot<const R: usize>(a: &[[f64; R]; R], w: &[f64; R], rank: usize) -> f64 {
    let mut largest = 0.0f64;
    for j in 0..R {
        if j >= rank {
            largest = larger(largest, a[j][j] * w[j]);
        }
    }
    largest
}

/// The basic solution of `G λ = c` from the factor `l` (`L` below the diagonal), `1 / D_kk`,
/// the permutation and the rank: zero outside the pivot rows. (The loops run over all `R` rows
/// with the rank as a mask, so that their bounds are constants.)
#[inline(always)]
fn basic_solution<const R: usize>(
    l: &[[f64; R]; R],
    inv_d: &[f64; R],
    perm: &[usize; R],
    r: usize,
    c: &[f64; R],
) -> [f64; R] {
    let mut z = [0.0; R];
    for i in 0..R {
        if i < r {
            let mut s = c[perm[i]];
            for k in 0..i {
                s -= l[i][k] * z[k];
            }
            z[i] = s;
        }
    }
    for i in 0..R {
        if i < r {
            z[i] *= inv_d[i];
        }
    }
    // Backward, the newest `x_k` subtracted last (as `PivotedCholesky::solve_basic`).
    for i in (0..R).rev() {
        if i < r {
            let mut s = z[i];
            for k in (i + 1..R).rev() {
                if k < r {
                    s -= l[k][i] * z[k];
                }
            }
            z[i] = s;
        }
    }
    let mut lambda = [0.0; R];
    for i in 0..R {
        if i < r {
            lambda[perm[i]] = z[i];
        }
    }
    lambda
}

/// What [`solve_ordered`] returns when the order holds.
#[derive(Clone, Copy, Debug)]
pub struct OrderedSolution<const R: usize> {
    /// The basic solution of `G λ = c`: zero outside the pivot rows.
    pub lambda: [f64; R],
    /// The weights of the rows of `G` ([`FixedCholesky::weights`]).
    pub weights: [f64; R],
    /// The largest relative pivot left out ([`FixedCholesky::dropped_pivot`]).
    pub dropped_pivot: f64,
}

/// The basic solution of `G λ = c` in the remembered `order` with `rank` pivots, as
/// [`FixedCholesky::factor_ordered`] then [`FixedCholesky::solve_basic`] compute it (the same
/// functions on the same numbers); `Ok(None)` when the order does not hold. Nothing is stored
/// in a factor: every array is a local indexed by constants, which the compiler keeps in
/// registers, whereas a [`FixedCholesky`], which the pivoted factorization indexes by run-time
/// pivots, lives in memory. This is the hot path of a mode whose rank decision persists.
#[inline(always)]
pub fn solve_ordered<const R: usize>(
    g: &[[f64; R]; R],
    c: &[f64; R],
    order: &[usize; R],
    rank: usize,
    tol_rel: f64,
    scale: PivotScale,
) -> Result<Option<OrderedSolution<R>>, LinalgError> {
    let (weights, _) = checked_weights(g, scale)?;
    let (l, w, inv_d, kept) = ordered_factor(g, &weights, order, rank, tol_rel);
    let dropped_pivot = dropped_pivot(&l, &w, rank);
    if !(kept && dropped_pivot <= tol_rel) {
        return Ok(None);
    }
    Ok(Some(OrderedSolution {
        lambda: basic_solution(&l, &inv_d, order, rank, c),
        weights,
        dropped_pivot,
    }))
}

/// `max(largest, x)` as `f64::max` computes it for a `largest` that is not NaN (a NaN `x` is
/// passed over), in one comparison: `f64::max` also handles a NaN `largest`, which costs several
/// instructions per call in the unrolled steps, and none of the maxima here starts from NaN.
#[inline(always)]
fn larger(largest: f64, x: f64) -> f64 {
    if x > largest {
        x
    } else {
        largest
    }
}

/// Elimination step `k` on the lower triangle of `a` (pivot in place): `L` below it, the
/// trailing block updated; the per-element arithmetic is `PivotedCholesky::eliminate`'s
/// (`a_ij −= (a_ik a_jk) / D_kk`, whose products wait for no division).
#[inline(always)]
fn eliminate<const R: usize>(a: &mut [[f64; R]; R], inv_d: &mut [f64; R], k: usize) {
    let inv = 1.0 / a[k][k];
    inv_d[k] = inv;
    for i in k + 1..R {
        // No test for `a_ik == 0` (the generic version skips such rows): with every index a
        // constant the branch costs more than the products it saves, and subtracting an exact
        // zero from a finite entry leaves it as it was.
        for j in k + 1..=i {
            a[i][j] -= (a[i][k] * a[j][k]) * inv;
        }
    }
    for i in k + 1..R {
        a[i][k] *= inv;
    }
}

/// Step `k` of [`FixedCholesky::factor_ordered`] on its locals (the lower triangle only: no
/// swap follows); whether the pivot keeps the order. The elimination is done either way (a
/// rejected order is refactorized), so that no branch stands in the chain of steps.
#[inline(always)]
fn ordered_step<const R: usize>(
    a: &mut [[f64; R]; R],
    w: &[f64; R],
    inv_d: &mut [f64; R],
    k: usize,
    tol_rel: f64,
    deficient: bool,
) -> bool {
    let rho = a[k][k] * w[k];
    // Every relative pivot is at most `RELATIVE_PIVOT_BOUND` (the remaining diagonal only
    // decreases, from `G_jj w_j ≤ 1`), so a pivot of at least `KEEP_ORDER_REL` times the bound
    // keeps the order whatever the others are: the search for the largest, which the common case
    // does not need, is skipped. The decision is the same either way.
    let keep = if !deficient || rho >= KEEP_ORDER_REL * RELATIVE_PIVOT_BOUND {
        keeps_order(rho, 0.0, tol_rel, deficient)
    } else {
        let mut largest_rest = 0.0f64;
        for j in k + 1..R {
            largest_rest = larger(largest_rest, a[j][j] * w[j]);
        }
        keeps_order(rho, largest_rest, tol_rel, deficient)
    };
    eliminate(a, inv_d, k);
    keep
}

/// A bound on every relative pivot `a_jj w_j` of an elimination: `a_jj ≤ G_jj` (each step
/// subtracts `(a_jk a_jk) · (1/d_k) ≥ 0`, a product of non-negative rounded factors, and
/// rounding keeps `x − y ≤ x` for `y ≥ 0`), and
/// `G_jj w_j ≤ 1` up to the rounding of `w_j` and of the product, `(1 + u)² ≤ 1 + 4u` with
/// `u = ε/2`, for both [`PivotScale`]s (`w_j = 1/G_jj`, or `1/max G_ii`); a zero row has
/// `G_jj = 0`.
const RELATIVE_PIVOT_BOUND: f64 = 1.0 + 2.0 * f64::EPSILON;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{PivotScale, PivotedCholesky};
    use nalgebra::{Matrix5, Vector5, U5};

    /// `G = B B'` with `B` 5 × 6 of rank `r` (rows beyond `r` are combinations of the first).
    fn gram(r: usize, seed: u64) -> [[f64; 5]; 5] {
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut b = [[0.0; 6]; 5];
        for row in b.iter_mut().take(r) {
            for x in row.iter_mut() {
                *x = next();
            }
        }
        for i in r..5 {
            let (w1, w2) = (next(), next());
            for j in 0..6 {
                b[i][j] = w1 * b[0][j] + w2 * b[r.saturating_sub(1)][j];
            }
        }
        let mut g = [[0.0; 5]; 5];
        for i in 0..5 {
            for j in 0..5 {
                g[i][j] = (0..6).map(|k| b[i][k] * b[j][k]).sum();
            }
        }
        g
    }

    /// Same rank, permutation and solution as the generic factorization, bit for bit.
    #[test]
    fn agrees_with_the_generic_factorization() {
        for r in 1..=5 {
            for seed in 0..20 {
                let g = gram(r, seed);
                let gm = Matrix5::from_fn(|i, j| g[i][j]);
                let c = [0.3, -1.0, 2.0, 0.5, -0.25];
                let mut generic = PivotedCholesky::new(U5);
                let rank = generic.factor_pivoted(&gm, 5, 1e-12).unwrap();
                let fixed = FixedCholesky::pivoted(&g, 1e-12).unwrap();
                assert_eq!(fixed.rank(), rank, "rank {r}, seed {seed}");
                assert_eq!(&fixed.perm()[..], generic.perm());
                let mut lambda = Vector5::zeros();
                generic.solve_basic(&Vector5::from_column_slice(&c), &mut lambda);
                assert_eq!(
                    fixed.solve_basic(&c),
                    [lambda[0], lambda[1], lambda[2], lambda[3], lambda[4]]
                );
                if r == 5 {
                    generic.factor_unpivoted(&gm, 5, 1e-12).unwrap();
                    generic.solve_basic(&Vector5::from_column_slice(&c), &mut lambda);
                    let fixed = FixedCholesky::unpivoted(&g, 1e-12).unwrap();
                    assert_eq!(
                        fixed.solve_basic(&c),
                        [lambda[0], lambda[1], lambda[2], lambda[3], lambda[4]]
                    );
                } else {
                    assert!(matches!(
                        FixedCholesky::unpivoted(&g, 1e-12),
                        Err(LinalgError::SmallPivot { .. })
                    ));
                }
            }
        }
    }

    /// The factorizations with equilibrated pivots, and in a remembered order, agree with the
    /// generic ones bit for bit, accept or reject alike.
    #[test]
    fn equilibrated_and_ordered_agree_with_the_generic_factorization() {
        let c = [0.3, -1.0, 2.0, 0.5, -0.25];
        for r in 1..=5 {
            for seed in 0..20 {
                let mut g = gram(r, seed);
                // Rows of very different scales, as constraints on bodies of different masses.
                let s = [1e-6, 1.0, 1e4, 3.0, 1e-3];
                for i in 0..5 {
                    for j in 0..5 {
                        g[i][j] *= s[i] * s[j];
                    }
                }
                let gm = Matrix5::from_fn(|i, j| g[i][j]);
                let cv = Vector5::from_column_slice(&c);
                let mut generic = PivotedCholesky::with_scale(U5, PivotScale::Equilibrated);
                let rank = generic.factor_pivoted(&gm, 5, 1e-12).unwrap();
                let mut fixed = FixedCholesky::<5>::with_scale(PivotScale::Equilibrated);
                assert_eq!(fixed.factor_pivoted(&g, 1e-12).unwrap(), rank, "rank {r}, seed {seed}");
                assert_eq!(rank, r, "equilibrated pivots are blind to the row scales");
                assert_eq!(&fixed.perm()[..], generic.perm());
                let mut lambda = Vector5::zeros();
                generic.solve_basic(&cv, &mut lambda);
                assert_eq!(
                    fixed.solve_basic(&c),
                    [lambda[0], lambda[1], lambda[2], lambda[3], lambda[4]]
                );

                // The greedy decision, remembered, holds; so it does in a rotated order when full-rank.
                let greedy: [usize; 5] = *fixed.perm();
                let orders = [greedy, [greedy[1], greedy[2], greedy[3], greedy[4], greedy[0]]];
                for order in orders {
                    let ok_generic = generic.factor_ordered(&gm, 5, &order, rank, 1e-12).unwrap();
                    let ok_fixed = fixed.factor_ordered(&g, &order, rank, 1e-12).unwrap();
                    assert_eq!(ok_fixed, ok_generic, "rank {r}, seed {seed}, order {order:?}");
                    if order == greedy {
                        assert!(
                            ok_fixed,
                            "the greedy decision holds in its own order (rank {r}, seed {seed})"
                        );
                    }
                    if ok_fixed {
                        generic.solve_basic(&cv, &mut lambda);
                        assert_eq!(
                            fixed.solve_basic(&c),
                            [lambda[0], lambda[1], lambda[2], lambda[3], lambda[4]]
                        );
                    }
                }
            }
        }
    }

    /// What makes a remembered decision fail: a pivot at the tolerance, a pivot far below the
    /// largest remaining one, a left-out row that is independent again.
    #[test]
    fn remembered_decisions_that_no_longer_hold_are_rejected() {
        // Row 2 = row 0 + row 1 (B rows b0, b1, b0 + b1): rank 2.
        let b = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]];
        let g: [[f64; 3]; 3] = std::array::from_fn(|i| {
            std::array::from_fn(|j| (0..3).map(|k| b[i][k] * b[j][k]).sum())
        });
        let mut f = FixedCholesky::<3>::with_scale(PivotScale::Equilibrated);
        assert!(f.factor_ordered(&g, &[0, 1, 2], 2, 1e-12).unwrap());
        assert!(f.factor_ordered(&g, &[2, 0, 1], 2, 1e-12).unwrap());
        // The dependent row as a pivot: its Schur pivot is zero.
        assert!(!f.factor_ordered(&g, &[0, 2, 1], 3, 1e-12).unwrap());
        // Rank 1 remembered: the left-out rows are independent (relative pivots 1/2, 1).
        assert!(!f.factor_ordered(&g, &[0, 1, 2], 1, 1e-12).unwrap());
        // A pivot below half of the largest remaining one, with rows left out: rows b0 and
        // b0 + 1e-3 b1 first leave a tiny second pivot while b2 = (0, 0, 1) waits.
        let b = [[1.0, 0.0, 0.0], [1.0, 1e-3, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 1.0]];
        let g: [[f64; 4]; 4] = std::array::from_fn(|i| {
            std::array::from_fn(|j| (0..3).map(|k| b[i][k] * b[j][k]).sum())
        });
        let mut f = FixedCholesky::<4>::with_scale(PivotScale::Equilibrated);
        assert!(!f.factor_ordered(&g, &[0, 1, 2, 3], 3, 1e-12).unwrap());
        let rank = f.factor_pivoted(&g, 1e-12).unwrap();
        assert_eq!((rank, &f.perm()[..2]), (3, &[0, 2][..]));
        let greedy = *f.perm();
        assert!(f.factor_ordered(&g, &greedy, 3, 1e-12).unwrap());
        // At full rank no margin applies: any order with pivots above the tolerance is (2.6).
        let b = [[1.0, 0.0], [1.0, 1e-3]];
        let g: [[f64; 2]; 2] = std::array::from_fn(|i| {
            std::array::from_fn(|j| (0..2).map(|k| b[i][k] * b[j][k]).sum())
        });
        assert!(f_ok(&g));
        fn f_ok(g: &[[f64; 2]; 2]) -> bool {
            FixedCholesky::<2>::with_scale(PivotScale::Equilibrated)
                .factor_ordered(g, &[0, 1], 2, 1e-12)
                .unwrap()
        }
    }

    /// Rank-deficient and consistent: the basic solution solves `G λ = c`.
    #[test]
    fn basic_solution_of_a_consistent_singular_system() {
        let g = gram(3, 7);
        let y = [1.0, -2.0, 0.5, 0.0, 3.0];
        let c: [f64; 5] = std::array::from_fn(|i| (0..5).map(|j| g[i][j] * y[j]).sum());
        let f = FixedCholesky::pivoted(&g, 1e-12).unwrap();
        assert_eq!(f.rank(), 3);
        let lambda = f.solve_basic(&c);
        for i in 0..5 {
            let gl: f64 = (0..5).map(|j| g[i][j] * lambda[j]).sum();
            assert!((gl - c[i]).abs() < 1e-10 * (1.0 + c[i].abs()), "row {i}: {gl} vs {}", c[i]);
        }
        assert_eq!(lambda.iter().filter(|x| **x == 0.0).count(), 2);
    }

    #[test]
    fn nan_and_zero() {
        let mut g = [[0.0; 3]; 3];
        assert_eq!(FixedCholesky::pivoted(&g, 1e-12).unwrap().rank(), 0);
        g[1][2] = f64::NAN;
        assert!(matches!(
            FixedCholesky::pivoted(&g, 1e-12),
            Err(LinalgError::NonFinite { row: 1, col: 2 })
        ));
    }
}
