//! The reaction kernel of a mode, built symbolically where `M` allows it cheaply and
//! exactly: `a = M⁻¹F`, `K = M⁻¹A'`, `G = A K`, `c = b − A a` (formula (2.5); docs/design/reactions.md#reaction-kernel).
//!
//! - `M` diagonal by structure: `M⁻¹` is element-wise division. `1/M_jj` depends on parameters
//!   only in most models and is then hoisted into `refresh`.
//! - `M` constant (parameters only, not diagonal): `M = L L'` is factorized symbolically; every
//!   entry of `L` is a parameter-only expression, so the factorization is computed once per
//!   parameter set by `refresh`, never per call, and `M⁻¹` is applied by substitution.
//! - Otherwise there is no reaction kernel: the runtime factorizes `M` at each call.
//!
//! Structural zeros of `A` fold away as the nodes are built, so `G` costs only the products that
//! can be nonzero. What is left for run time is the rank decision on `G`
//! (`mechgen_runtime::__private::solve_kernel`).

// Index loops mirror the matrix algorithms (Cholesky, substitution).
#![allow(clippy::needless_range_loop)]

use crate::blocks::RowBlock;
use crate::expr::{Func, Graph, NodeId};

/// How `M⁻¹` is applied in the reaction kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MassForm {
    Diagonal,
    /// Constant and not diagonal: factorized symbolically, computed once per parameter set.
    Constant,
}

impl MassForm {
    pub fn describe(self) -> &'static str {
        match self {
            MassForm::Diagonal => "diagonal: M⁻¹ is element-wise division",
            MassForm::Constant => "constant: M = L L' factorized once per parameter set (refresh)",
        }
    }
}

/// The reaction kernel of one mode (`m` rows, `n` velocities).
#[derive(Clone, Debug)]
pub struct KernelRows {
    /// `G = A M⁻¹ A'`, `m × m`, symmetric (both triangles hold the same nodes).
    pub g: Vec<Vec<NodeId>>,
    /// `c = b − A M⁻¹ F`, `m`.
    pub c: Vec<NodeId>,
    /// `a = M⁻¹ F`, `n`.
    pub a_free: Vec<NodeId>,
    /// `K = M⁻¹ A'`, `n × m`: `u̇ = a + K λ`.
    pub k: Vec<Vec<NodeId>>,
    /// `M` is positive definite exactly when all of these are `> 0`: its diagonal (diagonal
    /// `M`) or the pivots of its Cholesky factorization (constant `M`). Checked at every call
    /// (parameter-only, so hoisted), because a zero or negative entry would otherwise fold away
    /// silently where `A` or `F` has a structural zero.
    pub pivots: Vec<NodeId>,
}

/// `M⁻¹` applied symbolically.
enum MassInverse {
    Diagonal(Vec<NodeId>),
    /// `L`, lower triangular (`l[i][j]`, `j ≤ i`).
    Cholesky(Vec<Vec<NodeId>>),
}

/// `M⁻¹` and the quantities that must be positive for it to exist (see [`KernelRows::pivots`]).
struct Inverse {
    inv: MassInverse,
    pivots: Vec<NodeId>,
}

impl MassInverse {
    fn of(g: &mut Graph, mass: &[Vec<NodeId>], form: MassForm) -> Inverse {
        let n = mass.len();
        match form {
            MassForm::Diagonal => {
                let one = g.one();
                let inv = MassInverse::Diagonal((0..n).map(|i| g.div(one, mass[i][i])).collect());
                Inverse { inv, pivots: (0..n).map(|i| mass[i][i]).collect() }
            }
            MassForm::Constant => {
                let zero = g.zero();
                let mut pivots = Vec::with_capacity(n);
                let mut l = vec![vec![zero; n]; n];
                for j in 0..n {
                    let mut terms = vec![mass[j][j]];
                    for k in 0..j {
                        let sq = g.mul(l[j][k], l[j][k]);
                        terms.push(g.neg(sq));
                    }
                    let pivot = g.sum(&terms);
                    pivots.push(pivot);
                    l[j][j] = g.call(Func::Sqrt, pivot);
                    for i in j + 1..n {
                        let mut terms = vec![mass[i][j]];
                        for k in 0..j {
                            let p = g.mul(l[i][k], l[j][k]);
                            terms.push(g.neg(p));
                        }
                        let s = g.sum(&terms);
                        l[i][j] = g.div(s, l[j][j]);
                    }
                }
                Inverse { inv: MassInverse::Cholesky(l), pivots }
            }
        }
    }

