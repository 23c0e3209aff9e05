//! Square linear systems `P x = r` solved symbolically.
//!
//! - Up to [`CRAMER_MAX`] unknowns, by Cramer's rule with memoized cofactor expansion:
//!   `x_j = det(P with column j replaced by r) / det P`. The only division is by `det P`, so the
//!   solution is singular exactly where `P` is. (Elimination would divide by its pivots, and a
//!   pivot such as `cos θ` of a rotation vanishes where the matrix is perfectly invertible.)
//! - Beyond that, a general block that depends on the state is inverted numerically at every
//!   call ([`Graph::inverse`]: its entries become run-time values whose derivatives follow
//!   `∂(P⁻¹) = −P⁻¹ (∂P) P⁻¹`), so it too is singular only where `P` is. Constant, identity,
//!   permutation and triangular blocks are eliminated symbolically (structural pivots, constant
//!   ones preferred; callers check the pivots at the initial state).
//!
//! A `P` made of independent blocks (block-diagonal up to a permutation) is solved block by
//! block, so Cramer's rule applies to each block of up to [`CRAMER_MAX`] unknowns, however large
//! `P` is. For an identity, permutation or triangular `P` the graph's simplification (multiplication by
//! zero, division by one) leaves only what is needed. The denominators are returned so that
//! callers can check them at the initial state.

// Index loops mirror the matrix algorithms (cofactors, elimination).
#![allow(clippy::needless_range_loop)]

use super::graph::Graph;
use super::node::NodeId;

/// The structure of a square matrix of nodes, for reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Structure {
    Identity,
    /// One nonzero per row and column, each a constant.
    Permutation,
    Triangular,
    General,
}

impl Structure {
    /// As `mechgen check` reports the structure of `P`.
    pub fn describe(self) -> &'static str {
        match self {
            Structure::Identity => "is the identity",
            Structure::Permutation => "is a scaled permutation",
            Structure::Triangular => "is triangular: substitution",
            Structure::General => "general: Cramer's rule per block of up to 8, larger state-dependent blocks inverted at run time",
        }
    }

    pub fn of(g: &Graph, p: &[Vec<NodeId>]) -> Structure {
        let n = p.len();
        let nz = |i: usize, j: usize| !g.is_zero(p[i][j]);
        if (0..n)
            .all(|i| (0..n).all(|j| g.as_const(p[i][j]) == Some(if i == j { 1.0 } else { 0.0 })))
        {
            return Structure::Identity;
        }
        let one_per_row = (0..n).all(|i| {
            (0..n).filter(|&j| nz(i, j)).count() == 1
                && (0..n).all(|j| !nz(i, j) || g.as_const(p[i][j]).is_some())
        });
        let one_per_col = (0..n).all(|j| (0..n).filter(|&i| nz(i, j)).count() == 1);
        if one_per_row && one_per_col {
            return Structure::Permutation;
        }
        let lower = (0..n).all(|i| (i + 1..n).all(|j| !nz(i, j)));
        let upper = (0..n).all(|i| (0..i).all(|j| !nz(i, j)));
        if lower || upper {
            Structure::Triangular
        } else {
            Structure::General
        }
    }
}

/// Largest system solved by Cramer's rule (its cost grows like `n 2ⁿ`, pruned by structural zeros).
pub const CRAMER_MAX: usize = 8;

/// `x` with `P x = r` (`P` square, rows of nodes), and the denominators used (`det` of each
/// block, or the elimination's pivots). `Err(col)`: `P` is singular by structure (column `col`
/// has no pivot).
///
/// `P` is first split into its independent blocks (the connected components of its nonzero
/// pattern), so a block-diagonal `P` — after any permutation — is solved block by block.
pub fn solve(
    g: &mut Graph,
    p: &[Vec<NodeId>],
    r: &[NodeId],
) -> Result<(Vec<NodeId>, Vec<NodeId>), usize> {
    let n = r.len();
    let blocks = blocks(g, p);
    if blocks.len() == 1 {
        return solve_block(g, p, r);
    }
    let mut x = vec![g.zero(); n];
    let mut dens = Vec::new();
    for (rows, cols) in blocks {
        if rows.len() != cols.len() {
            return Err(eliminate(g, p, r).err().unwrap_or(cols.first().copied().unwrap_or(0)));
        }
        let sub: Vec<Vec<NodeId>> =
            rows.iter().map(|&i| cols.iter().map(|&j| p[i][j]).collect()).collect();
        let rhs: Vec<NodeId> = rows.iter().map(|&i| r[i]).collect();
        let (xs, d) = solve_block(g, &sub, &rhs).map_err(|c| cols[c])?;
        for (&j, xj) in cols.iter().zip(xs) {
            x[j] = xj;
        }
        dens.extend(d);
    }
    Ok((x, dens))
}

