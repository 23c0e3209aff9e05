//! Expressions of one graph as Rust tokens, and function bodies with shared subexpressions bound
//! once (`Emitter::body`).

use std::cell::RefCell;
use std::collections::HashMap;

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use super::literals::{idx, lit};
use crate::expr::{Graph, Node, NodeId, Var};

/// Operator precedence of an emitted expression, to parenthesize only where needed.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    Sum,
    Product,
    Unary,
    Atom,
}

/// Where parameters are read from: `self.p` in per-call functions, `p` in `refresh`.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum ParamAccess {
    SelfP,
    LocalP,
}

/// Emits expressions of one graph.
pub(crate) struct Emitter<'a> {
    pub(crate) g: &'a Graph,
    pub(crate) params: &'a [Ident],
    /// Hoisted node → index into `self.k`.
    pub(crate) hoisted: &'a HashMap<NodeId, usize>,
    pub(crate) access: ParamAccess,
    /// Where the parameter-only parts of products go (per-call functions); `None` in `refresh`.
    pub(crate) products: Option<&'a RefCell<ParamProducts>>,
}

/// The parameter-only parts of per-call products, each computed once by `refresh` into a slot of
/// `self.k` after the hoisted values: `2.5 · (1/m) · (1/R²) · x` is emitted `self.k[j] * x`.
///
/// Why here and not in the hoister: the graph's products are flat and canonical (`Mul(c, fs)`
/// absorbs nested products), so such a part is never a node of its own that `hoist` could find;
/// it exists only while a product is written out. Slots are created as the bodies are emitted,
/// and `refresh` is emitted after them.
pub(crate) struct ParamProducts {
    /// Number of hoisted values: the first slot.
    first: usize,
    /// `(coefficient bits, parameter-only factors)` → slot.
    index: HashMap<(u64, Vec<NodeId>), usize>,
    /// The parts in slot order.
    order: Vec<(f64, Vec<NodeId>)>,
    /// Multiplications saved in the bodies emitted so far (for the reports' operation counts).
    saved: usize,
}

impl ParamProducts {
    pub(crate) fn new(first: usize) -> Self {
        Self { first, index: HashMap::new(), order: Vec::new(), saved: 0 }
    }

    /// Number of parts (slots after the hoisted values).
    pub(crate) fn len(&self) -> usize {
        self.order.len()
    }

    /// `(slot, coef, factors)` of every part, in slot order.
    pub(crate) fn slots(&self) -> impl Iterator<Item = (usize, f64, &[NodeId])> {
        self.order
            .iter()
            .enumerate()
            .map(|(j, (coef, factors))| (self.first + j, *coef, factors.as_slice()))
    }

    /// The slot of `coef · Π factors`, which replaces `multiplications` per call.
    fn slot(&mut self, coef: f64, factors: Vec<NodeId>, multiplications: usize) -> usize {
        self.saved += multiplications;
        let next = self.first + self.order.len();
        *self.index.entry((coef.to_bits(), factors.clone())).or_insert_with(|| {
            self.order.push((coef, factors));
            next
        })
    }
}

/// The statements of a function body and the expressions of its roots.
pub(crate) struct Body {
    pub(crate) lets: Vec<TokenStream>,
    pub(crate) roots: HashMap<NodeId, TokenStream>,
    /// Operations (arithmetic and calls) in the body after sharing, for reports.
    pub(crate) ops: usize,
}