    /// `M⁻¹ y`.
    fn apply(&self, g: &mut Graph, y: &[NodeId]) -> Vec<NodeId> {
        match self {
            MassInverse::Diagonal(inv) => {
                y.iter().zip(inv).map(|(&yi, &di)| g.mul(yi, di)).collect()
            }
            MassInverse::Cholesky(l) => {
                let n = y.len();
                // L z = y, then L' x = z.
                let mut z = Vec::with_capacity(n);
                for i in 0..n {
                    let mut terms = vec![y[i]];
                    for (k, &zk) in z.iter().enumerate() {
                        let p = g.mul(l[i][k], zk);
                        terms.push(g.neg(p));
                    }
                    let s = g.sum(&terms);
                    z.push(g.div(s, l[i][i]));
                }
                let mut x = vec![g.zero(); n];
                for i in (0..n).rev() {
                    let mut terms = vec![z[i]];
                    for k in i + 1..n {
                        let p = g.mul(l[k][i], x[k]);
                        terms.push(g.neg(p));
                    }
                    let s = g.sum(&terms);
                    x[i] = g.div(s, l[i][i]);
                }
                x
            }
        }
    }
}

/// Whether every off-diagonal entry of `m` is symbolically zero.
pub fn is_diagonal(g: &Graph, m: &[Vec<NodeId>]) -> bool {
    m.iter()
        .enumerate()
        .all(|(i, row)| row.iter().enumerate().all(|(j, &x)| i == j || g.is_zero(x)))
}

/// How `M` can be inverted symbolically, if it can.
pub fn mass_form(g: &Graph, mass: &[Vec<NodeId>]) -> Option<MassForm> {
    if is_diagonal(g, mass) {
        return Some(MassForm::Diagonal);
    }
    let constant = mass.iter().flatten().all(|&x| g.depends(x).params_only());
    constant.then_some(MassForm::Constant)
}

/// The most rows of a mode with a reaction kernel, and the most rows of one of its blocks: the
/// kernel keeps `G`, `M⁻¹A'` and `A` in local arrays (`8 (R² + 2 n R)` bytes of stack) and
/// builds `G` entry by entry, so that beyond these a mode is solved by the generic solve
/// (block by block, from the numeric `A`), which grows with the nonzeros. A larger block would
/// be a dense symbolic `G` of `R²` entries: 2,000 redundant rods are 4 million of them.
pub const KERNEL_MAX_ROWS: usize = 32;

// A kernel mode's blocks each have a memory of their decision in the kernel's context, one per
// block: at most one per row (`mechgen_runtime::__private::KernelContext::block_memory`).
const _: () = assert!(KERNEL_MAX_ROWS <= mechgen_runtime::reaction::REMEMBERED_ROWS);

/// One mode's rows as the kernel takes them: `A`, `b` and the blocks of the rows.
pub type ModeSystem<'a> = (&'a [Vec<NodeId>], &'a [NodeId], &'a [RowBlock]);

