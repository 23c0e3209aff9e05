//! Emission of Rust source for a derived model, through `quote`, formatted by `prettyplease`.
//!
//! Each function body is emitted from a set of root nodes: nodes used more than once become
//! `let` bindings (common-subexpression elimination; the graph already shares them), nodes used
//! once are inlined into their user, and maximal subexpressions that depend on parameters only are
//! hoisted into `Model::refresh`, computed once per parameter set. Structural zeros of `A`, `M`
//! and `∂φ/∂q` are known here and never computed at run time. No model text becomes code: names
//! reach the output only as validated identifiers or as string literals, built with `quote`.

use std::collections::HashMap;

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use crate::derive::Derived;

use crate::expr::{Graph, Node, NodeId, Var};
use crate::model::ModelDef;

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
enum ParamAccess {
    SelfP,
    LocalP,
}

/// Emits expressions of one graph.
struct Emitter<'a> {
    g: &'a Graph,
    params: &'a [Ident],
    /// Hoisted node → index into `self.k`.
    hoisted: &'a HashMap<NodeId, usize>,
    access: ParamAccess,
}

/// The statements of a function body and the expressions of its roots.
struct Body {
    lets: Vec<TokenStream>,
    roots: HashMap<NodeId, TokenStream>,
    /// Operations (arithmetic and calls) in the body after sharing, for reports.
    ops: usize,
}

