//! The unpivoted root-free Cholesky `G = L D L'` of a symmetric banded matrix, in band storage.
//!
//! A block of constraint rows that couple only with their neighbours (a chain of closed loops,
//! a truss built bay by bay) has a `G = A M⁻¹A'` whose entries vanish, by structure, beyond a
//! small bandwidth `w` of the diagonal. Elimination without pivoting creates no entry outside
//! that band, so the factorization costs `m w²` instead of `m³/3` and its storage `m (w + 1)`.
//!
//! It is [`PivotedCholesky::factor_unpivoted`](super::PivotedCholesky::factor_unpivoted)
//! restricted to the band, operation for operation: the same weights, the same pivot test
//! (a relative pivot `≤ tol` fails with [`LinalgError::SmallPivot`], so that the caller can take
//! the rank-revealing dense factorization), the same update `a_ij −= (a_ik a_jk) / D_kk` in the
//! same order, and the same substitutions; the terms it leaves out are products with exact
//! zeros. On a finite matrix of full rank both give the same `λ` bit for bit.

use super::pivoted_cholesky::{is_above, pivot_weight, LinalgError, PivotScale};

/// Band storage of a symmetric `m × m` matrix and its factor: row `i` holds the entries
/// `(i, i − w) … (i, i)` (those left of column 0 are unused zeros).
#[derive(Clone, Debug, Default)]
pub struct BandCholesky {
    /// `G` as the caller set it (lower band).
    g: Vec<f64>,
    /// `L` below the diagonal and `D` on it, after [`factor`](Self::factor).
    factor: Vec<f64>,
    inv_d: Vec<f64>,
    weight: Vec<f64>,
    work: Vec<f64>,
    m: usize,
    w: usize,
    scale: PivotScale,
}

impl BandCholesky {
    /// Empty storage, pivots measured by `scale`; [`reserve`](Self::reserve) sizes it.
    pub fn new(scale: PivotScale) -> Self {
        Self { scale, ..Self::default() }
    }

    /// Storage for matrices of `m` rows and bandwidth `w` (it only grows): the one allocation,
    /// made before the hot path.
    pub fn reserve(&mut self, m: usize, w: usize) {
        let len = m * (w + 1);
        if self.g.len() < len {
            self.g.resize(len, 0.0);
            self.factor.resize(len, 0.0);
        }
        for v in [&mut self.inv_d, &mut self.weight, &mut self.work] {
            if v.len() < m {
                v.resize(m, 0.0);
            }
        }
    }

    /// Starts a matrix of `m` rows and bandwidth `w`, all zero; set its lower band with
    /// [`set`](Self::set). Grows the storage if [`reserve`](Self::reserve) did not.
    pub fn start(&mut self, m: usize, w: usize) {
        self.reserve(m, w);
        self.m = m;
        self.w = w;
        self.g[..m * (w + 1)].fill(0.0);
    }

    #[inline(always)]
    fn at(&self, i: usize, j: usize) -> usize {
        debug_assert!(j <= i && i - j <= self.w && i < self.m);
        i * (self.w + 1) + (j + self.w - i)
    }

    /// `G_ij = G_ji = x` for `j ≤ i ≤ j + w`.
    #[inline(always)]
    pub fn set(&mut self, i: usize, j: usize, x: f64) {
        let k = self.at(i, j);
        self.g[k] = x;
    }

    /// `G_ij` for `j ≤ i` (zero beyond the band).
    pub fn g(&self, i: usize, j: usize) -> f64 {
        if i - j > self.w {
            0.0
        } else {
            self.g[self.at(i, j)]
        }
    }

    pub fn rows(&self) -> usize {
        self.m
    }

    pub fn bandwidth(&self) -> usize {
        self.w
    }

    /// The weight `w_i` of row `i` (`1/G_ii` for [`PivotScale::Equilibrated`]).
    pub fn weight(&self, i: usize) -> f64 {
        self.weight[i]
    }

    /// `G = L D L'` without pivoting. Fails with [`LinalgError::NonFinite`] on a NaN or an
    /// infinity in the band, and with [`LinalgError::SmallPivot`] as soon as a relative pivot
    /// is `≤ tol_rel` (then the factor is not usable).
    pub fn factor(&mut self, tol_rel: f64) -> Result<(), LinalgError> {
        let (m, w) = (self.m, self.w);
        let len = m * (w + 1);
        let mut max_diag = 0.0f64;
        for i in 0..m {
            for j in i.saturating_sub(w)..=i {
                let x = self.g[self.at(i, j)];
                if !x.is_finite() {
                    return Err(LinalgError::NonFinite { row: i, col: j });
                }
            }
            max_diag = max_diag.max(self.g[self.at(i, i)]);
        }
        for i in 0..m {
            self.weight[i] = pivot_weight(self.scale, self.g[self.at(i, i)], max_diag);
        }
        self.factor[..len].copy_from_slice(&self.g[..len]);
        for k in 0..m {
            let rho = self.factor[self.at(k, k)] * self.weight[k];
            if !is_above(rho, tol_rel) {
                return Err(LinalgError::SmallPivot { index: k, pivot: rho, max_diag });
            }
            self.eliminate(k);
        }
        Ok(())
    }

