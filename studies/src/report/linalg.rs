//! The dense linear algebra of the accuracy study of the reaction formulas
//! ([`conditioning`](super::conditioning)), written once over [`Real`] and run both in `f64` and in
//! double-double ([`Dd`]): the reference then runs exactly the algorithm of the `f64` computation
//! it checks, and differs from it only in precision. Products, Cholesky and triangular solves,
//! a Householder QR with column pivoting and its minimum-norm solution, the pivots of `G` the
//! runtime's rank test sees, and singular values by one-sided Jacobi for condition numbers.
//! Written by hand because nalgebra's factorizations need its `ComplexField` trait, which [`Dd`]
//! (arithmetic only) does not implement; for singular values there are more reasons, see
//! [`singular_values`].

use std::fmt;
use std::ops::{Add, Div, Mul, Neg, Sub};

use nalgebra::DMatrix;

use super::double_double::Dd;

/// The arithmetic the formulas need, in `f64` or in double-double, so that the reference runs
/// exactly the same algorithm as the `f64` computation it checks and differs only in precision.
pub(crate) trait Real:
    Copy
    + PartialOrd
    + fmt::Debug
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Unit of the rounding error of one operation.
    const EPSILON: f64;
    fn of(x: f64) -> Self;
    fn to_f64(self) -> f64;
    fn sqrt(self) -> Self;
    fn zero() -> Self {
        Self::of(0.0)
    }
    fn abs(self) -> Self {
        if self < Self::zero() {
            -self
        } else {
            self
        }
    }
}