/// The connected components of the bipartite row–column graph of `p`'s nonzeros: `(rows, cols)`
/// of each, in order of their first row. A zero row or column is a component of its own.
fn blocks(g: &Graph, p: &[Vec<NodeId>]) -> Vec<(Vec<usize>, Vec<usize>)> {
    let n = p.len();
    let mut row_block = vec![usize::MAX; n];
    let mut col_block = vec![usize::MAX; n];
    let mut out = Vec::new();
    for start in 0..n {
        if row_block[start] != usize::MAX {
            continue;
        }
        let b = out.len();
        let (mut rows, mut cols) = (vec![start], Vec::new());
        row_block[start] = b;
        let mut k = 0;
        while k < rows.len() {
            let i = rows[k];
            for j in 0..n {
                if col_block[j] == usize::MAX && !g.is_zero(p[i][j]) {
                    col_block[j] = b;
                    cols.push(j);
                    for (i2, rb) in row_block.iter_mut().enumerate() {
                        if *rb == usize::MAX && !g.is_zero(p[i2][j]) {
                            *rb = b;
                            rows.push(i2);
                        }
                    }
                }
            }
            k += 1;
        }
        rows.sort_unstable();
        cols.sort_unstable();
        out.push((rows, cols));
    }
    // Columns no row reaches: zero columns, singular.
    let stray: Vec<usize> = (0..n).filter(|&j| col_block[j] == usize::MAX).collect();
    if !stray.is_empty() {
        out.push((Vec::new(), stray));
    }
    out
}

/// One block: Cramer's rule when small and general; inverted numerically at run time when larger,
/// general and state-dependent ([`Graph::inverse`]: `x = P⁻¹ r` with `P⁻¹` as run-time values
/// whose derivatives the graph knows); elimination otherwise (identity, permutation, triangular,
/// or constant).
fn solve_block(
    g: &mut Graph,
    p: &[Vec<NodeId>],
    r: &[NodeId],
) -> Result<(Vec<NodeId>, Vec<NodeId>), usize> {
    let n = r.len();
    let general = Structure::of(g, p) == Structure::General;
    let varies = p.iter().flatten().any(|&x| {
        let d = g.depends(x);
        d.t || d.q
    });
    if n > CRAMER_MAX && general && varies {
        // Structurally singular blocks are still refused at build time.
        if let Some(col) = unmatched_column(g, p) {
            return Err(col);
        }
        let w = g.inverse(p);
        let x = (0..n)
            .map(|i| {
                let terms: Vec<NodeId> = (0..n).map(|j| g.mul(w[i][j], r[j])).collect();
                g.sum(&terms)
            })
            .collect();
        return Ok((x, Vec::new()));
    }
    if n > CRAMER_MAX || !general {
        // Identity, permutation and triangular: elimination divides only by diagonal entries,
        // which are the determinant's factors.
        return eliminate(g, p, r);
    }
    let det_p = det(g, p);
    if g.is_zero(det_p) {
        return Err(eliminate(g, p, r).err().unwrap_or(0));
    }
    let x = (0..n)
        .map(|j| {
            let pj: Vec<Vec<NodeId>> = p
                .iter()
                .zip(r)
                .map(|(row, &ri)| {
                    row.iter().enumerate().map(|(k, &x)| if k == j { ri } else { x }).collect()
                })
                .collect();
            let dj = det(g, &pj);
            g.div(dj, det_p)
        })
        .collect();
    Ok((x, vec![det_p]))
}

/// `det m` by cofactor expansion along the rows in order, memoized over the set of columns left.
pub fn det(g: &mut Graph, m: &[Vec<NodeId>]) -> NodeId {
    fn minor(
        g: &mut Graph,
        m: &[Vec<NodeId>],
        row: usize,
        cols: u32,
        memo: &mut std::collections::HashMap<u32, NodeId>,
    ) -> NodeId {
        if row == m.len() {
            return g.one();
        }
        if let Some(&d) = memo.get(&cols) {
            return d;
        }
        let mut terms = Vec::new();
        let mut sign = 1.0;
        for j in 0..m.len() {
            if cols & (1 << j) == 0 {
                continue;
            }
            if !g.is_zero(m[row][j]) {
                let sub = minor(g, m, row + 1, cols & !(1 << j), memo);
                let t = g.mul(m[row][j], sub);
                terms.push(g.scale(sign, t));
            }
            sign = -sign;
        }
        let d = g.sum(&terms);
        memo.insert(cols, d);
        d
    }
    let n = m.len();
    assert!(n < 32, "det: {n} × {n} is beyond cofactor expansion");
    minor(g, m, 0, ((1u64 << n) - 1) as u32, &mut std::collections::HashMap::new())
}

