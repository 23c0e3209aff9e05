//! In-place LU factorization with partial pivoting, and solves, for a real or a complex dense
//! matrix: the Newton matrices of Radau IIA ([`crate::integrate::radau5`]). Written here (not
//! `nalgebra::linalg::LU`) so that factoring allocates nothing.

use nalgebra::{Complex, DMatrix};
use std::ops::{Div, Mul, Sub};

/// Matrix entries: `f64` and `Complex<f64>`.
pub(crate) trait Entry:
    nalgebra::Scalar + Copy + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// Size for choosing pivots; `|re| + |im|` for complex numbers (no square root needed).
    fn size(self) -> f64;
}

impl Entry for f64 {
    fn size(self) -> f64 {
        self.abs()
    }
}

impl Entry for Complex<f64> {
    fn size(self) -> f64 {
        self.re.abs() + self.im.abs()
    }
}

/// Overwrites `a` (n×n) with `L` (unit lower, below the diagonal) and `U`, `P a = L U`;
/// `piv[k]` is the row swapped with row `k` at elimination step `k`. `false` if a pivot is zero
/// or not finite (the matrix is singular to working precision).
pub(crate) fn factor<T: Entry>(a: &mut DMatrix<T>, piv: &mut [usize]) -> bool {
    let n = a.nrows();
    for k in 0..n {
        let mut p = k;
        let mut best = a[(k, k)].size();
        for i in k + 1..n {
            let s = a[(i, k)].size();
            if s > best {
                best = s;
                p = i;
            }
        }
        // `!(best > 0)` also catches NaN.
        if !(best > 0.0 && best.is_finite()) {
            return false;
        }
        piv[k] = p;
        if p != k {
            a.swap_rows(k, p);
        }
        let pivot = a[(k, k)];
        for i in k + 1..n {
            a[(i, k)] = a[(i, k)] / pivot;
        }
        // Column-major storage: update column by column.
        for j in k + 1..n {
            let akj = a[(k, j)];
            for i in k + 1..n {
                a[(i, j)] = a[(i, j)] - a[(i, k)] * akj;
            }
        }
    }
    true
}

/// Solves `a x = b` in place, with `lu, piv` from [`factor`].
pub(crate) fn solve<T: Entry>(lu: &DMatrix<T>, piv: &[usize], b: &mut [T]) {
    let n = lu.nrows();
    for (k, &p) in piv[..n].iter().enumerate() {
        b.swap(k, p);
    }
    for k in 0..n {
        let bk = b[k];
        for i in k + 1..n {
            b[i] = b[i] - lu[(i, k)] * bk;
        }
    }
    for k in (0..n).rev() {
        b[k] = b[k] / lu[(k, k)];
        let bk = b[k];
        for i in 0..k {
            b[i] = b[i] - lu[(i, k)] * bk;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_solves_real_and_complex_systems() {
        let n = 4;
        let a = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                0.0
            } else {
                1.0 / (1.0 + i as f64 + 2.0 * j as f64)
            }
        });
        let x: Vec<f64> = (0..n).map(|i| i as f64 - 1.5).collect();
        let mut b: Vec<f64> = (0..n).map(|i| (0..n).map(|j| a[(i, j)] * x[j]).sum()).collect();
        let mut lu_a = a.clone();
        let mut piv = vec![0; n];
        assert!(factor(&mut lu_a, &mut piv));
        solve(&lu_a, &piv, &mut b);
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-13);
        }

        let ac = a.map(|v| Complex::new(v, 0.0))
            + DMatrix::from_diagonal_element(n, n, Complex::new(0.5, -2.0));
        let xc: Vec<Complex<f64>> =
            (0..n).map(|i| Complex::new(i as f64, 1.0 - i as f64)).collect();
        let mut bc: Vec<Complex<f64>> =
            (0..n).map(|i| (0..n).map(|j| ac[(i, j)] * xc[j]).sum()).collect();
        let mut lu_c = ac.clone();
        assert!(factor(&mut lu_c, &mut piv));
        solve(&lu_c, &piv, &mut bc);
        for i in 0..n {
            assert!((bc[i] - xc[i]).norm() < 1e-13);
        }

        let mut singular = DMatrix::from_element(2, 2, 1.0);
        assert!(!factor(&mut singular, &mut piv[..2]));
    }
}
