//! The reaction formulas of the seed paper (§2) on one [`Problem`], in either precision: (2.6)
//! `A' G⁻¹ c` with an unpivoted Cholesky of `G`, (2.4) `L B⁺ c` from a column-pivoted QR of `B'`
//! with the cutoff [`B_RANK_TOL`], and, from (2.6) in double-double, the reference that every
//! `f64` result is measured against ([`relative_error`]).

use nalgebra::DMatrix;

use super::families::Problem;
use crate::report::double_double::Dd;
use crate::report::linalg::{
    backward_substitution_transposed, cholesky, forward_substitution, gram, matmul,
    min_norm_solution, pivoted_qr, Real,
};

/// Relative cutoff of the rank decision of (2.4), on the diagonal of `R` (≈ singular values of
/// `B`). Why `1e-12` on `B` while the runtime uses `1e-12` on the pivots of `G`: the round-off
/// floor of an orthogonal factorization of `B` is about `n ε σ_max(B) ≈ 1e-15 σ_max`, so `1e-12`
/// keeps the same three orders of margin above round-off as the runtime's choice does above the
/// floor of `G` (`m ε max G_ii`). On the scale of `G` it is a pivot threshold of `1e-24`, which
/// is the point of (2.4): it can resolve near-dependent rows that `G` has already lost.
pub const B_RANK_TOL: f64 = 1e-12;

/// What every formula starts from, for a subset of the rows of `A`.
pub(crate) struct Prepared<T> {
    /// `M = L L'`.
    l: DMatrix<T>,
    /// `A'` (`n × rows`).
    at: DMatrix<T>,
    /// `B' = L⁻¹ A'`.
    pub(crate) bt: DMatrix<T>,
    /// `c = b − A a`, `a = M⁻¹ F` (`rows × 1`).
    c: DMatrix<T>,
}

pub(crate) fn prepare<T: Real>(p: &Problem, rows: &[usize]) -> Option<Prepared<T>> {
    let n = p.mass.nrows();
    let l = cholesky(&p.mass.map(T::of))?;
    let at = DMatrix::from_fn(n, rows.len(), |j, k| T::of(p.a[(rows[k], j)]));
    let bt = forward_substitution(&l, &at);
    let force = DMatrix::from_fn(n, 1, |j, _| T::of(p.force[j]));
    let a_free = backward_substitution_transposed(&l, &forward_substitution(&l, &force));
    let c = DMatrix::from_fn(rows.len(), 1, |k, _| {
        (0..n).fold(T::of(p.b[rows[k]]), |s, j| s - at[(j, k)] * a_free[(j, 0)])
    });
    Some(Prepared { l, at, bt, c })
}

/// (2.6): `A' G⁻¹ c` with an unpivoted Cholesky of `G = B B'`; `None` if it breaks down.
pub(crate) fn formula_26<T: Real>(prep: &Prepared<T>) -> Option<DMatrix<T>> {
    let lg = cholesky(&gram(&prep.bt))?;
    let lambda = backward_substitution_transposed(&lg, &forward_substitution(&lg, &prep.c));
    Some(matmul(&prep.at, &lambda))
}

/// (2.4): `L B⁺ c`, `B⁺ c` from the pivoted QR of `B'`; also returns the rank it decided.
pub(crate) fn formula_24<T: Real>(prep: &Prepared<T>, tol_rel: f64) -> (DMatrix<T>, usize) {
    let qr = pivoted_qr(prep.bt.clone(), tol_rel);
    let x = min_norm_solution(&qr, &prep.c);
    (matmul(&prep.l, &x), qr.rank)
}

/// The double-double reference `A'λ`: (2.6) in double-double on the rows of full rank (all rows,
/// or [`Problem::independent_rows`]). `None` if `M` or that `G` is not positive definite.
pub fn reference_reaction(p: &Problem) -> Option<Vec<Dd>> {
    let rows: Vec<usize> = p.independent_rows.clone().unwrap_or_else(|| (0..p.rows()).collect());
    let prep = prepare::<Dd>(p, &rows)?;
    formula_26(&prep).map(|x| x.iter().copied().collect())
}

/// `|x − r| / |r|` (2-norms).
pub(crate) fn relative_error(x: &[f64], r: &[f64]) -> f64 {
    let num: f64 = x.iter().zip(r).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    let den: f64 = r.iter().map(|a| a * a).sum::<f64>().sqrt();
    num / den
}

pub(crate) fn to_f64s<T: Real>(x: &DMatrix<T>) -> Vec<f64> {
    x.iter().map(|v| v.to_f64()).collect()
}
