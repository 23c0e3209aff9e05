//! The blocks of a mode's constraint rows that the reaction solve can take one at a time
//! (docs/design/reactions.md#blocks).
//!
//! `G = A M⁻¹A'` couples rows `i` and `k` only through columns both use: `G_ik` is a sum over
//! `A_ij (M⁻¹)_jl A_kl`, and `(M⁻¹)_jl` is zero when `j` and `l` lie in different connected
//! components of `M`'s structural pattern (the inverse of a block-diagonal matrix is
//! block-diagonal with the same blocks, and a Cholesky factor has no fill across them). So the
//! rows fall into blocks, the connected components of the graph whose edges are "uses a
//! column of the same component of `M`", and `G` is block diagonal in them, structurally: for
//! every state, not only at the one the build checks. Formula (2.5) then holds block by block,
//! with the rank the sum of the blocks' ranks.
//!
//! Found once per mode from the symbolic zeros of `A` and `M`, with a union-find over the
//! columns: linear in the nonzeros, so that `n` independent pendulums give `n` blocks of one
//! row each.

use crate::expr::{Graph, NodeId};

/// One block: its rows (ascending, indices into the mode's rows) and the columns (velocities,
/// ascending) of the component of `M` they use. A row with no structurally nonzero entry is a
/// block of its own with no columns.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RowBlock {
    pub rows: Vec<usize>,
    pub columns: Vec<usize>,
}

/// A union-find over `n` items with path halving and union by size.
struct Components {
    parent: Vec<usize>,
    size: Vec<usize>,
}

impl Components {
    fn new(n: usize) -> Components {
        Components { parent: (0..n).collect(), size: vec![1; n] }
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    fn union(&mut self, a: usize, b: usize) {
        let (mut a, mut b) = (self.find(a), self.find(b));
        if a == b {
            return;
        }
        if self.size[a] < self.size[b] {
            std::mem::swap(&mut a, &mut b);
        }
        self.parent[b] = a;
        self.size[a] += self.size[b];
    }
}

/// The blocks of the rows `a` (each of `n = mass.len()` entries), ordered by their first row.
pub fn row_blocks(g: &Graph, mass: &[Vec<NodeId>], a: &[Vec<NodeId>]) -> Vec<RowBlock> {
    let n = mass.len();
    let mut comps = Components::new(n);
    for (j, row) in mass.iter().enumerate() {
        for (l, &x) in row.iter().enumerate().take(j) {
            if !g.is_zero(x) {
                comps.union(j, l);
            }
        }
    }
    let nonzero: Vec<Vec<usize>> =
        a.iter().map(|row| (0..n).filter(|&j| !g.is_zero(row[j])).collect()).collect();
    for cols in &nonzero {
        for w in cols.windows(2) {
            comps.union(w[0], w[1]);
        }
    }
    // Block per component root, in order of the first row that uses it.
    let mut block_of_root: Vec<Option<usize>> = vec![None; n];
    let mut blocks: Vec<RowBlock> = Vec::new();
    for (i, cols) in nonzero.iter().enumerate() {
        let Some(&first) = cols.first() else {
            blocks.push(RowBlock { rows: vec![i], columns: Vec::new() });
            continue;
        };
        let root = comps.find(first);
        match block_of_root[root] {
            Some(b) => blocks[b].rows.push(i),
            None => {
                block_of_root[root] = Some(blocks.len());
                blocks.push(RowBlock { rows: vec![i], columns: Vec::new() });
            }
        }
    }
    for j in 0..n {
        if let Some(b) = block_of_root[comps.find(j)] {
            blocks[b].columns.push(j);
        }
    }
    blocks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::Var;

    fn var(g: &mut Graph, i: usize) -> NodeId {
        g.var(Var::Q(i))
    }

    /// Rows on disjoint columns of a diagonal `M` are blocks of their own; a row sharing a
    /// column joins its block; a zero row stands alone with no columns.
    #[test]
    fn rows_split_by_shared_columns() {
        let mut g = Graph::new();
        let (z, one) = (g.zero(), g.one());
        let mass: Vec<Vec<NodeId>> =
            (0..4).map(|i| (0..4).map(|j| if i == j { one } else { z }).collect()).collect();
        let (x0, x1, x2, x3) = (var(&mut g, 0), var(&mut g, 1), var(&mut g, 2), var(&mut g, 3));
        let a = vec![vec![x0, z, z, z], vec![z, z, x2, x3], vec![z, z, z, z], vec![one, x1, z, z]];
        let blocks = row_blocks(&g, &mass, &a);
        assert_eq!(
            blocks,
            vec![
                RowBlock { rows: vec![0, 3], columns: vec![0, 1] },
                RowBlock { rows: vec![1], columns: vec![2, 3] },
                RowBlock { rows: vec![2], columns: vec![] },
            ]
        );
    }

    /// An off-diagonal entry of `M` couples the rows that use its two columns.
    #[test]
    fn mass_coupling_joins_blocks() {
        let mut g = Graph::new();
        let (z, one) = (g.zero(), g.one());
        let p = g.var(Var::Param(0));
        let mass = vec![vec![one, z, z], vec![z, one, p], vec![z, p, one]];
        let a = vec![vec![one, z, z], vec![z, one, z], vec![z, z, one]];
        let blocks = row_blocks(&g, &mass, &a);
        assert_eq!(
            blocks,
            vec![
                RowBlock { rows: vec![0], columns: vec![0] },
                RowBlock { rows: vec![1, 2], columns: vec![1, 2] },
            ]
        );
    }
}