/// The reaction kernels of the modes given by their rows `(A, b)` and their blocks, sharing
/// `a` and `M⁻¹` between modes; `None` for a mode beyond [`KERNEL_MAX_ROWS`].
pub fn kernel_rows(
    g: &mut Graph,
    mass: &[Vec<NodeId>],
    force: &[NodeId],
    form: MassForm,
    modes: &[ModeSystem<'_>],
) -> Vec<Option<KernelRows>> {
    let Inverse { inv, pivots } = MassInverse::of(g, mass, form);
    let a_free = inv.apply(g, force);
    let dot = |g: &mut Graph, x: &[NodeId], y: &[NodeId]| {
        let mut terms = Vec::new();
        for (&p, &q) in x.iter().zip(y) {
            if !g.is_zero(p) && !g.is_zero(q) {
                terms.push(g.mul(p, q));
            }
        }
        g.sum(&terms)
    };
    modes
        .iter()
        .map(|&(a, b, blocks)| {
            let m = a.len();
            if m > KERNEL_MAX_ROWS {
                return None;
            }
            // Column i of K is M⁻¹ (row i of A)'.
            let cols: Vec<Vec<NodeId>> = a.iter().map(|row| inv.apply(g, row)).collect();
            let n = a_free.len();
            let k: Vec<Vec<NodeId>> =
                (0..n).map(|j| (0..m).map(|i| cols[i][j]).collect()).collect();
            // G is zero between blocks by structure: only the entries within one are built.
            let mut gm = vec![vec![g.zero(); m]; m];
            for block in blocks {
                for (bi, &i) in block.rows.iter().enumerate() {
                    for &j in &block.rows[..=bi] {
                        let x = dot(g, &a[i], &cols[j]);
                        gm[i][j] = x;
                        gm[j][i] = x;
                    }
                }
            }
            let c = (0..m)
                .map(|i| {
                    let aa = dot(g, &a[i], &a_free);
                    g.sub(b[i], aa)
                })
                .collect();
            Some(KernelRows { g: gm, c, a_free: a_free.clone(), k, pivots: pivots.clone() })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::eval::Env;
    use crate::expr::Var;

    /// A constant 3 × 3 `M` over parameters: the symbolic `M⁻¹ y` matches a numeric solve.
    #[test]
    fn constant_mass_inverse_matches_a_numeric_solve() {
        let mut g = Graph::new();
        let p: Vec<NodeId> = (0..3).map(|i| g.var(Var::Param(i))).collect();
        let (two, half) = (g.constant(2.0), g.constant(0.5));
        let m00 = g.mul(two, p[0]);
        let m01 = g.mul(half, p[1]);
        let zero = g.zero();
        let mass = vec![vec![m00, m01, zero], vec![m01, p[0], p[2]], vec![zero, p[2], p[1]]];
        assert_eq!(mass_form(&g, &mass), Some(MassForm::Constant));
        let y: Vec<NodeId> = (0..3).map(|i| g.var(Var::Q(i))).collect();
        let inv = MassInverse::of(&mut g, &mass, MassForm::Constant).inv;
        let x = inv.apply(&mut g, &y);
        let (pv, qv) = ([3.0, 1.5, 0.7], [0.4, -1.0, 2.0]);
        let env = Env { t: 0.0, q: &qv, u: &[], p: &pv, r: &[] };
        let mn =
            mechgen_runtime::nalgebra::Matrix3::from_fn(|i, j| g.eval_many(&[mass[i][j]], &env)[0]);
        let xn = mn
            .cholesky()
            .unwrap()
            .solve(&mechgen_runtime::nalgebra::Vector3::from_column_slice(&qv));
        for i in 0..3 {
            let xi = g.eval_many(&[x[i]], &env)[0];
            assert!((xi - xn[i]).abs() < 1e-14 * xn.norm(), "{i}: {xi} vs {}", xn[i]);
        }
    }

    /// A mass matrix that depends on `q` has no reaction kernel.
    #[test]
    fn configuration_dependent_mass_has_no_kernel() {
        let mut g = Graph::new();
        let q = g.var(Var::Q(0));
        let one = g.one();
        let mass = vec![vec![one, q], vec![q, one]];
        assert_eq!(mass_form(&g, &mass), None);
    }
}