fn wrap(t: (TokenStream, Prec), min: Prec) -> TokenStream {
    let (ts, p) = t;
    if p < min {
        quote!((#ts))
    } else {
        ts
    }
}

impl Emitter<'_> {
    /// Constants, variables and hoisted nodes are emitted as they are, never bound or descended
    /// into.
    pub(crate) fn is_leaf(&self, id: NodeId) -> bool {
        matches!(self.g.node(id), Node::Const(_) | Node::Var(_)) || self.hoisted.contains_key(&id)
    }

    pub(crate) fn children(&self, id: NodeId) -> Vec<NodeId> {
        if self.is_leaf(id) {
            Vec::new()
        } else {
            self.g.children(id)
        }
    }

    /// CSE over `roots`: bind nodes used twice or more, inline the rest.
    pub(crate) fn body(&self, roots: &[NodeId]) -> Body {
        let saved_before = self.products.map_or(0, |p| p.borrow().saved);
        let order = self.operands_first(roots);
        let uses = self.use_counts(&order, roots);
        let mut names: HashMap<NodeId, Ident> = HashMap::new();
        let mut lets = Vec::new();
        let mut ops = 0;
        // Operands come first in `order`, so a binding only ever refers to earlier bindings.
        for &id in &order {
            if self.is_leaf(id) {
                continue;
            }
            ops += self.g.op_count(id);
            if uses[&id] > 1 {
                let name = format_ident!("x{}", names.len());
                let (e, _) = self.expr(id, &names);
                lets.push(quote!(let #name = #e;));
                names.insert(id, name);
            }
        }
        let roots = roots.iter().map(|&r| (r, self.expr(r, &names).0)).collect();
        let saved = self.products.map_or(0, |p| p.borrow().saved) - saved_before;
        Body { lets, roots, ops: ops - saved }
    }

    /// Reachable nodes, operands first, stopping at leaves and hoisted nodes.
    pub(crate) fn operands_first(&self, roots: &[NodeId]) -> Vec<NodeId> {
        let mut order = Vec::new();
        let mut seen = HashMap::new();
        let mut stack: Vec<(NodeId, bool)> = roots.iter().rev().map(|&r| (r, false)).collect();
        while let Some((id, done)) = stack.pop() {
            if done {
                order.push(id);
                continue;
            }
            if seen.insert(id, ()).is_some() {
                continue;
            }
            stack.push((id, true));
            for c in self.children(id).into_iter().rev() {
                stack.push((c, false));
            }
        }
        order
    }

    /// How often each node is used by the nodes of `order` and by the roots themselves.
    pub(crate) fn use_counts(&self, order: &[NodeId], roots: &[NodeId]) -> HashMap<NodeId, usize> {
        let mut uses: HashMap<NodeId, usize> = HashMap::new();
        for &id in order {
            for c in self.children(id) {
                *uses.entry(c).or_default() += 1;
            }
        }
        for r in roots {
            *uses.entry(*r).or_default() += 1;
        }
        uses
    }

    fn leaf(&self, id: NodeId) -> Option<(TokenStream, Prec)> {
        if let Some(&k) = self.hoisted.get(&id) {
            let k = idx(k);
            return Some((quote!(self.k[#k]), Prec::Atom));
        }
        Some(match self.g.node(id) {
            Node::Const(b) => {
                let x = f64::from_bits(*b);
                (lit(x), if x < 0.0 { Prec::Unary } else { Prec::Atom })
            }
            Node::Var(Var::Time) => (quote!(t), Prec::Atom),
            Node::Var(Var::Q(i)) => {
                let i = idx(*i);
                (quote!(q[#i]), Prec::Atom)
            }
            Node::Var(Var::U(i)) => {
                let i = idx(*i);
                (quote!(u[#i]), Prec::Atom)
            }
            Node::Var(Var::Reaction(i)) => {
                let i = idx(*i);
                (quote!(x[#i]), Prec::Atom)
            }
            Node::Var(Var::Aux(k)) => {
                // Entry (i, j) of the inverse of block b, computed by the body's prelude.
                let (_, b, i, j) = self.g.inverse_of(*k);
                let (name, i, j) = (format_ident!("aux{}", b), idx(i), idx(j));
                (quote!(#name[#i][#j]), Prec::Atom)
            }
            Node::Var(Var::Param(i)) => {
                let name = &self.params[*i];
                match self.access {
                    ParamAccess::SelfP => (quote!(self.p.#name), Prec::Atom),
                    ParamAccess::LocalP => (quote!(p.#name), Prec::Atom),
                }
            }
            _ => return None,
        })
    }

    /// Node `id` as an expression: its binding's name if it has one, else inlined.
    /// Multiplications saved so far by the parameter-only parts of products.
    pub(crate) fn saved(&self) -> usize {
        self.products.map_or(0, |p| p.borrow().saved)
    }

    /// [`Emitter::expr`]'s tokens.
    pub(crate) fn expr_tokens(&self, id: NodeId, names: &HashMap<NodeId, Ident>) -> TokenStream {
        self.expr(id, names).0
    }

    fn expr(&self, id: NodeId, names: &HashMap<NodeId, Ident>) -> (TokenStream, Prec) {
        if let Some(name) = names.get(&id) {
            return (quote!(#name), Prec::Atom);
        }
        if let Some(l) = self.leaf(id) {
            return l;
        }
        let sub = |x: NodeId| self.expr(x, names);
        match self.g.node(id) {
            Node::Add(terms, c0) => self.sum(terms, *c0, names),
            Node::Mul(c, fs) => {
                let c = f64::from_bits(*c);
                let (t, p) = self.product(c.abs(), fs, names);
                if c < 0.0 {
                    let t = wrap((t, p), Prec::Unary);
                    (quote!(-#t), Prec::Unary)
                } else {
                    (t, p)
                }
            }
            Node::Pow(x, k) => {
                let base = wrap(sub(*x), Prec::Atom);
                let m = Literal::i32_unsuffixed(k.abs());
                let pos = if k.abs() == 1 { base } else { quote!(#base.powi(#m)) };
                if *k < 0 {
                    (quote!(1.0 / #pos), Prec::Product)
                } else {
                    (pos, Prec::Atom)
                }
            }
            Node::Call(f, x) => {
                let recv = wrap(sub(*x), Prec::Atom);
                let m = Ident::new(f.method(), Span::call_site());
                (quote!(#recv.#m()), Prec::Atom)
            }
            Node::Call2(f, x, y) => {
                let recv = wrap(sub(*x), Prec::Atom);
                let arg = sub(*y).0;
                let m = Ident::new(f.method(), Span::call_site());
                (quote!(#recv.#m(#arg)), Prec::Atom)
            }
            Node::Const(_) | Node::Var(_) => unreachable!("leaves are handled above"),
        }
    }

    /// `Σ cᵢ·xᵢ + c₀` with signs folded into `+`/`-`, so that `a + -2 * b` reads `a - 2 * b`.
    fn sum(
        &self,
        terms: &[(u64, NodeId)],
        c0: u64,
        names: &HashMap<NodeId, Ident>,
    ) -> (TokenStream, Prec) {
        // An inlined product term merges its coefficient with the term's.
        let mut products: Vec<(f64, Vec<NodeId>)> = terms
            .iter()
            .map(|&(c, x)| {
                let c = f64::from_bits(c);
                match self.g.node(x) {
                    Node::Mul(c1, fs)
                        if !names.contains_key(&x) && !self.hoisted.contains_key(&x) =>
                    {
                        (c * f64::from_bits(*c1), fs.to_vec())
                    }
                    _ => (c, vec![x]),
                }
            })
            .collect();
        let common = self.common_factors(&products, c0, names);
        if common.is_empty() {
            return self.sum_of_products(&products, c0, names);
        }
        // `f · (Σ cᵢ rᵢ)` for the factors `f` all terms share: fewer products, and a factor
        // that is ready late (a square root, a reciprocal) enters only once, at the end.
        for (_, fs) in &mut products {
            fs.retain(|f| !common.contains(f));
        }
        if let Some(p) = self.products {
            p.borrow_mut().saved += (products.len() - 1) * common.len();
        }
        let (f, _) = self.product(1.0, &common, names);
        let inner = wrap(self.sum_of_products(&products, c0, names), Prec::Atom);
        (quote!(#f * #inner), Prec::Product)
    }

    /// The factors every product of a sum without a constant term shares, in the order of the
    /// first; none that is parameter-only (they go to `self.k`, [`ParamProducts`]) or that
    /// [`product`](Self::product) writes as a denominator.
    fn common_factors(
        &self,
        products: &[(f64, Vec<NodeId>)],
        c0: u64,
        names: &HashMap<NodeId, Ident>,
    ) -> Vec<NodeId> {
        if f64::from_bits(c0) != 0.0 || products.len() < 2 {
            return Vec::new();
        }
        let denominator = |f: NodeId| {
            matches!(self.g.node(f), Node::Pow(_, k) if *k < 0)
                && !names.contains_key(&f)
                && !self.hoisted.contains_key(&f)
        };
        let eligible = |f: NodeId| !self.g.depends(f).params_only() && !denominator(f);
        products[0]
            .1
            .iter()
            .copied()
            .filter(|&f| eligible(f) && products[1..].iter().all(|(_, fs)| fs.contains(&f)))
            .collect()
    }

    /// `Σ cᵢ · Π factorsᵢ + c₀` with signs folded into `+`/`-`, so that `a + -2 * b` reads
    /// `a - 2 * b`.
    fn sum_of_products(
        &self,
        products: &[(f64, Vec<NodeId>)],
        c0: u64,
        names: &HashMap<NodeId, Ident>,
    ) -> (TokenStream, Prec) {
        let mut terms: Vec<(bool, TokenStream)> = products
            .iter()
            .map(|(coef, factors)| {
                (*coef < 0.0, wrap(self.product(coef.abs(), factors, names), Prec::Product))
            })
            .collect();
        let c0 = f64::from_bits(c0);
        if c0 != 0.0 {
            terms.push((c0 < 0.0, lit(c0.abs())));
        }
        (join_terms(terms), Prec::Sum)
    }

    /// `coef · Π factors` (`coef ≥ 0`) as an expression of its own, outside any body.
    pub(crate) fn product_expr(&self, coef: f64, factors: &[NodeId]) -> TokenStream {
        self.product(coef, factors, &HashMap::new()).0
    }

    /// `coef · Π factors` with negative powers as a denominator; `coef ≥ 0`. In a per-call
    /// function, two or more parameter-only multiplicands (the coefficient counts as one) become
    /// one slot of `self.k` ([`ParamProducts`]).
    fn product(
        &self,
        coef: f64,
        factors: &[NodeId],
        names: &HashMap<NodeId, Ident>,
    ) -> (TokenStream, Prec) {
        let mut num: Vec<(TokenStream, Prec)> = Vec::new();
        let mut den: Vec<(TokenStream, Prec)> = Vec::new();
        let (params, rest): (Vec<NodeId>, Vec<NodeId>) =
            factors.iter().partition(|&&f| self.g.depends(f).params_only());
        let multiplicands = params.len() + usize::from(coef != 1.0);
        let factors = match self.products {
            Some(products) if multiplicands >= 2 && !rest.is_empty() => {
                let k = idx(products.borrow_mut().slot(coef, params, multiplicands - 1));
                num.push((quote!(self.k[#k]), Prec::Atom));
                rest
            }
            _ => {
                if coef != 1.0 {
                    num.push((lit(coef), Prec::Atom));
                }
                factors.to_vec()
            }
        };
        for &f in &factors {
            match self.g.node(f) {
                Node::Pow(x, k)
                    if *k < 0 && !names.contains_key(&f) && !self.hoisted.contains_key(&f) =>
                {
                    let base = wrap(self.expr(*x, names), Prec::Atom);
                    let m = Literal::i32_unsuffixed(-k);
                    den.push(if *k == -1 {
                        (base, Prec::Atom)
                    } else {
                        (quote!(#base.powi(#m)), Prec::Atom)
                    });
                }
                _ => num.push(self.expr(f, names)),
            }
        }
        let (n, np) = if num.is_empty() { (quote!(1.0), Prec::Atom) } else { join_product(num) };
        if den.is_empty() {
            return (n, np);
        }
        let n = wrap((n, np), Prec::Product);
        let d = wrap(join_product(den), Prec::Unary);
        (quote!(#n / #d), Prec::Product)
    }
}

/// Operands an emitted sum or product chains before they are grouped: `a + b + …` nests one
/// level per operator in the syntax tree that `syn`, `prettyplease` and `rustc` build (and
/// recurse into), so a long one is written as groups of groups, `(a + … ) + (… ) + …`, whose
/// depth grows as the logarithm of its length. Sums this long are rare, so grouping (which
/// changes the order of rounding) touches no model of the repository.
const MAX_CHAIN: usize = 64;

/// `a ± b ± …` of a non-empty list of `(negative, term)`, each term at product precedence; the
/// first, when negative, is written `-a`. Linear in the number of tokens.
fn join_terms(items: Vec<(bool, TokenStream)>) -> TokenStream {
    if items.len() > MAX_CHAIN {
        let groups: Vec<(bool, TokenStream)> =
            chunks(items).into_iter().map(|g| (false, group(join_terms(g)))).collect();
        return join_terms(groups);
    }
    let mut out = TokenStream::new();
    for (k, (negative, term)) in items.into_iter().enumerate() {
        match (k, negative) {
            (0, false) => {}
            (0, true) => out.extend(quote!(-)),
            (_, false) => out.extend(quote!(+)),
            (_, true) => out.extend(quote!(-)),
        }
        out.extend(term);
    }
    out
}

/// `a * b * c` of a non-empty list of factors (grouped beyond [`MAX_CHAIN`], as sums are).
fn join_product(items: Vec<(TokenStream, Prec)>) -> (TokenStream, Prec) {
    if items.len() > MAX_CHAIN {
        let groups =
            chunks(items).into_iter().map(|g| (group(join_product(g).0), Prec::Atom)).collect();
        return join_product(groups);
    }
    let n = items.len();
    let mut it = items.into_iter();
    let first = it.next().expect("a non-empty product");
    if n == 1 {
        return first;
    }
    let mut out = wrap(first, Prec::Product);
    for x in it {
        out.extend(quote!(*));
        out.extend(wrap(x, Prec::Unary));
    }
    (out, Prec::Product)
}

/// `items` in consecutive groups of at most [`MAX_CHAIN`].
fn chunks<T>(items: Vec<T>) -> Vec<Vec<T>> {
    let mut groups = Vec::with_capacity(items.len().div_ceil(MAX_CHAIN));
    let mut it = items.into_iter().peekable();
    while it.peek().is_some() {
        groups.push(it.by_ref().take(MAX_CHAIN).collect());
    }
    groups
}

/// `(tokens)`.
fn group(tokens: TokenStream) -> TokenStream {
    quote!((#tokens))
}