impl Real for f64 {
    const EPSILON: f64 = f64::EPSILON;
    fn of(x: f64) -> f64 {
        x
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
}

impl Real for Dd {
    /// `2⁻¹⁰⁴`: double-double keeps about 106 bits, a few ulps of the low word lost per operation.
    const EPSILON: f64 = 4.930380657631324e-32;
    fn of(x: f64) -> Dd {
        Dd::from(x)
    }
    fn to_f64(self) -> f64 {
        Dd::to_f64(self)
    }
    fn sqrt(self) -> Dd {
        Dd::sqrt(self)
    }
}

/// `x > y`, false when they are not ordered (a NaN): a NaN pivot or norm counts as a breakdown.
fn is_above<T: PartialOrd>(x: T, y: T) -> bool {
    matches!(x.partial_cmp(&y), Some(std::cmp::Ordering::Greater))
}

pub(crate) fn matmul<T: Real>(x: &DMatrix<T>, y: &DMatrix<T>) -> DMatrix<T> {
    assert_eq!(x.ncols(), y.nrows());
    DMatrix::from_fn(x.nrows(), y.ncols(), |i, j| {
        (0..x.ncols()).fold(T::zero(), |s, k| s + x[(i, k)] * y[(k, j)])
    })
}

/// `X' X`.
pub(crate) fn gram<T: Real>(x: &DMatrix<T>) -> DMatrix<T> {
    DMatrix::from_fn(x.ncols(), x.ncols(), |i, j| {
        (0..x.nrows()).fold(T::zero(), |s, k| s + x[(k, i)] * x[(k, j)])
    })
}

/// The lower Cholesky factor of a symmetric matrix, `None` at the first pivot that is not
/// positive. No rank decision: (2.6) and the reference assume full rank, and a breakdown is a
/// result to report.
pub(crate) fn cholesky<T: Real>(g: &DMatrix<T>) -> Option<DMatrix<T>> {
    let n = g.nrows();
    let mut l = DMatrix::from_element(n, n, T::zero());
    for j in 0..n {
        let d = (0..j).fold(g[(j, j)], |s, k| s - l[(j, k)] * l[(j, k)]);
        if !is_above(d, T::zero()) {
            return None;
        }
        let ljj = d.sqrt();
        l[(j, j)] = ljj;
        for i in j + 1..n {
            l[(i, j)] = (0..j).fold(g[(i, j)], |s, k| s - l[(i, k)] * l[(j, k)]) / ljj;
        }
    }
    Some(l)
}

/// `L⁻¹ R` for lower triangular `L`.
pub(crate) fn forward_substitution<T: Real>(l: &DMatrix<T>, r: &DMatrix<T>) -> DMatrix<T> {
    let mut x = r.clone();
    for col in 0..x.ncols() {
        for i in 0..l.nrows() {
            let s = (0..i).fold(x[(i, col)], |s, k| s - l[(i, k)] * x[(k, col)]);
            x[(i, col)] = s / l[(i, i)];
        }
    }
    x
}

/// `L'⁻¹ R` for lower triangular `L`.
pub(crate) fn backward_substitution_transposed<T: Real>(
    l: &DMatrix<T>,
    r: &DMatrix<T>,
) -> DMatrix<T> {
    let n = l.nrows();
    let mut x = r.clone();
    for col in 0..x.ncols() {
        for i in (0..n).rev() {
            let s = (i + 1..n).fold(x[(i, col)], |s, k| s - l[(k, i)] * x[(k, col)]);
            x[(i, col)] = s / l[(i, i)];
        }
    }
    x
}

/// `X P = Q R` by Householder reflections with column pivoting (largest remaining column norm,
/// Businger–Golub), stopped when that norm is not above `tol_rel` times the first one.
pub(crate) struct PivotedQr<T> {
    /// `R` in the upper triangle of the first `rank` rows (columns in pivot order).
    r: DMatrix<T>,
    /// The reflectors `H_k = I − 2 v v' / (v'v)`, `v` acting on rows `k..`.
    reflectors: Vec<Vec<T>>,
    /// Column `k` of `X P` is column `perm[k]` of `X`.
    perm: Vec<usize>,
    pub(crate) rank: usize,
}

pub(crate) fn pivoted_qr<T: Real>(mut x: DMatrix<T>, tol_rel: f64) -> PivotedQr<T> {
    let (n, m) = x.shape();
    let mut perm: Vec<usize> = (0..m).collect();
    let mut reflectors = Vec::new();
    let mut first_norm = T::zero();
    for k in 0..m.min(n) {
        // Column norms of the trailing block, recomputed at each step rather than downdated:
        // the matrices are tiny, and downdating loses exactly the small norms this study is about.
        let tail_norm2 =
            |x: &DMatrix<T>, j: usize| (k..n).fold(T::zero(), |s, i| s + x[(i, j)] * x[(i, j)]);
        let (mut p, mut best) = (k, tail_norm2(&x, k));
        for j in k + 1..m {
            let s = tail_norm2(&x, j);
            if s > best {
                (p, best) = (j, s);
            }
        }
        let norm = best.sqrt();
        if k == 0 {
            first_norm = norm;
        }
        if !(is_above(norm, T::zero()) && is_above(norm, first_norm * T::of(tol_rel))) {
            break;
        }
        x.swap_columns(k, p);
        perm.swap(k, p);
        // Reflect column k onto ∓|x| e_k, the sign chosen so that forming v does not cancel.
        let alpha = if x[(k, k)] < T::zero() { norm } else { -norm };
        let mut v: Vec<T> = (k..n).map(|i| x[(i, k)]).collect();
        v[0] = v[0] - alpha;
        let vtv = v.iter().fold(T::zero(), |s, &vi| s + vi * vi);
        for j in k + 1..m {
            let s = (k..n).fold(T::zero(), |s, i| s + v[i - k] * x[(i, j)]);
            let f = (s + s) / vtv;
            for i in k..n {
                x[(i, j)] = x[(i, j)] - f * v[i - k];
            }
        }
        x[(k, k)] = alpha;
        for i in k + 1..n {
            x[(i, k)] = T::zero();
        }
        reflectors.push(v);
    }
    let rank = reflectors.len();
    PivotedQr { r: x, reflectors, perm, rank }
}

/// The minimum-norm solution of `B x = c` from the pivoted QR of `X = B'`.
///
/// `B = P R' Q'`, so `B x = c` is `R' y = P' c` with `y = Q' x`. The first `rank` equations
/// determine `y_1..rank` (forward substitution with `R11'`); the other components of `y` multiply
/// zero columns of the truncated `R'` and are set to zero, which is the minimum norm since
/// `|x| = |y|`. The remaining equations are the consistency conditions, not used here.
pub(crate) fn min_norm_solution<T: Real>(qr: &PivotedQr<T>, c: &DMatrix<T>) -> DMatrix<T> {
    let n = qr.r.nrows();
    let mut z = DMatrix::from_element(n, 1, T::zero());
    for k in 0..qr.rank {
        let s = (0..k).fold(c[(qr.perm[k], 0)], |s, i| s - qr.r[(i, k)] * z[(i, 0)]);
        z[(k, 0)] = s / qr.r[(k, k)];
    }
    // x = Q z = H_0 H_1 ⋯ H_{rank−1} z.
    for (k, v) in qr.reflectors.iter().enumerate().rev() {
        let vtv = v.iter().fold(T::zero(), |s, &vi| s + vi * vi);
        let s = (k..n).fold(T::zero(), |s, i| s + v[i - k] * z[(i, 0)]);
        let f = (s + s) / vtv;
        for i in k..n {
            z[(i, 0)] = z[(i, 0)] - f * v[i - k];
        }
    }
    z
}

/// The smallest pivot of a Cholesky factorization of `G`, relative to `max G_ii` (0 when a pivot
/// is not positive), with diagonal pivoting (largest remaining diagonal first, as the runtime's
/// pivoted factorization) or in the natural order (as the runtime's first attempt with no decision remembered).
/// These are the numbers the runtime compares with `rank_tol_rel`.
pub(crate) fn smallest_pivot_ratio<T: Real>(g: &DMatrix<T>, pivoting: bool) -> f64 {
    let m = g.nrows();
    let mut a = g.clone();
    let max_diag = (0..m).map(|i| a[(i, i)]).fold(T::zero(), |x, y| if y > x { y } else { x });
    let mut smallest = max_diag;
    for k in 0..m {
        if pivoting {
            let p = (k..m).fold(k, |p, j| if a[(j, j)] > a[(p, p)] { j } else { p });
            a.swap_rows(k, p);
            a.swap_columns(k, p);
        }
        let pivot = a[(k, k)];
        if !is_above(pivot, T::zero()) {
            return 0.0;
        }
        if pivot < smallest {
            smallest = pivot;
        }
        for i in k + 1..m {
            for j in k + 1..m {
                a[(i, j)] = a[(i, j)] - a[(i, k)] * a[(k, j)] / pivot;
            }
        }
    }
    (smallest / max_diag).to_f64()
}

/// Singular values of `X` (`n × m`, `n ≥ m`) by one-sided Jacobi (Hestenes): pairs of columns are
/// rotated until all are orthogonal, and the singular values are then the column norms.
///
/// Why not nalgebra's SVD: it works in `f64` only, gets small singular values only to about
/// `ε σ_max` (it returned exactly 0 for `σ_min/σ_max ≈ 1e-15`), and has an open failure on some
/// rank-deficient inputs (docs/design/reactions.md, "Why not a pseudo-inverse"). One-sided Jacobi is short, runs unchanged in double-double,
/// and determines small singular values to high relative accuracy.
fn singular_values<T: Real>(mut x: DMatrix<T>) -> Vec<T> {
    let (n, m) = x.shape();
    let tol = T::of(4.0 * T::EPSILON);
    let one = T::of(1.0);
    for _sweep in 0..60 {
        let mut rotated = false;
        for p in 0..m {
            for q in p + 1..m {
                let (mut alpha, mut beta, mut gamma) = (T::zero(), T::zero(), T::zero());
                for i in 0..n {
                    alpha = alpha + x[(i, p)] * x[(i, p)];
                    beta = beta + x[(i, q)] * x[(i, q)];
                    gamma = gamma + x[(i, p)] * x[(i, q)];
                }
                if !is_above(gamma.abs(), tol * (alpha * beta).sqrt()) {
                    continue;
                }
                rotated = true;
                // The rotation that zeroes the (p, q) entry of X'X, the smaller angle of the two.
                let zeta = (beta - alpha) / (gamma + gamma);
                let t = one / (zeta.abs() + (one + zeta * zeta).sqrt());
                let t = if zeta < T::zero() { -t } else { t };
                let c = one / (one + t * t).sqrt();
                let s = c * t;
                for i in 0..n {
                    let (xp, xq) = (x[(i, p)], x[(i, q)]);
                    x[(i, p)] = c * xp - s * xq;
                    x[(i, q)] = s * xp + c * xq;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    (0..m).map(|j| (0..n).fold(T::zero(), |s, i| s + x[(i, j)] * x[(i, j)]).sqrt()).collect()
}

/// `cond₂(X)² = cond₂(X'X)` from the singular values of `X` (in double-double).
pub(crate) fn squared_condition(x: &DMatrix<Dd>) -> f64 {
    let sv = singular_values(x.clone());
    let max = sv.iter().copied().fold(Dd::ZERO, |a, b| if b > a { b } else { a });
    let min = sv.iter().copied().fold(max, |a, b| if b < a { b } else { a });
    let ratio = (max / min).to_f64();
    ratio * ratio
}

/// `X` with every column scaled to unit length.
pub(crate) fn unit_columns(x: &DMatrix<Dd>) -> DMatrix<Dd> {
    let mut y = x.clone();
    for j in 0..y.ncols() {
        let norm = (0..y.nrows()).fold(Dd::ZERO, |s, i| s + y[(i, j)] * y[(i, j)]).sqrt();
        for i in 0..y.nrows() {
            y[(i, j)] = y[(i, j)] / norm;
        }
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_singular_values() {
        // Columns of lengths 4 and 3, orthogonal: σ = {4, 3} whatever the order.
        let x = DMatrix::from_row_slice(3, 2, &[0.0, 3.0, 4.0, 0.0, 0.0, 0.0]);
        let mut sv = singular_values(x);
        sv.sort_by(f64::total_cmp);
        assert_eq!(sv, vec![3.0, 4.0]);
        // A rotated diag(2, 1e-20) in double-double: the small one to high relative accuracy.
        // (3/5, 4/5) formed in double-double, so that c² + s² = 1 to about 1e-32.
        let (c, s) = (Dd::from(3.0) / 5.0, Dd::from(4.0) / 5.0);
        let x = DMatrix::from_row_slice(
            2,
            2,
            &[Dd::from(2.0) * c, Dd::from(-2.0) * s, Dd::from(1e-20) * s, Dd::from(1e-20) * c],
        );
        let sv = singular_values(x);
        let (big, small) = if sv[0] > sv[1] { (sv[0], sv[1]) } else { (sv[1], sv[0]) };
        assert!(((big - 2.0).to_f64()).abs() < 1e-30);
        assert!(((small - 1e-20) / 1e-20).to_f64().abs() < 1e-12, "{small}");
    }

    #[test]
    fn pivoted_qr_gives_the_minimum_norm_solution() {
        // B (2 × 3) of rank 1, c in its range: B⁺ c is c's multiple of the row direction.
        let bt = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 2.0, 4.0, 2.0, 4.0]);
        let qr = pivoted_qr(bt, 1e-12);
        assert_eq!(qr.rank, 1);
        let x = min_norm_solution(&qr, &DMatrix::from_column_slice(2, 1, &[3.0, 6.0]));
        // B x = c with x ∥ (1, 2, 2): x = 3/9 (1, 2, 2).
        let expected = [1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0];
        for (xi, ei) in x.iter().zip(expected) {
            assert!((xi - ei).abs() < 1e-15);
        }
    }
}