/// A column that no perfect matching of rows to columns over the nonzeros of `p` can cover:
/// `p` is singular by structure (augmenting paths; `None` if a perfect matching exists).
fn unmatched_column(g: &Graph, p: &[Vec<NodeId>]) -> Option<usize> {
    let n = p.len();
    let mut row_of_col: Vec<Option<usize>> = vec![None; n];
    fn augment(
        g: &Graph,
        p: &[Vec<NodeId>],
        col: usize,
        seen: &mut [bool],
        row_of_col: &mut [Option<usize>],
        col_of_row: &mut [Option<usize>],
    ) -> bool {
        for i in 0..p.len() {
            if seen[i] || g.is_zero(p[i][col]) {
                continue;
            }
            seen[i] = true;
            let free = match col_of_row[i] {
                None => true,
                Some(c) => augment(g, p, c, seen, row_of_col, col_of_row),
            };
            if free {
                col_of_row[i] = Some(col);
                row_of_col[col] = Some(i);
                return true;
            }
        }
        false
    }
    let mut col_of_row: Vec<Option<usize>> = vec![None; n];
    for col in 0..n {
        let mut seen = vec![false; n];
        if !augment(g, p, col, &mut seen, &mut row_of_col, &mut col_of_row) {
            return Some(col);
        }
    }
    None
}

