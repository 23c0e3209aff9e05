//! A hash-consed expression graph (DAG) over `t`, `q`, `u` and parameters: the store of its
//! nodes.
//!
//! Every node is stored once: building the same expression twice returns the same [`NodeId`], so
//! common subexpressions are shared by construction and emission only has to bind each node once.
//! Here are the store, its budget, the leaves and the structure of nodes; the constructors of
//! operations, which simplify as they build, are in `algebra`; derivatives in `diff`, evaluation
//! in `eval`.

use std::collections::HashMap;

use super::depends::Depends;
use super::node::{bits, Node, NodeId, Var};

pub use crate::limits::{MAX_DEPTH, MAX_NODES, MAX_OPERANDS};

/// Which budget a graph went beyond ([`Graph::over_budget`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OverBudget {
    Nodes,
    Operands,
    Depth,
}

impl OverBudget {
    pub fn describe(self) -> String {
        match self {
            OverBudget::Nodes => format!("more than {MAX_NODES} distinct subexpressions"),
            OverBudget::Operands => {
                format!("more than {MAX_OPERANDS} operands in all (terms, factors and arguments)")
            }
            OverBudget::Depth => format!("a chain of operations more than {MAX_DEPTH} deep"),
        }
    }
}

/// A matrix over `t, q, p` whose inverse is computed numerically at every call, not
/// symbolically (a coupled block too large for Cramer's rule).
#[derive(Clone, Debug)]
pub struct InverseBlock {
    /// The matrix, `n × n`, rows of nodes.
    pub matrix: Vec<Vec<NodeId>>,
    /// Index of its `(0, 0)` entry among the `Var::Aux`.
    pub offset: usize,
    /// What the matrix (hence its inverse) depends on.
    pub deps: Depends,
}

/// The expression graph: nodes, their unique ids, and caches.
#[derive(Default)]
pub struct Graph {
    nodes: Vec<Node>,
    /// What each node depends on, maintained as nodes are interned.
    deps: Vec<Depends>,
    ids: HashMap<Node, NodeId>,
    /// Memoized derivatives: `(node, variable) -> derivative`.
    pub(crate) diff_cache: HashMap<(NodeId, Var), NodeId>,
    /// Matrices inverted at run time, whose entries are the `Var::Aux`.
    inverses: Vec<InverseBlock>,
    /// Per node: the longest chain of operands below it (leaves 0).
    depth: Vec<u32>,
    /// Operands of all nodes ([`MAX_OPERANDS`]).
    operands: usize,
    /// Set when a node would have gone beyond [`MAX_NODES`] or [`MAX_DEPTH`]. From then on
    /// every new operation node is the constant 0, so that the work collapses instead of
    /// exhausting the machine; whoever built the graph reports the error.
    over_budget: Option<OverBudget>,
}

