//! The inverse of a small dense square matrix at run time, by in-place Gauss–Jordan elimination
//! with partial pivoting, allocation-free.
//!
//! Why: the generator inverts `P` of `u = P q̇ + h` (and `W'` of the energy form) symbolically
//! where that is cheap and exact; a larger coupled block is inverted numerically at every call
//! instead. Generated code, the interpreter and the graph evaluator all call this one algorithm
//! so that the three agree. A singular matrix gives NaN entries, which the runtime then reports
//! as a non-finite derivative with the time, mode and state.

/// Inverts the row-major `n × n` matrix `a` in place; `swaps` (length `n`) is scratch. Returns
/// `false`, with `a` filled with NaN, if a pivot is zero or not finite.
pub fn invert_in_place(a: &mut [f64], n: usize, swaps: &mut [usize]) -> bool {
    assert!(a.len() >= n * n && swaps.len() >= n, "invert_in_place: storage too small");
    for k in 0..n {
        let mut p = k;
        for i in k + 1..n {
            if a[i * n + k].abs() > a[p * n + k].abs() {
                p = i;
            }
        }
        let pivot = a[p * n + k];
        if pivot == 0.0 || !pivot.is_finite() {
            a[..n * n].fill(f64::NAN);
            return false;
        }
        swaps[k] = p;
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
        }
        // The in-place trick: column k of the identity is built where column k of A was.
        let inv = 1.0 / pivot;
        a[k * n + k] = 1.0;
        for j in 0..n {
            a[k * n + j] *= inv;
        }
        for i in 0..n {
            let f = a[i * n + k];
            if i != k && f != 0.0 {
                a[i * n + k] = 0.0;
                for j in 0..n {
                    a[i * n + j] -= f * a[k * n + j];
                }
            }
        }
    }
    // Row exchanges of A are column exchanges of A⁻¹, undone in reverse order.
    for k in (0..n).rev() {
        let p = swaps[k];
        if p != k {
            for i in 0..n {
                a.swap(i * n + k, i * n + p);
            }
        }
    }
    true
}

/// The inverse of a fixed-size matrix (row-major arrays), for generated code; NaN entries if it
/// is singular.
pub fn inverse<const N: usize>(m: &[[f64; N]; N]) -> [[f64; N]; N] {
    let mut a = *m;
    let mut swaps = [0usize; N];
    invert_in_place(a.as_flattened_mut(), N, &mut swaps);
    a
}

#[allow(clippy::needless_range_loop)]
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_times_matrix_is_the_identity() {
        // Needs pivoting (zero leading entry).
        let m = [
            [0.0, 2.0, 1.0, 0.5],
            [1.0, 0.0, 3.0, -1.0],
            [4.0, 1.0, 0.0, 2.0],
            [0.5, -2.0, 1.0, 1.0],
        ];
        let w = inverse(&m);
        for i in 0..4 {
            for j in 0..4 {
                let s: f64 = (0..4).map(|k| w[i][k] * m[k][j]).sum();
                assert!((s - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14, "({i},{j}): {s}");
            }
        }
    }

    #[test]
    fn singular_gives_nan() {
        let w = inverse(&[[1.0, 2.0], [2.0, 4.0]]);
        assert!(w.iter().flatten().all(|x| x.is_nan()));
    }
}
