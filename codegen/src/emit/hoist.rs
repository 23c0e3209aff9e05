//! Hoisting: maximal subexpressions that depend on parameters only are computed once per
//! parameter set by `Model::refresh` into `self.k`, instead of on every call; so are the
//! parameter-only parts of per-call products ([`ParamProducts`], found during emission).

use std::collections::{HashMap, HashSet};

use proc_macro2::{Ident, TokenStream};
use quote::quote;

use super::expr::{Emitter, ParamAccess, ParamProducts};
use super::literals::idx;
use crate::derive::ModeRows;
use crate::expr::{Graph, Node, NodeId};
use crate::model::ModelDef;

/// The hoisted nodes, in the order of `self.k`.
pub(crate) struct Hoisted {
    /// Hoisted node → index into `self.k`.
    pub(crate) index: HashMap<NodeId, usize>,
    pub(crate) order: Vec<NodeId>,
}

impl Hoisted {
    pub(crate) fn len(&self) -> usize {
        self.order.len()
    }
}

/// Every root of the per-call functions. Their order fixes the order of `self.k`, so it is part
/// of the generated source.
pub(crate) fn per_call_roots(model: &ModelDef, modes: &[ModeRows]) -> Vec<NodeId> {
    // The invariants first: the search pops roots from the end, so their parameter-only parts
    // that nothing else has (usually none: an invariant such as the energy is mostly an output
    // too) come last in `self.k`, and declaring one leaves the other slots where they were.
    let mut roots: Vec<NodeId> = model.invariants.iter().map(|i| i.expr).collect();
    roots.extend(&model.rates);
    roots.extend(model.mass.iter().flatten());
    roots.extend(&model.force);
    for m in modes {
        roots.extend(m.a.iter().flatten());
        roots.extend(&m.b);
        roots.extend(&m.vf);
        roots.extend(&m.phi);
        roots.extend(m.phi_q.iter().flatten());
        roots.extend(m.h.iter().flatten());
        roots.extend(m.conditions.iter().map(|c| c.1));
        if let Some(r) = &m.kernel {
            roots.extend(r.g.iter().flatten());
            roots.extend(&r.c);
            roots.extend(&r.a_free);
            roots.extend(r.k.iter().flatten());
            roots.extend(&r.pivots);
        }
    }
    roots.extend(model.outputs.iter().map(|(_, x)| *x));
    roots.extend(&model.initial_u);
    roots.extend(model.contacts.iter().filter_map(|c| c.gap));
    roots.extend(model.contacts.iter().filter_map(|c| c.gap_rate));
    roots.extend(model.events.iter().map(|e| e.expr));
    // The matrices inverted at run time are evaluated per call too.
    for block in model.graph.inverses() {
        roots.extend(block.matrix.iter().flatten());
    }
    roots
}

/// The maximal parameter-only subexpressions of `roots`: the search stops at the first such node
/// on every path from a root. Bare parameters and constants stay where they are; a `self.k`
/// slot would not save anything.
pub(crate) fn hoist(g: &Graph, roots: &[NodeId]) -> Hoisted {
    let mut index: HashMap<NodeId, usize> = HashMap::new();
    let mut order: Vec<NodeId> = Vec::new();
    let mut seen = HashSet::new();
    let mut stack = roots.to_vec();
    while let Some(id) = stack.pop() {
        if !seen.insert(id) {
            continue;
        }
        let leaf = matches!(g.node(id), Node::Const(_) | Node::Var(_));
        if leaf {
            continue;
        }
        if g.depends(id).params_only() {
            index.insert(id, order.len());
            order.push(id);
            continue;
        }
        stack.extend(g.children(id));
    }
    Hoisted { index, order }
}

/// `fn refresh(&mut self)`, which computes the hoisted values from `self.p`, then the
/// parameter-only parts of per-call products from them.
pub(crate) fn refresh_fn(
    g: &Graph,
    params: &[Ident],
    hoisted: &Hoisted,
    products: &ParamProducts,
) -> TokenStream {
    // Inside `refresh` nothing is hoisted yet: its expressions are written out in full.
    let nothing_hoisted = HashMap::new();
    let emitter = Emitter {
        g,
        params,
        hoisted: &nothing_hoisted,
        access: ParamAccess::LocalP,
        products: None,
    };
    let body = emitter.body(&hoisted.order);
    let lets = &body.lets;
    let values = hoisted.order.iter().map(|r| &body.roots[r]);
    let nk = idx(hoisted.len());
    if products.len() == 0 {
        return quote! {
            fn refresh(&mut self) {
                let p = &self.p;
                #(#lets)*
                let k: [f64; #nk] = [#(#values),*];
                self.k = k;
            }
        };
    }
    // The parts are products of hoisted values (`self.k[i]`) and parameters.
    let from_hoisted =
        Emitter { g, params, hoisted: &hoisted.index, access: ParamAccess::LocalP, products: None };
    let parts = products.slots().map(|(slot, coef, factors)| {
        let (slot, value) = (idx(slot), from_hoisted.product_expr(coef, factors));
        quote!(self.k[#slot] = #value;)
    });
    quote! {
        fn refresh(&mut self) {
            let p = &self.p;
            #(#lets)*
            let k: [f64; #nk] = [#(#values),*];
            self.k[..#nk].copy_from_slice(&k);
            #(#parts)*
        }
    }
}