/// Elimination with structural pivots.
fn eliminate(
    g: &mut Graph,
    p: &[Vec<NodeId>],
    r: &[NodeId],
) -> Result<(Vec<NodeId>, Vec<NodeId>), usize> {
    let n = r.len();
    let mut rows: Vec<(Vec<NodeId>, NodeId)> = p.iter().cloned().zip(r.iter().copied()).collect();
    let mut pivot_row = vec![0usize; n];
    let mut used = vec![false; n];
    for col in 0..n {
        // A structurally nonzero pivot; a constant one if there is one (no division by an
        // expression that might vanish).
        let candidates: Vec<usize> =
            (0..n).filter(|&i| !used[i] && !g.is_zero(rows[i].0[col])).collect();
        let Some(&i) = candidates
            .iter()
            .find(|&&i| g.as_const(rows[i].0[col]).is_some())
            .or(candidates.first())
        else {
            return Err(col);
        };
        used[i] = true;
        pivot_row[col] = i;
        let (prow, prhs) = rows[i].clone();
        for other in 0..n {
            if other == i || g.is_zero(rows[other].0[col]) {
                continue;
            }
            let f = g.div(rows[other].0[col], prow[col]);
            for k in 0..n {
                let t = g.mul(f, prow[k]);
                rows[other].0[k] = g.sub(rows[other].0[k], t);
            }
            let t = g.mul(f, prhs);
            rows[other].1 = g.sub(rows[other].1, t);
        }
    }
    let pivots: Vec<NodeId> = (0..n).map(|col| rows[pivot_row[col]].0[col]).collect();
    let x = (0..n).map(|col| g.div(rows[pivot_row[col]].1, pivots[col])).collect();
    Ok((x, pivots))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::{Env, Func, Var};

    /// A rotation (general structure) and its numeric inverse.
    #[test]
    fn rotation_is_solved_exactly() {
        let mut g = Graph::new();
        let th = g.var(Var::Q(0));
        let (c, s) = (g.call(Func::Cos, th), g.call(Func::Sin, th));
        let ms = g.neg(s);
        let p = vec![vec![c, ms], vec![s, c]];
        assert_eq!(Structure::of(&g, &p), Structure::General);
        let r = vec![g.var(Var::U(0)), g.var(Var::U(1))];
        let (x, _) = solve(&mut g, &p, &r).unwrap();
        let env = Env { t: 0.0, q: &[0.7], u: &[1.0, 2.0], p: &[], r: &[] };
        let v = g.eval_many(&x, &env);
        let (c, s) = (0.7f64.cos(), 0.7f64.sin());
        // P⁻¹ = P' for a rotation.
        assert!(
            (v[0] - (c * 1.0 + s * 2.0)).abs() < 1e-15
                && (v[1] - (-s * 1.0 + c * 2.0)).abs() < 1e-15,
            "{v:?}"
        );
        // At θ = π/2, where elimination would divide by cos θ = 0, the solution is still exact.
        let env = Env { t: 0.0, q: &[std::f64::consts::FRAC_PI_2], u: &[1.0, 2.0], p: &[], r: &[] };
        let v = g.eval_many(&x, &env);
        assert!((v[0] - 2.0).abs() < 1e-15 && (v[1] + 1.0).abs() < 1e-15, "{v:?}");
    }

    /// A dense 4 × 4 with parameters, against a numeric solve.
    #[test]
    fn cramer_matches_a_numeric_solve() {
        let mut g = Graph::new();
        let p: Vec<Vec<NodeId>> =
            (0..4).map(|i| (0..4).map(|j| g.var(Var::Param(4 * i + j))).collect()).collect();
        let r: Vec<NodeId> = (0..4).map(|i| g.var(Var::U(i))).collect();
        let (x, dens) = solve(&mut g, &p, &r).unwrap();
        assert_eq!(dens.len(), 1);
        let pv: Vec<f64> = (0..16)
            .map(|k| ((k * 7 + 3) % 11) as f64 - 5.0 + if k % 5 == 0 { 9.0 } else { 0.0 })
            .collect();
        let uv = [1.0, -2.0, 0.5, 3.0];
        let env = Env { t: 0.0, q: &[], u: &uv, p: &pv, r: &[] };
        let xs = g.eval_many(&x, &env);
        let m = mechgen_runtime::nalgebra::Matrix4::from_fn(|i, j| pv[4 * i + j]);
        let xn = m.lu().solve(&mechgen_runtime::nalgebra::Vector4::from_column_slice(&uv)).unwrap();
        for i in 0..4 {
            assert!(
                (xs[i] - xn[i]).abs() < 1e-12 * (1.0 + xn.amax()),
                "{i}: {} vs {}",
                xs[i],
                xn[i]
            );
        }
    }

    /// Two rotations in a 12 × 12 block-diagonal (interleaved) matrix: solved per block, exact
    /// where elimination would divide by cos θ = 0.
    #[test]
    fn interleaved_blocks_are_solved_separately() {
        let mut g = Graph::new();
        let n = 12;
        let zero = g.zero();
        let one = g.one();
        let mut p = vec![vec![zero; n]; n];
        for i in 0..n {
            p[i][i] = one;
        }
        for (b, (i, j)) in [(0usize, 7usize), (3, 10)].into_iter().enumerate() {
            let th = g.var(Var::Q(b));
            let (c, s) = (g.call(Func::Cos, th), g.call(Func::Sin, th));
            let ms = g.neg(s);
            (p[i][i], p[i][j], p[j][i], p[j][j]) = (c, ms, s, c);
        }
        let r: Vec<NodeId> = (0..n).map(|i| g.var(Var::U(i))).collect();
        let (x, dens) = solve(&mut g, &p, &r).unwrap();
        assert_eq!(
            dens.len(),
            2 + 8,
            "two 2 × 2 determinants and eight 1 × 1 pivots: {}",
            dens.len()
        );
        let u: Vec<f64> = (0..n).map(|i| i as f64 + 1.0).collect();
        let env = Env { t: 0.0, q: &[std::f64::consts::FRAC_PI_2, 0.3], u: &u, p: &[], r: &[] };
        let v = g.eval_many(&x, &env);
        // θ0 = π/2: x0 = u7, x7 = −u0.
        assert!((v[0] - u[7]).abs() < 1e-14 && (v[7] + u[0]).abs() < 1e-14, "{v:?}");
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        assert!(
            (v[3] - (c * u[3] + s * u[10])).abs() < 1e-14
                && (v[10] - (-s * u[3] + c * u[10])).abs() < 1e-14
        );
        assert_eq!(v[5], u[5]);
    }

    #[test]
    fn structures_and_singularity() {
        let mut g = Graph::new();
        let (one, zero, two) = (g.one(), g.zero(), g.constant(2.0));
        let q = g.var(Var::Q(0));
        assert_eq!(Structure::of(&g, &[vec![one, zero], vec![zero, one]]), Structure::Identity);
        assert_eq!(Structure::of(&g, &[vec![zero, two], vec![one, zero]]), Structure::Permutation);
        assert_eq!(Structure::of(&g, &[vec![one, zero], vec![q, one]]), Structure::Triangular);
        let r = vec![g.var(Var::U(0)), g.var(Var::U(1))];
        assert_eq!(solve(&mut g, &[vec![one, q], vec![zero, zero]], &r).err(), Some(1));
    }
}