fn lit(x: f64) -> TokenStream {
    // Lowering rejects non-finite constants; should one reach here, it is still valid code.
    if x.is_nan() {
        return quote!(f64::NAN);
    }
    if x.is_infinite() {
        return if x > 0.0 { quote!(f64::INFINITY) } else { quote!(f64::NEG_INFINITY) };
    }
    let l = Literal::f64_unsuffixed(x.abs());
    if x < 0.0 {
        quote!(-#l)
    } else {
        quote!(#l)
    }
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
    fn is_leaf(&self, id: NodeId) -> bool {
        matches!(self.g.node(id), Node::Const(_) | Node::Var(_)) || self.hoisted.contains_key(&id)
    }

    fn children(&self, id: NodeId) -> Vec<NodeId> {
        if self.is_leaf(id) {
            Vec::new()
        } else {
            self.g.children(id)
        }
    }

    /// CSE over `roots`: bind nodes used twice or more, inline the rest.
    fn body(&self, roots: &[NodeId]) -> Body {
        // Reachable nodes, operands first, stopping at leaves and hoisted nodes.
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
        let mut uses: HashMap<NodeId, usize> = HashMap::new();
        for &id in &order {
            for c in self.children(id) {
                *uses.entry(c).or_default() += 1;
            }
        }
        for r in roots {
            *uses.entry(*r).or_default() += 1;
        }
        let mut names: HashMap<NodeId, Ident> = HashMap::new();
        let mut lets = Vec::new();
        let mut ops = 0;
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
        Body { lets, roots, ops }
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

    fn expr(&self, id: NodeId, names: &HashMap<NodeId, Ident>) -> (TokenStream, Prec) {
        if let Some(name) = names.get(&id) {
            return (quote!(#name), Prec::Atom);
        }
        if let Some(l) = self.leaf(id) {
            return l;
        }
        let sub = |x: NodeId| self.expr(x, names);
        match self.g.node(id) {
            Node::Add(terms, c0) => {
                let mut out = TokenStream::new();
                for (k, &(c, x)) in terms.iter().enumerate() {
                    let c = f64::from_bits(c);
                    let (factors, coef) = match self.g.node(x) {
                        Node::Mul(c1, fs) if !names.contains_key(&x) && !self.hoisted.contains_key(&x) => (fs.to_vec(), c * f64::from_bits(*c1)),
                        _ => (vec![x], c),
                    };
                    let term = wrap(self.product(coef.abs(), &factors, names), Prec::Product);
                    out = match (k, coef < 0.0) {
                        (0, false) => term,
                        (0, true) => quote!(-#term),
                        (_, false) => quote!(#out + #term),
                        (_, true) => quote!(#out - #term),
                    };
                }
                let c0 = f64::from_bits(*c0);
                if c0 > 0.0 {
                    let l = lit(c0);
                    out = quote!(#out + #l);
                } else if c0 < 0.0 {
                    let l = lit(-c0);
                    out = quote!(#out - #l);
                }
                (out, Prec::Sum)
            }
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

    /// `coef · Π factors` with negative powers as a denominator; `coef ≥ 0`.
    fn product(&self, coef: f64, factors: &[NodeId], names: &HashMap<NodeId, Ident>) -> (TokenStream, Prec) {
        let mut num: Vec<(TokenStream, Prec)> = Vec::new();
        let mut den: Vec<(TokenStream, Prec)> = Vec::new();
        if coef != 1.0 {
            num.push((lit(coef), Prec::Atom));
        }
        for &f in factors {
            match self.g.node(f) {
                Node::Pow(x, k) if *k < 0 && !names.contains_key(&f) && !self.hoisted.contains_key(&f) => {
                    let base = wrap(self.expr(*x, names), Prec::Atom);
                    let m = Literal::i32_unsuffixed(-k);
                    den.push(if *k == -1 { (base, Prec::Atom) } else { (quote!(#base.powi(#m)), Prec::Atom) });
                }
                _ => num.push(self.expr(f, names)),
            }
        }
        let join = |items: Vec<(TokenStream, Prec)>| -> (TokenStream, Prec) {
            let n = items.len();
            let mut it = items.into_iter();
            let first = it.next().expect("a non-empty product");
            if n == 1 {
                return first;
            }
            let mut out = wrap(first, Prec::Product);
            for x in it {
                let x = wrap(x, Prec::Unary);
                out = quote!(#out * #x);
            }
            (out, Prec::Product)
        };
        let (n, np) = if num.is_empty() { (quote!(1.0), Prec::Atom) } else { join(num) };
        if den.is_empty() {
            return (n, np);
        }
        let n = wrap((n, np), Prec::Product);
        let d = wrap(join(den), Prec::Unary);
        (quote!(#n / #d), Prec::Product)
    }
}

/// An unsuffixed integer literal (`3`, not `3usize`).
fn idx(i: usize) -> Literal {
    Literal::usize_unsuffixed(i)
}

/// The stores of one function body: `(target, value)` pairs, zero fills, symmetric mirrors.
#[derive(Default)]
struct Stores {
    entries: Vec<(TokenStream, NodeId)>,
    fills: Vec<TokenStream>,
    mirrors: Vec<TokenStream>,
}

impl Stores {
    fn vector(&mut self, g: &Graph, target: TokenStream, xs: &[NodeId]) {
        for (i, &x) in xs.iter().enumerate() {
            let i = idx(i);
            match g.as_const(x) {
                Some(c) => {
                    let c = lit(c);
                    self.fills.push(quote!(#target[#i] = #c;));
                }
                None => self.entries.push((quote!(#target[#i]), x)),
            }
        }
    }

    /// Rows of a matrix; with `symmetric`, only the upper triangle is computed.
    fn matrix(&mut self, g: &Graph, target: TokenStream, rows: &[Vec<NodeId>], symmetric: bool) {
        let (m, cols) = (rows.len(), rows.first().map_or(0, |r| r.len()));
        let mut zeros = 0;
        for (i, r) in rows.iter().enumerate() {
            for (j, &x) in r.iter().enumerate() {
                if g.is_zero(x) {
                    zeros += 1;
                    continue;
                }
                if symmetric && j < i {
                    continue;
                }
                let (ti, tj) = (idx(i), idx(j));
                match g.as_const(x) {
                    Some(c) => {
                        let c = lit(c);
                        self.mirrors.push(quote!(#target[(#ti, #tj)] = #c;));
                    }
                    None => self.entries.push((quote!(#target[(#ti, #tj)]), x)),
                }
                if symmetric && j > i {
                    self.mirrors.push(quote!(#target[(#tj, #ti)] = #target[(#ti, #tj)];));
                }
            }
        }
        if zeros > 0 && m > 0 {
            let (m, cols) = (idx(m), idx(cols));
            self.fills.push(quote!(#target.view_mut((0, 0), (#m, #cols)).fill(0.0);));
        }
    }
}

/// Emitted source and figures about it.
pub struct Emitted {
    pub source: String,
    /// Operations per call in the emitted functions after sharing (sum over functions).
    pub ops: usize,
    pub hoisted: usize,
}

/// The source of `pub mod <name> { ... }` for one model.
pub fn emit_model(model: &ModelDef, derived: &Derived) -> Emitted {
    let g = &model.graph;
    let n = model.velocities.len();
    let nq = model.coordinates.len();
    let params: Vec<Ident> = model.params.iter().map(|(p, _)| format_ident!("{}", p)).collect();

    let modes = derived.mode_rows(model);
    let nc = modes.iter().map(|m| m.b.len()).max().unwrap_or(0).max(1);

    // Hoisting: maximal parameter-only subexpressions of every per-call root.
    let mut roots: Vec<NodeId> = Vec::new();
    roots.extend(&model.rates);
    roots.extend(model.mass.iter().flatten());
    roots.extend(&model.force);
    for m in &modes {
        roots.extend(m.a.iter().flatten());
        roots.extend(&m.b);
        roots.extend(&m.vf);
        roots.extend(&m.phi);
        roots.extend(m.phi_q.iter().flatten());
        roots.extend(m.h.iter().flatten());
        roots.extend(m.conditions.iter().map(|c| c.1));
    }
    roots.extend(model.outputs.iter().map(|(_, x)| *x));
    roots.extend(&model.initial_u);
    roots.extend(model.contacts.iter().filter_map(|c| c.gap));
    roots.extend(model.events.iter().map(|e| e.expr));
    let mut hoisted: HashMap<NodeId, usize> = HashMap::new();
    let mut hoist_order: Vec<NodeId> = Vec::new();
    {
        let mut seen = std::collections::HashSet::new();
        let mut stack = roots.clone();
        while let Some(id) = stack.pop() {
            if !seen.insert(id) {
                continue;
            }
            let leaf = matches!(g.node(id), Node::Const(_) | Node::Var(_));
            if leaf {
                continue;
            }
            if g.depends(id).params_only() {
                hoisted.insert(id, hoist_order.len());
                hoist_order.push(id);
                continue;
            }
            stack.extend(g.children(id));
        }
    }
    let no_hoist = HashMap::new();
    let refresh_emitter = Emitter { g, params: &params, hoisted: &no_hoist, access: ParamAccess::LocalP };
    let call = Emitter { g, params: &params, hoisted: &hoisted, access: ParamAccess::SelfP };
    let mut ops = 0;

    // refresh(): the hoisted values.
    let refresh = {
        let body = refresh_emitter.body(&hoist_order);
        let lets = &body.lets;
        let values = hoist_order.iter().map(|r| &body.roots[r]);
        let nk = idx(hoist_order.len());
        quote! {
            fn refresh(&mut self) {
                let p = &self.p;
                #(#lets)*
                let k: [f64; #nk] = [#(#values),*];
                self.k = k;
            }
        }
    };

    // Stores into output buffers. One body shares subexpressions across all its stores (for
    // example `A` and `b` of a mode); structural zeros are filled, never computed.
    let mut stores = Stores::default();
    let finish = |stores: Stores, ops: &mut usize| -> TokenStream {
        let roots: Vec<NodeId> = stores.entries.iter().map(|e| e.1).collect();
        let body = call.body(&roots);
        *ops += body.ops;
        let lets = &body.lets;
        let fills = &stores.fills;
        let assigns = stores.entries.iter().map(|(target, x)| {
            let e = &body.roots[x];
            quote!(#target = #e;)
        });
        let mirrors = &stores.mirrors;
        quote! { #(#lets)* #(#fills)* #(#assigns)* #(#mirrors)* }
    };

    stores.vector(g, quote!(qdot), &model.rates);
    let rates_body = finish(std::mem::take(&mut stores), &mut ops);
    stores.vector(g, quote!(f), &model.force);
    let force_body = finish(std::mem::take(&mut stores), &mut ops);
    stores.vector(g, quote!(out), &model.outputs.iter().map(|(_, x)| *x).collect::<Vec<_>>());
    let out_body = finish(std::mem::take(&mut stores), &mut ops);
    stores.vector(g, quote!(u), &model.initial_u);
    let init_u_body = finish(std::mem::take(&mut stores), &mut ops);
    stores.matrix(g, quote!(m), &model.mass, true);
    let mass_body = finish(std::mem::take(&mut stores), &mut ops);

    // Per-mode functions: a `match` over modes, each arm computing only that mode's rows.
    let mut accel_arms = Vec::new();
    let mut pos_arms = Vec::new();
    let mut jac_arms = Vec::new();
    let mut vel_arms = Vec::new();
    let mut basis_arms = Vec::new();
    let mut cond_arms = Vec::new();
    for (k, m) in modes.iter().enumerate() {
        let k = idx(k);
        let rows = idx(m.b.len());
        stores.matrix(g, quote!(a), &m.a, false);
        stores.vector(g, quote!(b), &m.b);
        let body = finish(std::mem::take(&mut stores), &mut ops);
        accel_arms.push(quote!(#k => { #body #rows }));
        let prow = idx(m.phi.len());
        stores.vector(g, quote!(phi), &m.phi);
        let body = finish(std::mem::take(&mut stores), &mut ops);
        pos_arms.push(quote!(#k => { #body #prow }));
        stores.matrix(g, quote!(jac), &m.phi_q, false);
        let body = finish(std::mem::take(&mut stores), &mut ops);
        jac_arms.push(quote!(#k => { #body #prow }));
        stores.vector(g, quote!(r), &m.vf);
        let body = finish(std::mem::take(&mut stores), &mut ops);
        vel_arms.push(quote!(#k => { #body #rows }));
        let cols = idx(m.h.first().map_or(0, |r| r.len()));
        if m.h.first().is_some_and(|r| !r.is_empty()) {
            stores.matrix(g, quote!(h), &m.h, false);
        }
        let body = finish(std::mem::take(&mut stores), &mut ops);
        basis_arms.push(quote!(#k => { #body #cols }));
        let conds: Vec<NodeId> = m.conditions.iter().map(|c| c.1).collect();
        let ncond = idx(conds.len());
        stores.vector(g, quote!(g), &conds);
        let body = finish(std::mem::take(&mut stores), &mut ops);
        cond_arms.push(quote!(#k => { #body #ncond }));
    }
    let gaps_body = {
        let mut body = TokenStream::new();
        for (i, c) in model.contacts.iter().enumerate() {
            if c.gap.is_none() {
                let i = idx(i);
                body.extend(quote!(g[#i] = f64::NAN;));
            }
        }
        let with_gap: Vec<NodeId> = model.contacts.iter().filter_map(|c| c.gap).collect();
        let mut s = Stores::default();
        s.vector(g, quote!(gap), &with_gap);
        let inner = finish(s, &mut ops);
        // Gaps are stored densely in `gap` first, then scattered to their contacts.
        let scatter = model.contacts.iter().enumerate().filter(|(_, c)| c.gap.is_some()).enumerate().map(|(k, (i, _))| {
            let (k, i) = (idx(k), idx(i));
            quote!(g[#i] = gap[#k];)
        });
        let ng = idx(with_gap.len());
        quote! { let mut gap = [0.0f64; #ng]; #inner #body #(#scatter)* }
    };
    stores.vector(g, quote!(e), &model.events.iter().map(|e| e.expr).collect::<Vec<_>>());
    let events_body = finish(std::mem::take(&mut stores), &mut ops);

    // Initial coordinates: parameter expressions, evaluated once.
    let init_q_body = {
        let body = call.body(&model.initial_q);
        let lets = &body.lets;
        let stores = model.initial_q.iter().enumerate().map(|(i, r)| {
            let e = &body.roots[r];
            quote!(q[#i] = #e;)
        });
        quote! { #(#lets)* #(#stores)* }
    };

    // Static description.
    let name_ident = format_ident!("{}", model.name);
    let name = &model.name;
    let doc = &model.doc;
    let coords = &model.coordinates;
    let vels = &model.velocities;
    let outputs: Vec<&String> = model.outputs.iter().map(|(n, _)| n).collect();
    let fixed = &model.fixed;
    let param_infos = model.params.iter().map(|(p, v)| {
        let v = lit(*v);
        quote!(ParamInfo { name: #p, default: #v })
    });
    let constraint_infos = model.constraints.iter().map(|c| {
        let cname = &c.name;
        let kind = if c.position { quote!(ConstraintKind::Position) } else { quote!(ConstraintKind::Velocity) };
        let rows = idx(c.rows.len());
        quote!(ConstraintInfo { name: #cname, kind: #kind, rows: #rows })
    });
    let mode_infos = model.modes.iter().zip(&modes).map(|(m, r)| {
        let mname = &m.name;
        let cs = m.constraints.iter().map(|&c| idx(c));
        let rows = idx(r.b.len());
        let prows = idx(r.phi.len());
        let reactions = m.reactions.iter().map(|&x| idx(x));
        let columns = idx(r.h.first().map_or(0, |row| row.len()));
        let conditions = r.conditions.iter().map(|c| idx(c.0));
        let releases = m.releases.iter().map(|&(c, t)| {
            let (c, t) = (idx(c), idx(t));
            quote!((#c, #t))
        });
        let implicit = m.implicit;
        quote!(ModeInfo {
            name: #mname,
            constraints: &[#(#cs),*],
            rows: #rows,
            position_rows: #prows,
            reactions: &[#(#reactions),*],
            reaction_columns: #columns,
            conditions: &[#(#conditions),*],
            releases: &[#(#releases),*],
            implicit: #implicit,
        })
    });
    let reaction_infos = model.reactions.iter().map(|r| {
        let rname = &r.name;
        let contact = idx(r.contact);
        let kind = if r.direction.is_some() { quote!(ReactionKind::Direction) } else { quote!(ReactionKind::Free) };
        let columns = idx(r.columns());
        let cs = r.constraints.iter().map(|&c| idx(c));
        let has = r.condition.is_some();
        quote!(ReactionInfo { name: #rname, contact: #contact, kind: #kind, columns: #columns, constraints: &[#(#cs),*], has_condition: #has })
    });
    let contact_infos = model.contacts.iter().map(|c| {
        let cname = &c.name;
        let cs = c.constraints.iter().map(|&x| idx(x));
        let has = c.gap.is_some();
        quote!(ContactInfo { name: #cname, constraints: &[#(#cs),*], has_gap: #has })
    });
    let event_infos = model.events.iter().map(|e| {
        let ename = &e.name;
        let stop = e.stop;
        quote!(EventInfo { name: #ename, stop: #stop })
    });
    let max_columns = idx(modes.iter().map(|m| m.h.first().map_or(0, |r| r.len())).max().unwrap_or(0));
    let default_mode = model.default_mode;
    let param_defaults = model.params.iter().zip(&params).map(|((_, v), id)| {
        let v = lit(*v);
        quote!(#id: #v)
    });
    let param_get = params.iter().enumerate().map(|(i, id)| { let i = idx(i); quote!(#i => self.p.#id,) });
    let param_set = params.iter().enumerate().map(|(i, id)| { let i = idx(i); quote!(#i => self.p.#id = value,) });
    let nk = idx(hoist_order.len());
    let (nq, n, nc, nx) = (idx(nq), idx(n), idx(nc), idx(nq + n));
    let n_out = idx(model.outputs.len());
    let default_mode = idx(default_mode);
    let params_doc = format!("Run-time parameters of `{}`, with the model file's defaults.", model.name);
    // The model's own description is free text: it reaches the generated code only as the
    // escaped string literal `INFO.doc`, never as a doc comment (prettyplease prints doc
    // attributes as comments, where text such as `*/` or bidirectional-control characters would
    // be read by rustc as code or rejected).
    let module_doc = format!("The model `{}`, generated by mechgen-codegen; its description is `INFO.doc`.", model.name);
    let model_doc = format!("The model `{}`: evaluates its `A`, `b`, `M`, `F` (see `INFO`).", model.name);

    let tokens = quote! {
        #[doc = #module_doc]
        #[allow(clippy::all, unused_variables, unused_mut, unused_imports, unreachable_code, non_snake_case)]
        pub mod #name_ident {
            use ::mechgen_runtime::nalgebra::{Const, OMatrix, OVector};
            use ::mechgen_runtime::nalgebra::DMatrix;
            use ::mechgen_runtime::{ConstraintInfo, ConstraintKind, ContactInfo, Dims, EventInfo, ModeInfo, ModelInfo, ParamInfo, ReactionInfo, ReactionKind};

            pub const NQ: usize = #nq;
            pub const N: usize = #n;
            pub const NC: usize = #nc;

            #[doc = #params_doc]
            #[derive(Clone, Copy, Debug, PartialEq)]
            pub struct Params {
                #(pub #params: f64,)*
            }

            impl Default for Params {
                fn default() -> Self {
                    Params { #(#param_defaults,)* }
                }
            }

            pub static INFO: ModelInfo = ModelInfo {
                name: #name,
                doc: #doc,
                coordinates: &[#(#coords),*],
                velocities: &[#(#vels),*],
                parameters: &[#(#param_infos),*],
                constraints: &[#(#constraint_infos),*],
                modes: &[#(#mode_infos),*],
                default_mode: #default_mode,
                outputs: &[#(#outputs),*],
                fixed_coordinates: &[#(#fixed),*],
                reactions: &[#(#reaction_infos),*],
                contacts: &[#(#contact_infos),*],
                events: &[#(#event_infos),*],
                max_reaction_columns: #max_columns,
            };

            #[doc = #model_doc]
            #[derive(Clone, Debug)]
            pub struct Model {
                p: Params,
                /// Subexpressions that depend on parameters only, computed by `refresh`.
                k: [f64; #nk],
            }

            impl Model {
                pub fn new(p: Params) -> Model {
                    let mut m = Model { p, k: [0.0; #nk] };
                    m.refresh();
                    m
                }

                pub fn params(&self) -> &Params {
                    &self.p
                }

                #refresh
            }

            impl Default for Model {
                fn default() -> Model {
                    Model::new(Params::default())
                }
            }

            impl ::mechgen_runtime::Model for Model {
                type Q = Const<#nq>;
                type U = Const<#n>;
                type C = Const<#nc>;
                type X = Const<#nx>;

                fn info(&self) -> &'static ModelInfo {
                    &INFO
                }

                fn dims(&self) -> Dims<Self::Q, Self::U, Self::C, Self::X> {
                    Dims { q: Const, u: Const, c: Const, x: Const }
                }

                fn param(&self, index: usize) -> f64 {
                    match index {
                        #(#param_get)*
                        _ => panic!("parameter index out of range"),
                    }
                }

                fn set_param(&mut self, index: usize, value: f64) {
                    match index {
                        #(#param_set)*
                        _ => panic!("parameter index out of range"),
                    }
                    self.refresh();
                }

                fn rates(&self, t: f64, q: &OVector<f64, Self::Q>, u: &OVector<f64, Self::U>, qdot: &mut OVector<f64, Self::Q>) {
                    #rates_body
                }

                fn mass(&self, t: f64, q: &OVector<f64, Self::Q>, m: &mut OMatrix<f64, Self::U, Self::U>) {
                    #mass_body
                }

                fn force(&self, t: f64, q: &OVector<f64, Self::Q>, u: &OVector<f64, Self::U>, f: &mut OVector<f64, Self::U>) {
                    #force_body
                }

                fn constraint_accel(
                    &self,
                    mode: usize,
                    t: f64,
                    q: &OVector<f64, Self::Q>,
                    u: &OVector<f64, Self::U>,
                    a: &mut OMatrix<f64, Self::C, Self::U>,
                    b: &mut OVector<f64, Self::C>,
                ) -> usize {
                    match mode {
                        #(#accel_arms)*
                        _ => panic!("mode index out of range"),
                    }
                }

                fn position_residual(&self, mode: usize, t: f64, q: &OVector<f64, Self::Q>, phi: &mut OVector<f64, Self::C>) -> usize {
                    match mode {
                        #(#pos_arms)*
                        _ => panic!("mode index out of range"),
                    }
                }

                fn position_jacobian(&self, mode: usize, t: f64, q: &OVector<f64, Self::Q>, jac: &mut OMatrix<f64, Self::C, Self::Q>) -> usize {
                    match mode {
                        #(#jac_arms)*
                        _ => panic!("mode index out of range"),
                    }
                }

                fn velocity_residual(
                    &self,
                    mode: usize,
                    t: f64,
                    q: &OVector<f64, Self::Q>,
                    u: &OVector<f64, Self::U>,
                    r: &mut OVector<f64, Self::C>,
                ) -> usize {
                    match mode {
                        #(#vel_arms)*
                        _ => panic!("mode index out of range"),
                    }
                }

                fn outputs(&self, t: f64, q: &OVector<f64, Self::Q>, u: &OVector<f64, Self::U>, out: &mut [f64]) {
                    debug_assert_eq!(out.len(), #n_out);
                    #out_body
                }

                fn reaction_basis(&self, mode: usize, t: f64, q: &OVector<f64, Self::Q>, u: &OVector<f64, Self::U>, h: &mut DMatrix<f64>) -> usize {
                    match mode {
                        #(#basis_arms)*
                        _ => panic!("mode index out of range"),
                    }
                }

                fn conditions(&self, mode: usize, t: f64, q: &OVector<f64, Self::Q>, u: &OVector<f64, Self::U>, x: &[f64], g: &mut [f64]) -> usize {
                    match mode {
                        #(#cond_arms)*
                        _ => panic!("mode index out of range"),
                    }
                }

                fn gaps(&self, t: f64, q: &OVector<f64, Self::Q>, g: &mut [f64]) {
                    #gaps_body
                }

                fn events(&self, t: f64, q: &OVector<f64, Self::Q>, u: &OVector<f64, Self::U>, e: &mut [f64]) {
                    #events_body
                }

                fn initial_coordinates(&self, q: &mut OVector<f64, Self::Q>) {
                    #init_q_body
                }

                fn initial_velocities(&self, t: f64, q: &OVector<f64, Self::Q>, u: &mut OVector<f64, Self::U>) {
                    #init_u_body
                }
            }
        }
    };
    let file: syn::File = syn::parse2(tokens).expect("emitted code is valid Rust syntax");
    let header = format!("// @generated by mechgen-codegen from {:?}. Do not edit.\n\n", model.path);
    Emitted { source: header + &prettyplease::unparse(&file), ops, hoisted: hoist_order.len() }
}