    /// Step `k`: `L` below the pivot and the trailing band updated, as the dense elimination
    /// does it (rows beyond `k + w` have a zero in column `k` and are skipped there too).
    fn eliminate(&mut self, k: usize) {
        let last = (k + self.w).min(self.m - 1);
        let inv = 1.0 / self.factor[self.at(k, k)];
        self.inv_d[k] = inv;
        for i in k + 1..=last {
            let a_ik = self.factor[self.at(i, k)];
            if a_ik != 0.0 {
                for j in k + 1..=i {
                    let a_jk = self.factor[self.at(j, k)];
                    let ij = self.at(i, j);
                    self.factor[ij] -= (a_ik * a_jk) * inv;
                }
            }
        }
        for i in k + 1..=last {
            let ik = self.at(i, k);
            self.factor[ik] *= inv;
        }
    }

    /// `G λ = c` from the last successful [`factor`](Self::factor): `lambda[..m]` from `c[..m]`.
    // Indexed as `PivotedCholesky::solve_basic_leading` is, so that the two read alike.
    #[allow(clippy::needless_range_loop)]
    pub fn solve(&mut self, c: &[f64], lambda: &mut [f64]) {
        let (m, w) = (self.m, self.w);
        let z = &mut self.work;
        for i in 0..m {
            let mut s = c[i];
            for k in i.saturating_sub(w)..i {
                s -= self.factor[i * (w + 1) + (k + w - i)] * z[k];
            }
            z[i] = s;
        }
        for i in 0..m {
            z[i] *= self.inv_d[i];
        }
        for i in (0..m).rev() {
            let mut s = z[i];
            for k in (i + 1..=(i + w).min(m.saturating_sub(1))).rev() {
                s -= self.factor[k * (w + 1) + (i + w - k)] * z[k];
            }
            z[i] = s;
        }
        lambda[..m].copy_from_slice(&z[..m]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::PivotedCholesky;
    use nalgebra::{DMatrix, DVector, Dyn};

    /// A banded `G = B B'` of `m` rows, each row of `B` nonzero on the columns `i … i + w`
    /// (so that rows more than `w` apart share none), with entries from a fixed recurrence.
    fn banded(m: usize, w: usize) -> DMatrix<f64> {
        let n = m + w;
        let mut x = 0.3f64;
        let b = DMatrix::from_fn(m, n, |i, j| {
            if j >= i && j <= i + w {
                x = (x * 3.7 + 0.11).fract();
                x - 0.4
            } else {
                0.0
            }
        });
        &b * b.transpose()
    }

    fn band_of(g: &DMatrix<f64>, w: usize) -> BandCholesky {
        let m = g.nrows();
        let mut band = BandCholesky::new(PivotScale::Equilibrated);
        band.start(m, w);
        for i in 0..m {
            for j in i.saturating_sub(w)..=i {
                band.set(i, j, g[(i, j)]);
            }
        }
        band
    }

    /// The band factorization is the dense unpivoted one: the same `λ`, bit for bit, and the
    /// solution of `G λ = c` to round-off.
    #[test]
    fn equals_the_dense_unpivoted_factorization() {
        for &(m, w) in &[(1, 0), (2, 1), (7, 2), (40, 3), (41, 6)] {
            let g = banded(m, w);
            let c = DVector::from_fn(m, |i, _| (i as f64 * 0.7).sin() + 0.2);
            let mut band = band_of(&g, w);
            band.factor(1e-12).unwrap();
            let mut lambda = vec![0.0; m];
            band.solve(c.as_slice(), &mut lambda);

            let mut dense = PivotedCholesky::with_scale(Dyn(m), PivotScale::Equilibrated);
            dense.factor_unpivoted(&g, m, 1e-12).unwrap();
            let mut lambda_dense = DVector::zeros(m);
            dense.solve_basic(&c, &mut lambda_dense);
            for i in 0..m {
                assert_eq!(lambda[i].to_bits(), lambda_dense[i].to_bits(), "m {m} w {w} row {i}");
                assert_eq!(band.weight(i), dense.weights()[i]);
            }
            let r = &g * DVector::from_column_slice(&lambda) - &c;
            assert!(r.norm() <= 1e-9 * c.norm(), "m {m} w {w}: residual {}", r.norm());
        }
    }

    /// A row that depends on its neighbours (row 5 = row 4 of `B`) stops the factorization at
    /// its pivot, as the dense one does, for the caller to take the pivoted one.
    #[test]
    fn dependent_row_is_a_small_pivot() {
        let (m, w) = (9, 2);
        let mut g = banded(m, w);
        // Row and column 5 copy 4 (B's row 5 := row 4 keeps the band: they share columns).
        for j in 0..m {
            g[(5, j)] = g[(4, j)];
            g[(j, 5)] = g[(j, 4)];
        }
        g[(5, 5)] = g[(4, 4)];
        let w = w + 1;
        let mut band = band_of(&g, w);
        match band.factor(1e-12) {
            Err(LinalgError::SmallPivot { index, .. }) => assert_eq!(index, 5),
            other => panic!("expected a small pivot at row 5, got {other:?}"),
        }
        let mut dense = PivotedCholesky::with_scale(Dyn(m), PivotScale::Equilibrated);
        match dense.factor_unpivoted(&g, m, 1e-12) {
            Err(LinalgError::SmallPivot { index, .. }) => assert_eq!(index, 5),
            other => panic!("dense: {other:?}"),
        }
    }

    /// A NaN in the band is reported with its place.
    #[test]
    fn non_finite_entry_is_reported() {
        let g = banded(5, 1);
        let mut band = band_of(&g, 1);
        band.set(3, 2, f64::NAN);
        assert_eq!(band.factor(1e-12), Err(LinalgError::NonFinite { row: 3, col: 2 }));
    }
}
