//! A hash-consed expression graph (DAG) over `t`, `q`, `u` and parameters.
//!
//! Every node is stored once: building the same expression twice returns the same [`NodeId`], so
//! common subexpressions are shared by construction and emission only has to bind each node once.
//! Constructors simplify as they build (constant folding, neutral elements, flattening of sums and
//! products, combining like terms and powers, canonical operand order), so that derivatives stay
//! small and structural zeros are exact zeros known at build time.

use std::collections::HashMap;

/// The largest `|k|` of a power `x^k` in the graph: 2^20. Larger powers over- or underflow `f64`
/// for every base but ±1 and 0, and the bound keeps `k − 1` (a derivative) and sums of exponents
/// (merged products) in range of `i32`.
pub const MAX_POWI_EXPONENT: i32 = 1 << 20;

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

/// Index of a node in its [`Graph`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

/// An input of the generated functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Var {
    Time,
    Q(usize),
    U(usize),
    Param(usize),
    /// Component `j` of the physical reaction whose condition is being written (the runtime
    /// solves `H x = A'λ` for these).
    Reaction(usize),
    /// Entry `k` of the matrices inverted at run time ([`Graph::inverse`]): entry `(i, j)` of
    /// block `b` is `Aux(offset_b + i·n_b + j)`.
    Aux(usize),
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

/// Unary functions of the model language.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Ln,
    Sqrt,
    Abs,
    /// `sign(x)`: the derivative of `abs`; not in the model language.
    Signum,
}

impl Func {
    pub fn from_name(name: &str) -> Option<Func> {
        Some(match name {
            "sin" => Func::Sin,
            "cos" => Func::Cos,
            "tan" => Func::Tan,
            "asin" => Func::Asin,
            "acos" => Func::Acos,
            "atan" => Func::Atan,
            "sinh" => Func::Sinh,
            "cosh" => Func::Cosh,
            "tanh" => Func::Tanh,
            "exp" => Func::Exp,
            "ln" => Func::Ln,
            "sqrt" => Func::Sqrt,
            "abs" => Func::Abs,
            _ => return None,
        })
    }

    /// The name of the `f64` method that evaluates it.
    pub fn method(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Asin => "asin",
            Func::Acos => "acos",
            Func::Atan => "atan",
            Func::Sinh => "sinh",
            Func::Cosh => "cosh",
            Func::Tanh => "tanh",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sqrt => "sqrt",
            Func::Abs => "abs",
            Func::Signum => "signum",
        }
    }

    pub fn apply(self, x: f64) -> f64 {
        match self {
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Asin => x.asin(),
            Func::Acos => x.acos(),
            Func::Atan => x.atan(),
            Func::Sinh => x.sinh(),
            Func::Cosh => x.cosh(),
            Func::Tanh => x.tanh(),
            Func::Exp => x.exp(),
            Func::Ln => x.ln(),
            Func::Sqrt => x.sqrt(),
            Func::Abs => x.abs(),
            // `f64::signum(0.0)` is 1; the derivative of |x| at 0 is taken as 0.
            Func::Signum => {
                if x == 0.0 {
                    0.0
                } else {
                    x.signum()
                }
            }
        }
    }
}

/// Binary functions of the model language.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func2 {
    Atan2,
    Powf,
    Min,
    Max,
}

impl Func2 {
    pub fn method(self) -> &'static str {
        match self {
            Func2::Atan2 => "atan2",
            Func2::Powf => "powf",
            Func2::Min => "min",
            Func2::Max => "max",
        }
    }

    pub fn apply(self, x: f64, y: f64) -> f64 {
        match self {
            Func2::Atan2 => x.atan2(y),
            Func2::Powf => x.powf(y),
            Func2::Min => x.min(y),
            Func2::Max => x.max(y),
        }
    }
}

/// A node. Sums and products are n-ary with operands in canonical (sorted) order.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A constant, stored by its bits (never `-0.0`, never NaN).
    Const(u64),
    Var(Var),
    /// `Σ cᵢ·xᵢ + c₀`: terms `(coefficient bits, operand)` sorted by operand, and a constant.
    Add(Box<[(u64, NodeId)]>, u64),
    /// `c · Π xᵢ`: factors sorted, none of them a constant, a product or a power of the same base.
    Mul(u64, Box<[NodeId]>),
    /// `x^k`, integer `k ∉ {0, 1}`.
    Pow(NodeId, i32),
    Call(Func, NodeId),
    Call2(Func2, NodeId, NodeId),
}

