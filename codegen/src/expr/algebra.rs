//! The graph's constructors of operations, which simplify as they build: constant folding,
//! neutral elements, flattening of sums and products, combining like terms and powers, canonical
//! operand order. So derivatives stay small, and structural zeros are exact zeros known at
//! build time. Substitution rebuilds through them.

use std::collections::HashMap;

use super::graph::Graph;
use super::node::{bits, Func, Func2, Node, NodeId, Var, MAX_POWI_EXPONENT};

impl Graph {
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
                    self.find(&Node::Mul(bits(1.0), factors.clone()))
                        .expect("the unscaled product is stored with the scaled one")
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
