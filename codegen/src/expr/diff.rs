//! Symbolic differentiation on the graph, memoized per `(node, variable)`.

use super::graph::Graph;
use super::node::{Func, Func2, Node, NodeId, Var, MAX_POWI_EXPONENT};

impl Graph {
    /// `∂e/∂v`, simplified as it is built. An `e` that cannot depend on `v` (by its
    /// dependencies: the kind of `v`, and for coordinates and velocities their index range)
    /// is not visited: its derivative is 0.
    pub fn diff(&mut self, e: NodeId, v: Var) -> NodeId {
        if !self.depends(e).may_depend_on(v) {
            return self.zero();
        }
        if let Some(&d) = self.diff_cache.get(&(e, v)) {
            return d;
        }
        let d = self.diff_uncached(e, v);
        self.diff_cache.insert((e, v), d);
        d
    }

    #[allow(clippy::needless_range_loop)] // ∂(M⁻¹) = −M⁻¹ (∂M) M⁻¹ reads best with indices
    fn diff_uncached(&mut self, e: NodeId, v: Var) -> NodeId {
        match self.node(e).clone() {
            Node::Const(_) => self.zero(),
            Node::Var(Var::Aux(k)) if v != Var::Aux(k) => {
                // ∂(M⁻¹)_ij = −Σ_ab (M⁻¹)_ia ∂M_ab (M⁻¹)_bj
                let (block, _, i, j) = self.inverse_of(k);
                let (offset, matrix) = (block.offset, block.matrix.clone());
                let n = matrix.len();
                let mut terms = Vec::new();
                for a in 0..n {
                    for b in 0..n {
                        let dm = self.diff(matrix[a][b], v);
                        if self.is_zero(dm) {
                            continue;
                        }
                        let (wia, wbj) = (
                            self.var(Var::Aux(offset + i * n + a)),
                            self.var(Var::Aux(offset + b * n + j)),
                        );
                        let t = self.product(&[wia, dm, wbj]);
                        terms.push(self.neg(t));
                    }
                }
                self.sum(&terms)
            }
            Node::Var(w) => self.constant(if w == v { 1.0 } else { 0.0 }),
            Node::Add(terms, _) => {
                let mut parts = Vec::with_capacity(terms.len());
                for &(c, x) in terms.iter() {
                    let dx = self.diff(x, v);
                    parts.push(self.scale(f64::from_bits(c), dx));
                }
                self.sum(&parts)
            }
            Node::Mul(c, factors) => {
                // Product rule: Σᵢ (Π_{j≠i} xⱼ)·∂xᵢ.
                let mut parts = Vec::with_capacity(factors.len());
                for i in 0..factors.len() {
                    let dx = self.diff(factors[i], v);
                    if self.is_zero(dx) {
                        continue;
                    }
                    let mut fs: Vec<NodeId> = Vec::with_capacity(factors.len() + 1);
                    fs.push(self.constant(f64::from_bits(c)));
                    fs.extend(factors.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, &x)| x));
                    fs.push(dx);
                    parts.push(self.product(&fs));
                }
                self.sum(&parts)
            }
            Node::Pow(x, k) => {
                let dx = self.diff(x, v);
                if self.is_zero(dx) {
                    return self.zero();
                }
                let kc = self.constant(k as f64);
                // k − 1 may be one beyond the exponent bound (k = −MAX): then x^k · x^−1, which
                // `mul` keeps as two factors.
                let xk1 = if (k - 1).abs() <= MAX_POWI_EXPONENT {
                    self.powi(x, k - 1)
                } else {
                    let (xk, inv) = (self.powi(x, k), self.powi(x, -1));
                    self.mul(xk, inv)
                };
                self.product(&[kc, xk1, dx])
            }
            Node::Call(f, x) => {
                let dx = self.diff(x, v);
                if self.is_zero(dx) {
                    return self.zero();
                }
                let outer = self.outer_derivative(f, x, e);
                self.mul(outer, dx)
            }
            Node::Call2(f, x, y) => {
                let dx = self.diff(x, v);
                let dy = self.diff(y, v);
                if self.is_zero(dx) && self.is_zero(dy) {
                    return self.zero();
                }
                match f {
                    Func2::Atan2 => {
                        // atan2(x, y): d = (y dx − x dy)/(x² + y²)
                        let x2 = self.powi(x, 2);
                        let y2 = self.powi(y, 2);
                        let r2 = self.add(x2, y2);
                        let ydx = self.mul(y, dx);
                        let xdy = self.mul(x, dy);
                        let num = self.sub(ydx, xdy);
                        self.div(num, r2)
                    }
                    Func2::Powf => {
                        // x^y: d = x^y (dy ln x + y dx / x)
                        let lnx = self.call(Func::Ln, x);
                        let a = self.mul(dy, lnx);
                        let ydx = self.mul(y, dx);
                        let b = self.div(ydx, x);
                        let s = self.add(a, b);
                        self.mul(e, s)
                    }
                    Func2::Min | Func2::Max => {
                        // Piecewise: the derivative of the branch taken, chosen at run time by
                        // `step = (sign(x − y) + 1)/2` (for max; mirrored for min).
                        let diff = self.sub(x, y);
                        let s = self.call(Func::Signum, diff);
                        let one = self.one();
                        let sp = self.add(s, one);
                        let wx = self.scale(0.5, sp);
                        let wx = if f == Func2::Max { wx } else { self.sub(one, wx) };
                        let wy = self.sub(one, wx);
                        let a = self.mul(wx, dx);
                        let b = self.mul(wy, dy);
                        self.add(a, b)
                    }
                }
            }
        }
    }

    /// `f'(x)`, where `fx` is the node `f(x)` itself (reused where the derivative contains it).
    fn outer_derivative(&mut self, f: Func, x: NodeId, fx: NodeId) -> NodeId {
        match f {
            Func::Sin => self.call(Func::Cos, x),
            Func::Cos => {
                let s = self.call(Func::Sin, x);
                self.neg(s)
            }
            Func::Tan => {
                // 1 + tan²
                let t2 = self.powi(fx, 2);
                let one = self.one();
                self.add(one, t2)
            }
            Func::Asin | Func::Acos => {
                // ±1/sqrt(1 − x²)
                let x2 = self.powi(x, 2);
                let one = self.one();
                let d = self.sub(one, x2);
                let r = self.call(Func::Sqrt, d);
                let inv = self.powi(r, -1);
                if f == Func::Asin {
                    inv
                } else {
                    self.neg(inv)
                }
            }
            Func::Atan => {
                let x2 = self.powi(x, 2);
                let one = self.one();
                let d = self.add(one, x2);
                self.powi(d, -1)
            }
            Func::Sinh => self.call(Func::Cosh, x),
            Func::Cosh => self.call(Func::Sinh, x),
            Func::Tanh => {
                let t2 = self.powi(fx, 2);
                let one = self.one();
                self.sub(one, t2)
            }
            Func::Exp => fx,
            Func::Ln => self.powi(x, -1),
            Func::Sqrt => {
                // 1/(2 sqrt x)
                let inv = self.powi(fx, -1);
                self.scale(0.5, inv)
            }
            Func::Abs => self.call(Func::Signum, x),
            Func::Signum => self.zero(),
        }
    }
}
