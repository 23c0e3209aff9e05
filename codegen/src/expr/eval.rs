//! Numeric evaluation of graph nodes: an independent check of emitted code, and the way the
//! generator evaluates constant expressions (parameter defaults) at build time.

use super::graph::Graph;
use super::node::{Node, NodeId, Var};

/// Values of the inputs.
pub struct Env<'a> {
    pub t: f64,
    pub q: &'a [f64],
    pub u: &'a [f64],
    pub p: &'a [f64],
    /// Reaction components `x` (for unilateral conditions).
    pub r: &'a [f64],
}

impl Env<'_> {
    /// No inputs: for constant expressions.
    pub const EMPTY: Env<'static> = Env { t: 0.0, q: &[], u: &[], p: &[], r: &[] };
}

impl Graph {
    /// The values of every `Var::Aux` at `env`: each registered matrix evaluated and inverted
    /// by the runtime's `invert_in_place` (NaN if singular), as generated code does it.
    pub fn eval_inverses(&self, env: &Env) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.aux_len());
        for block in self.inverses() {
            let n = block.matrix.len();
            let entries: Vec<NodeId> = block.matrix.iter().flatten().copied().collect();
            let mut a = self.eval_many(&entries, env);
            let mut swaps = vec![0; n];
            mechgen_runtime::linalg::invert_in_place(&mut a, n, &mut swaps);
            out.extend(a);
        }
        out
    }

    /// Evaluates `roots` at `env`; each node is computed once.
    pub fn eval_many(&self, roots: &[NodeId], env: &Env) -> Vec<f64> {
        let order = self.topo_order(roots);
        // Matrices inverted at run time, if any entry is needed.
        let aux = if order.iter().any(|&id| matches!(self.node(id), Node::Var(Var::Aux(_)))) {
            self.eval_inverses(env)
        } else {
            Vec::new()
        };
        let mut val: std::collections::HashMap<NodeId, f64> =
            std::collections::HashMap::with_capacity(order.len());
        for id in order {
            let v = match self.node(id) {
                Node::Const(b) => f64::from_bits(*b),
                Node::Var(Var::Time) => env.t,
                Node::Var(Var::Q(i)) => env.q[*i],
                Node::Var(Var::U(i)) => env.u[*i],
                Node::Var(Var::Param(i)) => env.p[*i],
                Node::Var(Var::Reaction(i)) => env.r[*i],
                Node::Var(Var::Aux(k)) => aux[*k],
                Node::Add(terms, c0) => terms
                    .iter()
                    .fold(f64::from_bits(*c0), |s, &(c, x)| s + f64::from_bits(c) * val[&x]),
                Node::Mul(c, fs) => fs.iter().fold(f64::from_bits(*c), |p, x| p * val[x]),
                Node::Pow(x, k) => val[x].powi(*k),
                Node::Call(f, x) => f.apply(val[x]),
                Node::Call2(f, x, y) => f.apply(val[x], val[y]),
            };
            val.insert(id, v);
        }
        roots.iter().map(|r| val[r]).collect()
    }

    pub fn eval(&self, root: NodeId, env: &Env) -> f64 {
        self.eval_many(&[root], env)[0]
    }
}

#[cfg(test)]
mod tests {
    use super::super::node::{Func, Func2};
    use super::*;

    /// Every derivative rule against a central finite difference at several points.
    #[test]
    fn derivatives_match_finite_differences() {
        let mut g = Graph::new();
        let x = g.var(Var::Q(0));
        let y = g.var(Var::Q(1));
        let mut exprs = Vec::new();
        for f in [
            Func::Sin,
            Func::Cos,
            Func::Tan,
            Func::Asin,
            Func::Acos,
            Func::Atan,
            Func::Sinh,
            Func::Cosh,
            Func::Tanh,
            Func::Exp,
            Func::Ln,
            Func::Sqrt,
            Func::Abs,
        ] {
            // f(x·y + 0.1·x) exercises the chain and product rules.
            let xy = g.mul(x, y);
            let tx = g.scale(0.1, x);
            let arg = g.add(xy, tx);
            exprs.push(g.call(f, arg));
        }
        for f in [Func2::Atan2, Func2::Powf, Func2::Min, Func2::Max] {
            let x2 = g.powi(x, 2);
            exprs.push(g.call2(f, x2, y));
        }
        let xm3 = g.powi(x, -3);
        let s = g.add(xm3, y);
        exprs.push(g.powi(s, 5));
        for &(x0, y0) in &[(0.3, 0.7), (0.45, -0.6), (0.2, 1.3)] {
            for &e in &exprs {
                for (k, v) in [Var::Q(0), Var::Q(1)].into_iter().enumerate() {
                    let d = g.diff(e, v);
                    let at = |dx: f64| {
                        let mut q = [x0, y0];
                        q[k] += dx;
                        g.eval(e, &Env { t: 0.0, q: &q, u: &[], p: &[], r: &[] })
                    };
                    let h = 1e-6;
                    let fd = (at(h) - at(-h)) / (2.0 * h);
                    let exact = g.eval(d, &Env { t: 0.0, q: &[x0, y0], u: &[], p: &[], r: &[] });
                    if !fd.is_finite() {
                        continue;
                    }
                    let err = (fd - exact).abs() / (1.0 + exact.abs());
                    assert!(
                        err < 1e-6,
                        "{:?} d/d{v:?} at ({x0},{y0}): fd {fd} exact {exact}",
                        g.node(e)
                    );
                }
            }
        }
    }
}