fn bits(x: f64) -> u64 {
    // One zero, so that `0.0` and `-0.0` hash alike.
    if x == 0.0 {
        0
    } else {
        x.to_bits()
    }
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

    fn intern(&mut self, node: Node) -> NodeId {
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

    // ---- sums ---------------------------------------------------------------------------

    pub fn add(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.sum(&[a, b])
    }

    pub fn sub(&mut self, a: NodeId, b: NodeId) -> NodeId {
        let nb = self.neg(b);
        self.sum(&[a, nb])
    }

    pub fn neg(&mut self, a: NodeId) -> NodeId {
        self.scale(-1.0, a)
    }

    /// `c · a`.
    pub fn scale(&mut self, c: f64, a: NodeId) -> NodeId {
        let k = self.constant(c);
        self.mul(k, a)
    }

    /// The sum of `terms`, flattened, like terms combined, in canonical order.
    pub fn sum(&mut self, terms: &[NodeId]) -> NodeId {
        let mut acc: Vec<(NodeId, f64)> = Vec::new();
        let mut constant = 0.0;
        for &t in terms {
            self.collect_sum(t, 1.0, &mut acc, &mut constant);
        }
        self.make_sum(acc, constant)
    }

    /// Adds `scale · t` to the terms of a sum under construction.
    fn collect_sum(&self, t: NodeId, scale: f64, acc: &mut Vec<(NodeId, f64)>, constant: &mut f64) {
        match self.node(t) {
            Node::Const(b) => *constant += scale * f64::from_bits(*b),
            Node::Add(terms, c0) => {
                *constant += scale * f64::from_bits(*c0);
                for &(c, x) in terms.iter() {
                    acc.push((x, scale * f64::from_bits(c)));
                }
            }
            Node::Mul(c, factors) if f64::from_bits(*c) != 1.0 => {
                // `c·rest` contributes to the term `rest` (interned by `intern_mul`).
                let rest = if factors.len() == 1 {
                    factors[0]
                } else {
                    self.ids[&Node::Mul(bits(1.0), factors.clone())]
                };
                acc.push((rest, scale * f64::from_bits(*c)));
            }
            _ => acc.push((t, scale)),
        }
    }

    fn make_sum(&mut self, mut acc: Vec<(NodeId, f64)>, constant: f64) -> NodeId {
        acc.sort_by_key(|&(x, _)| x);
        let mut terms: Vec<(u64, NodeId)> = Vec::with_capacity(acc.len());
        let mut i = 0;
        while i < acc.len() {
            let x = acc[i].0;
            let mut c = 0.0;
            while i < acc.len() && acc[i].0 == x {
                c += acc[i].1;
                i += 1;
            }
            if c != 0.0 {
                terms.push((bits(c), x));
            }
        }
        match terms.len() {
            0 => self.constant(constant),
            1 if constant == 0.0 => {
                let (c, x) = terms[0];
                let k = self.constant(f64::from_bits(c));
                self.mul(k, x)
            }
            _ => self.intern(Node::Add(terms.into_boxed_slice(), bits(constant))),
        }
    }

    // ---- products -----------------------------------------------------------------------

    pub fn mul(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.product(&[a, b])
    }

    pub fn div(&mut self, a: NodeId, b: NodeId) -> NodeId {
        let inv = self.powi(b, -1);
        self.mul(a, inv)
    }

    /// The product of `factors`, flattened, powers of a common base combined, in canonical order.
    pub fn product(&mut self, factors: &[NodeId]) -> NodeId {
        let mut coef = 1.0;
        let mut acc: Vec<(NodeId, i32)> = Vec::new();
        for &f in factors {
            match self.node(f) {
                Node::Const(b) => coef *= f64::from_bits(*b),
                Node::Mul(c, fs) => {
                    coef *= f64::from_bits(*c);
                    for &x in fs.iter() {
                        self.push_factor(x, &mut acc);
                    }
                }
                _ => self.push_factor(f, &mut acc),
            }
        }
        if coef == 0.0 {
            return self.zero();
        }
        acc.sort_by_key(|&(x, _)| x);
        let mut merged: Vec<NodeId> = Vec::with_capacity(acc.len());
        let mut i = 0;
        while i < acc.len() {
            let x = acc[i].0;
            let (start, mut k) = (i, 0i64);
            while i < acc.len() && acc[i].0 == x {
                k += i64::from(acc[i].1);
                i += 1;
            }
            if k.abs() > i64::from(MAX_POWI_EXPONENT) {
                // Merged, the exponent would leave the range every power keeps: the factors stay.
                for &(_, e) in &acc[start..i] {
                    let p = self.powi(x, e);
                    merged.push(p);
                }
                continue;
            }
            let k = k as i32;
            if k != 0 {
                let p = self.powi(x, k);
                match self.node(p) {
                    Node::Const(b) => coef *= f64::from_bits(*b),
                    _ => merged.push(p),
                }
            }
        }
        // `powi` may have produced factors that no longer sort in place (e.g. `sqrt(x)^2 = x`).
        merged.sort();
        match merged.len() {
            0 => self.constant(coef),
            1 if coef == 1.0 => merged[0],
            1 => {
                // A scaled sum is distributed, so that sums stay flat: `2·(x + y) = 2x + 2y`.
                if let Node::Add(..) = self.node(merged[0]) {
                    let mut acc = Vec::new();
                    let mut c0 = 0.0;
                    self.collect_sum(merged[0], coef, &mut acc, &mut c0);
                    return self.make_sum(acc, c0);
                }
                self.intern_mul(coef, merged)
            }
            _ => self.intern_mul(coef, merged),
        }
    }

    fn intern_mul(&mut self, coef: f64, factors: Vec<NodeId>) -> NodeId {
        let factors = factors.into_boxed_slice();
        if coef != 1.0 && factors.len() > 1 {
            // The unscaled product is interned too, so that sums can find the term `rest`.
            self.intern(Node::Mul(bits(1.0), factors.clone()));
        }
        self.intern(Node::Mul(bits(coef), factors))
    }

    /// Splits a factor into base and integer exponent.
    fn push_factor(&self, f: NodeId, acc: &mut Vec<(NodeId, i32)>) {
        match self.node(f) {
            Node::Pow(x, k) => acc.push((*x, *k)),
            _ => acc.push((f, 1)),
        }
    }

    // ---- powers and functions -------------------------------------------------------------

    /// `x^k` for an integer `k`, `|k| ≤` [`MAX_POWI_EXPONENT`] (the parser refuses larger
    /// literals; a power of a power whose exponents would multiply beyond it stays nested).
    pub fn powi(&mut self, x: NodeId, k: i32) -> NodeId {
        debug_assert!(k.abs() <= MAX_POWI_EXPONENT, "powi exponent {k} out of range");
        if k == 0 {
            return self.one();
        }
        if k == 1 {
            return x;
        }
        match self.node(x).clone() {
            Node::Const(b) => self.constant(f64::from_bits(b).powi(k)),
            Node::Pow(y, j) => match j.checked_mul(k).filter(|jk| jk.abs() <= MAX_POWI_EXPONENT) {
                Some(jk) => self.powi(y, jk),
                None => self.intern(Node::Pow(x, k)),
            },
            // sqrt(y)^(2j) = y^j wherever sqrt(y) is real.
            Node::Call(Func::Sqrt, y) if k % 2 == 0 => self.powi(y, k / 2),
            Node::Mul(c, fs) => {
                // (c·Πxᵢ)^k = c^k·Πxᵢ^k keeps products flat.
                let mut factors = vec![self.constant(f64::from_bits(c).powi(k))];
                for &f in fs.iter() {
                    factors.push(self.powi(f, k));
                }
                self.product(&factors)
            }
            _ => self.intern(Node::Pow(x, k)),
        }
    }

    pub fn call(&mut self, f: Func, x: NodeId) -> NodeId {
        // Folded even when not finite, so that lowering can report `ln(0.0)` where it is written.
        if let Some(c) = self.as_const(x) {
            return self.constant(f.apply(c));
        }
        match (f, self.node(x).clone()) {
            // sqrt(y²) = |y|
            (Func::Sqrt, Node::Pow(y, 2)) => self.call(Func::Abs, y),
            (Func::Abs, Node::Call(Func::Abs, _)) => x,
            (Func::Abs, Node::Call(Func::Sqrt, _)) => x,
            (Func::Abs, Node::Call(Func::Exp, _)) => x,
            _ => self.intern(Node::Call(f, x)),
        }
    }

    pub fn call2(&mut self, f: Func2, x: NodeId, y: NodeId) -> NodeId {
        if let (Some(a), Some(b)) = (self.as_const(x), self.as_const(y)) {
            return self.constant(f.apply(a, b));
        }
        if f == Func2::Powf {
            if let Some(e) = self.as_const(y) {
                if e.fract() == 0.0 && e.abs() < 1e6 {
                    return self.powi(x, e as i32);
                }
                if e == 0.5 {
                    return self.call(Func::Sqrt, x);
                }
            }
        }
        if matches!(f, Func2::Min | Func2::Max) && x == y {
            return x;
        }
        self.intern(Node::Call2(f, x, y))
    }

    // ---- substitution ---------------------------------------------------------------------

    /// `e` with variables replaced by `map` (rebuilt through the simplifying constructors).
    pub fn substitute(&mut self, e: NodeId, map: &HashMap<Var, NodeId>) -> NodeId {
        let mut memo = HashMap::new();
        self.substitute_rec(e, map, &mut memo)
    }

    fn substitute_rec(
        &mut self,
        e: NodeId,
        map: &HashMap<Var, NodeId>,
        memo: &mut HashMap<NodeId, NodeId>,
    ) -> NodeId {
        if let Some(&r) = memo.get(&e) {
            return r;
        }
        let r = match self.node(e).clone() {
            Node::Const(_) => e,
            Node::Var(v) => map.get(&v).copied().unwrap_or(e),
            Node::Add(terms, c0) => {
                let mut parts = vec![self.constant(f64::from_bits(c0))];
                for &(c, x) in terms.iter() {
                    let x = self.substitute_rec(x, map, memo);
                    parts.push(self.scale(f64::from_bits(c), x));
                }
                self.sum(&parts)
            }
            Node::Mul(c, fs) => {
                let mut parts = vec![self.constant(f64::from_bits(c))];
                for &x in fs.iter() {
                    parts.push(self.substitute_rec(x, map, memo));
                }
                self.product(&parts)
            }
            Node::Pow(x, k) => {
                let x = self.substitute_rec(x, map, memo);
                self.powi(x, k)
            }
            Node::Call(f, x) => {
                let x = self.substitute_rec(x, map, memo);
                self.call(f, x)
            }
            Node::Call2(f, x, y) => {
                let x = self.substitute_rec(x, map, memo);
                let y = self.substitute_rec(y, map, memo);
                self.call2(f, x, y)
            }
        };
        memo.insert(e, r);
        r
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

/// The kinds of input an expression depends on, and the range of the coordinates and of the
/// quasi-velocities among them.
///
/// Why the ranges: differentiation asks `∂e/∂q_i` for every `i`, and in a model of many
/// bodies most constraints and forces involve a few neighbouring coordinates. A derivative
/// with respect to a variable outside `e`'s range is 0 without a visit of `e`
/// ([`Graph::diff`]), so that the Jacobians of `m` rows over `n` coordinates cost the entries
/// that can be nonzero, not `m · n` traversals.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Depends {
    pub t: bool,
    pub q: bool,
    pub u: bool,
    pub p: bool,
    /// Reaction components.
    pub r: bool,
    /// The smallest and largest `i` of the `Var::Q(i)` it depends on (`(u32::MAX, 0)`: none).
    q_range: (u32, u32),
    /// The same of the `Var::U(j)`.
    u_range: (u32, u32),
}

impl Default for Depends {
    fn default() -> Depends {
        Depends {
            t: false,
            q: false,
            u: false,
            p: false,
            r: false,
            q_range: (u32::MAX, 0),
            u_range: (u32::MAX, 0),
        }
    }
}

impl Depends {
    fn of(v: Var) -> Depends {
        let mut d = Depends::default();
        // Indices beyond u32 (never, at MAX_DIMENSION) would only widen the range.
        let at = |i: usize| u32::try_from(i).unwrap_or(u32::MAX);
        match v {
            Var::Time => d.t = true,
            Var::Q(i) => (d.q, d.q_range) = (true, (at(i), at(i))),
            Var::U(j) => (d.u, d.u_range) = (true, (at(j), at(j))),
            Var::Param(_) => d.p = true,
            Var::Reaction(_) => d.r = true,
            // Registered with its matrix's dependencies (see `intern`).
            Var::Aux(_) => unreachable!("Var::Aux depends on what its matrix depends on"),
        }
        d
    }

    fn union(self, o: Depends) -> Depends {
        let span = |a: (u32, u32), b: (u32, u32)| (a.0.min(b.0), a.1.max(b.1));
        Depends {
            t: self.t || o.t,
            q: self.q || o.q,
            u: self.u || o.u,
            p: self.p || o.p,
            r: self.r || o.r,
            q_range: span(self.q_range, o.q_range),
            u_range: span(self.u_range, o.u_range),
        }
    }

    /// Whether an expression with these dependencies may depend on `v`: `false` means
    /// `∂/∂v` is 0. (`Var::Aux` is never ruled out.)
    pub fn may_depend_on(self, v: Var) -> bool {
        let within = |(lo, hi): (u32, u32), i: usize| (lo as usize) <= i && i <= (hi as usize);
        match v {
            Var::Time => self.t,
            Var::Q(i) => self.q && within(self.q_range, i),
            Var::U(j) => self.u && within(self.u_range, j),
            Var::Param(_) => self.p,
            Var::Reaction(_) => self.r,
            Var::Aux(_) => true,
        }
    }

    /// Depends on parameters (or nothing) only: computable once per parameter set.
    pub fn params_only(self) -> bool {
        !self.t && !self.q && !self.u && !self.r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exponents never leave ±MAX_POWI_EXPONENT, so `k − 1` and sums of exponents stay in `i32`:
    /// a product whose merged exponent would exceed it keeps its factors, a power of a power that
    /// would stays nested, and both can be differentiated.
    #[test]
    fn powers_stay_within_the_exponent_bound() {
        let mut g = Graph::new();
        let x = g.var(Var::Q(0));
        let big = g.powi(x, MAX_POWI_EXPONENT);
        let p = g.mul(big, big);
        assert!(matches!(g.node(p), Node::Mul(_, fs) if fs.len() == 2), "{:?}", g.node(p));
        let nested = g.powi(big, 3);
        assert!(matches!(g.node(nested), Node::Pow(b, 3) if *b == big), "{:?}", g.node(nested));
        let small = g.powi(x, -MAX_POWI_EXPONENT);
        let one = g.mul(big, small);
        assert_eq!(one, g.one());
        for e in [p, nested, small] {
            let d = g.diff(e, Var::Q(0));
            assert!(!g.is_zero(d));
        }
    }

    #[test]
    fn like_terms_and_powers_combine() {
        let mut g = Graph::new();
        let x = g.var(Var::Q(0));
        let y = g.var(Var::Q(1));
        let xy = g.mul(x, y);
        let yx = g.mul(y, x);
        assert_eq!(xy, yx, "canonical order");
        let s = g.sum(&[xy, yx]);
        let two_xy = g.scale(2.0, xy);
        assert_eq!(s, two_xy);
        let d = g.sub(s, two_xy);
        assert!(g.is_zero(d));
        let xx = g.mul(x, x);
        assert_eq!(xx, g.powi(x, 2));
        let q = g.div(xx, x);
        assert_eq!(q, x);
        let r = g.call(Func::Sqrt, x);
        let r2 = g.mul(r, r);
        assert_eq!(r2, x);
    }

    #[test]
    fn scaled_sums_stay_flat() {
        let mut g = Graph::new();
        let x = g.var(Var::Q(0));
        let y = g.var(Var::U(0));
        let s = g.add(x, y);
        let s2 = g.scale(2.0, s);
        let back = g.sub(s2, x);
        let back = g.sub(back, x);
        let two_y = g.scale(2.0, y);
        assert_eq!(back, two_y);
        let c = g.constant(3.0);
        let five = g.constant(5.0);
        let e = g.sum(&[c, five, x]);
        match g.node(e) {
            Node::Add(terms, c0) => {
                assert_eq!(terms.len(), 1);
                assert_eq!(f64::from_bits(*c0), 8.0);
            }
            other => panic!("{other:?}"),
        }
    }
}
