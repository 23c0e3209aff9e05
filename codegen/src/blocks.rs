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
///
/// Each row's own pattern is kept too: the columns of the components of `M` its nonzeros lie
/// in (`row_columns[row_starts[k]..row_starts[k + 1]]` for the block's `k`-th row, ascending).
/// It is the pattern of that row of `B' = L⁻¹A'` (`L` fills within a component of `M`, never
/// across), so that `G_ik` is a sum over the columns rows `i` and `k` share, and zero when they
/// share none. `bandwidth` is the largest distance, in the block's row order, between two rows
/// that share a column: `G` of the block is banded with it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RowBlock {
    pub rows: Vec<usize>,
    pub columns: Vec<usize>,
    pub row_starts: Vec<usize>,
    pub row_columns: Vec<usize>,
    pub bandwidth: usize,
}

impl RowBlock {
    fn new(first_row: usize) -> RowBlock {
        RowBlock {
            rows: vec![first_row],
            columns: Vec::new(),
            row_starts: Vec::new(),
            row_columns: Vec::new(),
            bandwidth: 0,
        }
    }

    /// The pattern of the block's `k`-th row.
    pub fn row_pattern(&self, k: usize) -> &[usize] {
        &self.row_columns[self.row_starts[k]..self.row_starts[k + 1]]
    }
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
    // The components of `M` alone, each as its ascending columns.
    let mut mass_members: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mass_root: Vec<usize> = (0..n).map(|j| comps.find(j)).collect();
    for (j, &r) in mass_root.iter().enumerate() {
        mass_members[r].push(j);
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
            blocks.push(RowBlock::new(i));
            continue;
        };
        let root = comps.find(first);
        match block_of_root[root] {
            Some(b) => blocks[b].rows.push(i),
            None => {
                block_of_root[root] = Some(blocks.len());
                blocks.push(RowBlock::new(i));
            }
        }
    }
    for j in 0..n {
        if let Some(b) = block_of_root[comps.find(j)] {
            blocks[b].columns.push(j);
        }
    }
    // Row patterns (the union of the components of `M` a row touches) and bandwidths: linear
    // in the nonzeros, with a mark per component root and the first and last row per column.
    let mut seen: Vec<usize> = vec![usize::MAX; n];
    let mut first_row: Vec<usize> = vec![usize::MAX; n];
    for block in &mut blocks {
        block.row_starts.push(0);
        for (k, &i) in block.rows.iter().enumerate() {
            let start = block.row_columns.len();
            for &j in &nonzero[i] {
                let r = mass_root[j];
                if seen[r] != i {
                    seen[r] = i;
                    block.row_columns.extend_from_slice(&mass_members[r]);
                }
            }
            block.row_columns[start..].sort_unstable();
            block.row_starts.push(block.row_columns.len());
            for &j in &block.row_columns[start..] {
                if first_row[j] == usize::MAX {
                    first_row[j] = k;
                }
                block.bandwidth = block.bandwidth.max(k - first_row[j]);
            }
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
            rows_and_columns(&blocks),
            vec![(vec![0, 3], vec![0, 1]), (vec![1], vec![2, 3]), (vec![2], vec![])]
        );
        // Row 0 uses column 0 only, row 3 both: a diagonal `M` adds nothing to a pattern.
        assert_eq!(blocks[0].row_pattern(0), &[0]);
        assert_eq!(blocks[0].row_pattern(1), &[0, 1]);
        assert_eq!(blocks[0].bandwidth, 1);
        assert_eq!(blocks[1].row_pattern(0), &[2, 3]);
        assert_eq!(blocks[1].bandwidth, 0);
        assert_eq!(blocks[2].row_pattern(0), &[] as &[usize]);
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
        assert_eq!(rows_and_columns(&blocks), vec![(vec![0], vec![0]), (vec![1, 2], vec![1, 2])]);
        // Each row of the coupled pair has the whole component of `M` in its pattern.
        assert_eq!(blocks[1].row_pattern(0), &[1, 2]);
        assert_eq!(blocks[1].row_pattern(1), &[1, 2]);
        assert_eq!(blocks[1].bandwidth, 1);
    }

    /// A chain of rows, each sharing a column with the next: one block, bandwidth 1, whatever
    /// its length; with every third row skipping ahead to share with the row three on, 3.
    #[test]
    fn chain_bandwidth() {
        let mut g = Graph::new();
        let (z, one) = (g.zero(), g.one());
        let n = 10;
        let mass: Vec<Vec<NodeId>> =
            (0..n).map(|i| (0..n).map(|j| if i == j { one } else { z }).collect()).collect();
        let chain: Vec<Vec<NodeId>> = (0..n - 1)
            .map(|i| (0..n).map(|j| if j == i || j == i + 1 { one } else { z }).collect())
            .collect();
        let blocks = row_blocks(&g, &mass, &chain);
        assert_eq!(blocks.len(), 1);
        assert_eq!(blocks[0].bandwidth, 1);
        assert_eq!(blocks[0].row_pattern(4), &[4, 5]);
        // Rows 0 and 3 both use column 0.
        let mut skip = chain.clone();
        skip[3][0] = one;
        assert_eq!(row_blocks(&g, &mass, &skip)[0].bandwidth, 3);
    }

    fn rows_and_columns(blocks: &[RowBlock]) -> Vec<(Vec<usize>, Vec<usize>)> {
        blocks.iter().map(|b| (b.rows.clone(), b.columns.clone())).collect()
    }
}