impl Graph {
    pub fn new() -> Graph {
        Graph::default()
    }

    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.0 as usize]
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Whether building this graph went beyond the generator's budget (and which): then some
    /// of its nodes are wrongly 0 and nothing derived from it may be used.
    pub fn over_budget(&self) -> Option<OverBudget> {
        self.over_budget
    }

    /// Operands of all nodes, the size of the code emitted for all of them ([`MAX_OPERANDS`]).
    pub fn operands(&self) -> usize {
        self.operands
    }

    /// The longest chain of operations in the graph ([`MAX_DEPTH`]).
    pub fn max_depth(&self) -> u32 {
        self.depth.iter().copied().max().unwrap_or(0)
    }

    /// The id of `node`, stored if it is new, with its dependencies, depth and operands, within
    /// the budget. `node` must be in canonical form: the constructors of `algebra` make it so,
    /// and only they store operations through here.
    pub(crate) fn intern(&mut self, node: Node) -> NodeId {
        if let Some(&id) = self.ids.get(&node) {
            return id;
        }
        let leaf = matches!(node, Node::Const(_) | Node::Var(_));
        if !leaf && self.over_budget.is_some() {
            return self.constant(0.0);
        }
        let id = NodeId(self.nodes.len() as u32);
        let (d, depth, operands) = match &node {
            Node::Const(_) => (Depends::default(), 0, 0),
            Node::Var(Var::Aux(k)) => (self.inverse_of(*k).0.deps, 0, 0),
            Node::Var(v) => (Depends::of(*v), 0, 0),
            _ => {
                let children = self.children_of(&node);
                let d = children
                    .iter()
                    .fold(Depends::default(), |d, c| d.union(self.deps[c.0 as usize]));
                (
                    d,
                    1 + children.iter().map(|c| self.depth[c.0 as usize]).max().unwrap_or(0),
                    children.len(),
                )
            }
        };
        if !leaf {
            let over = if depth > MAX_DEPTH {
                Some(OverBudget::Depth)
            } else if self.nodes.len() >= MAX_NODES {
                Some(OverBudget::Nodes)
            } else if self.operands + operands > MAX_OPERANDS {
                Some(OverBudget::Operands)
            } else {
                None
            };
            if over.is_some() {
                self.over_budget = over;
                return self.constant(0.0);
            }
        }
        self.depth.push(depth);
        self.operands += operands;
        self.deps.push(d);
        self.nodes.push(node.clone());
        self.ids.insert(node, id);
        id
    }

    /// The id of `node` if it is stored.
    pub(crate) fn find(&self, node: &Node) -> Option<NodeId> {
        self.ids.get(node).copied()
    }

    // ---- leaves -------------------------------------------------------------------------

    /// A constant. A NaN or infinite one (`1.0 / 0.0` folded) is kept as it is: lowering
    /// reports it, located, as an error.
    pub fn constant(&mut self, x: f64) -> NodeId {
        self.intern(Node::Const(bits(x)))
    }

    pub fn var(&mut self, v: Var) -> NodeId {
        self.intern(Node::Var(v))
    }

    pub fn zero(&mut self) -> NodeId {
        self.constant(0.0)
    }

    /// `M⁻¹` as variables computed at run time (`n × n` nodes `Var::Aux`), for a square `M`
    /// over `t, q, p`. Their derivatives follow `∂(M⁻¹) = −M⁻¹ (∂M) M⁻¹` ([`Graph::diff`]).
    pub fn inverse(&mut self, m: &[Vec<NodeId>]) -> Vec<Vec<NodeId>> {
        let n = m.len();
        let offset = self.inverses.iter().map(|b| b.matrix.len().pow(2)).sum();
        let deps =
            m.iter().flatten().fold(Depends::default(), |d, x| d.union(self.deps[x.0 as usize]));
        assert!(
            !deps.u && !deps.r,
            "a matrix inverted at run time may depend on t, q and parameters only"
        );
        self.inverses.push(InverseBlock { matrix: m.to_vec(), offset, deps });
        (0..n).map(|i| (0..n).map(|j| self.var(Var::Aux(offset + i * n + j))).collect()).collect()
    }

    /// The matrices inverted at run time, in `Var::Aux` order.
    pub fn inverses(&self) -> &[InverseBlock] {
        &self.inverses
    }

    /// Number of `Var::Aux`.
    pub fn aux_len(&self) -> usize {
        self.inverses.iter().map(|b| b.matrix.len().pow(2)).sum()
    }

    /// The block of `Var::Aux(k)`, its index, and the entry `(i, j)`.
    pub fn inverse_of(&self, k: usize) -> (&InverseBlock, usize, usize, usize) {
        let (b, block) = self
            .inverses
            .iter()
            .enumerate()
            .find(|(_, b)| k >= b.offset && k < b.offset + b.matrix.len().pow(2))
            .expect("Var::Aux of a registered inverse");
        let n = block.matrix.len();
        (block, b, (k - block.offset) / n, (k - block.offset) % n)
    }

    pub fn one(&mut self) -> NodeId {
        self.constant(1.0)
    }

    /// The value of a constant node.
    pub fn as_const(&self, id: NodeId) -> Option<f64> {
        match self.node(id) {
            Node::Const(b) => Some(f64::from_bits(*b)),
            _ => None,
        }
    }

    pub fn is_zero(&self, id: NodeId) -> bool {
        self.as_const(id) == Some(0.0)
    }

    // ---- structure ----------------------------------------------------------------------

    /// The operands of a node.
    pub fn children(&self, id: NodeId) -> Vec<NodeId> {
        self.children_of(self.node(id))
    }

    fn children_of(&self, node: &Node) -> Vec<NodeId> {
        match node {
            Node::Const(_) | Node::Var(_) => Vec::new(),
            Node::Add(terms, _) => terms.iter().map(|&(_, x)| x).collect(),
            Node::Mul(_, fs) => fs.to_vec(),
            Node::Pow(x, _) | Node::Call(_, x) => vec![*x],
            Node::Call2(_, x, y) => vec![*x, *y],
        }
    }

    /// Arithmetic operations (and calls) of the node itself, for reports.
    pub fn op_count(&self, id: NodeId) -> usize {
        match self.node(id) {
            Node::Const(_) | Node::Var(_) => 0,
            Node::Add(terms, c0) => {
                terms.len() - 1
                    + usize::from(*c0 != 0)
                    + terms.iter().filter(|(c, _)| f64::from_bits(*c).abs() != 1.0).count()
            }
            Node::Mul(c, fs) => fs.len() - 1 + usize::from(f64::from_bits(*c).abs() != 1.0),
            _ => 1,
        }
    }

    /// Every node reachable from `roots`, operands before the nodes that use them.
    pub fn topo_order(&self, roots: &[NodeId]) -> Vec<NodeId> {
        let mut seen = vec![false; self.nodes.len()];
        let mut order = Vec::new();
        let mut stack: Vec<(NodeId, bool)> = roots.iter().rev().map(|&r| (r, false)).collect();
        while let Some((id, expanded)) = stack.pop() {
            if expanded {
                order.push(id);
                continue;
            }
            if seen[id.0 as usize] {
                continue;
            }
            seen[id.0 as usize] = true;
            stack.push((id, true));
            for c in self.children(id).into_iter().rev() {
                if !seen[c.0 as usize] {
                    stack.push((c, false));
                }
            }
        }
        order
    }

    /// Which kinds of input a node depends on.
    pub fn depends(&self, id: NodeId) -> Depends {
        self.deps[id.0 as usize]
    }
}
