//! A large function body emitted in pieces: each a method of its own, of bounded size.
//!
//! Why: LLVM's optimization of one function grows faster than its size, and a large model has
//! bodies of tens of thousands of operations (`force` of the 100-link pendulum: 35,000 lines
//! in one function; in 86 pieces its module compiles in 33 s instead of 98 s). [`Emitter::pieces`] cuts the body's shared subexpressions, in the order
//! they are computed, into runs of about [`PIECE_OPS`] operations; each run is an
//! `#[inline(never)]` method `piece_<k>` that computes its bindings and leaves the values later
//! pieces or the stores read in a local array `s` of the calling function. The calling
//! function calls the pieces in order, then stores its roots from `s`: the same operations on
//! the same values, in the same order, so the same results bit for bit.

use std::collections::{HashMap, HashSet};

use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

use super::expr::Emitter;
use super::literals::idx;
use crate::expr::{Node, NodeId, Var};

/// Operations per piece (about), by default; a body of more than twice as many is emitted in
/// pieces (BENCHMARKS.md#what-rustc-takes).
pub const PIECE_OPS: usize = 2_000;

/// The most values passed between pieces: the local array `s` is on the calling thread's
/// stack (128 KiB at most); a body that would need more is emitted whole.
pub(crate) const MAX_PASSED: usize = 16_384;

/// A body in pieces.
pub(crate) struct Pieces {
    /// The methods `piece_<k>`, for the model's inherent `impl`.
    pub(crate) methods: Vec<TokenStream>,
    /// The calling body's statements: the array `s` and the calls.
    pub(crate) calls: TokenStream,
    /// Each root's expression in the calling body (a read of `s`, or a leaf).
    pub(crate) roots: HashMap<NodeId, TokenStream>,
    /// Operations after sharing (as [`Emitter::body`] counts them).
    pub(crate) ops: usize,
}

impl Emitter<'_> {
    /// `roots` in pieces of about `piece_ops` operations, if their body has more than twice as
    /// many and reads nothing a method cannot (run-time inverses, reaction components); `first`
    /// numbers the pieces. `reads` are the inputs (`q`, `u`) the calling body has bound as
    /// slices.
    pub(crate) fn pieces(
        &self,
        roots: &[NodeId],
        piece_ops: usize,
        first: usize,
        reads: (bool, bool),
    ) -> Option<Pieces> {
        let g = self.g;
        let order = self.operands_first(roots);
        let total: usize =
            order.iter().filter(|&&id| !self.is_leaf(id)).map(|&id| g.op_count(id)).sum();
        if total <= 2 * piece_ops
            || order
                .iter()
                .any(|&id| matches!(g.node(id), Node::Var(Var::Aux(_) | Var::Reaction(_))))
        {
            return None;
        }
        let saved_before = self.saved();
        let uses = self.use_counts(&order, roots);
        let root_set: HashSet<NodeId> = roots.iter().copied().collect();
        // Bound: shared nodes, as in `body`, and every root that is not a leaf, so that the
        // calling body reads its roots from `s`. Each bound node goes to the piece being filled
        // when it is reached.
        let mut piece_of: HashMap<NodeId, usize> = HashMap::new();
        let mut bound: Vec<Vec<NodeId>> = vec![Vec::new()];
        let mut ops = 0;
        let mut run = 0;
        for &id in &order {
            if self.is_leaf(id) {
                continue;
            }
            ops += g.op_count(id);
            run += g.op_count(id);
            if uses[&id] > 1 || root_set.contains(&id) {
                piece_of.insert(id, bound.len() - 1);
                bound.last_mut().expect("one piece at least").push(id);
                if run >= piece_ops {
                    bound.push(Vec::new());
                    run = 0;
                }
            }
        }
        if bound.last().is_some_and(|b| b.is_empty()) {
            bound.pop();
        }
        // What each piece reads of the others; what is passed through `s`.
        let refs = |id: NodeId| -> Vec<NodeId> {
            let mut out = Vec::new();
            let mut stack = self.children(id);
            while let Some(c) = stack.pop() {
                if piece_of.contains_key(&c) {
                    out.push(c);
                } else if !self.is_leaf(c) {
                    stack.extend(self.children(c));
                }
            }
            out
        };
        let mut slot: HashMap<NodeId, usize> = HashMap::new();
        let mut imports: Vec<Vec<NodeId>> = vec![Vec::new(); bound.len()];
        for (k, ids) in bound.iter().enumerate() {
            let mut seen = HashSet::new();
            for &id in ids {
                for r in refs(id) {
                    if piece_of[&r] != k && seen.insert(r) {
                        imports[k].push(r);
                        let next = slot.len();
                        slot.entry(r).or_insert(next);
                    }
                }
            }
        }
        for &r in roots {
            if piece_of.contains_key(&r) {
                let next = slot.len();
                slot.entry(r).or_insert(next);
            }
        }
        if slot.len() > MAX_PASSED {
            return None;
        }
        let passed = idx(slot.len().max(1));
        let (reads_q, reads_u) = reads;
        let q_param = reads_q.then(|| quote!(q: &[f64],));
        let u_param = reads_u.then(|| quote!(u: &[f64],));
        let q_arg = reads_q.then(|| quote!(q,));
        let u_arg = reads_u.then(|| quote!(u,));
        let mut methods = Vec::new();
        let mut calls = quote!(let mut s = [0.0f64; #passed];);
        for (k, ids) in bound.iter().enumerate() {
            let name = format_ident!("piece_{}", first + k);
            // Names are local to a piece: imports first, then its own bindings.
            let mut local: HashMap<NodeId, Ident> = HashMap::new();
            let mut body = TokenStream::new();
            for &r in &imports[k] {
                let x = format_ident!("x{}", local.len());
                let j = idx(slot[&r]);
                body.extend(quote!(let #x = s[#j];));
                local.insert(r, x);
            }
            for &id in ids {
                let e = self.expr_tokens(id, &local);
                let x = format_ident!("x{}", local.len());
                body.extend(quote!(let #x = #e;));
                if let Some(&j) = slot.get(&id) {
                    let j = idx(j);
                    body.extend(quote!(s[#j] = #x;));
                }
                local.insert(id, x);
            }
            methods.push(quote! {
                #[inline(never)]
                fn #name(&self, t: f64, #q_param #u_param s: &mut [f64; #passed]) {
                    #body
                }
            });
            calls.extend(quote!(self.#name(t, #q_arg #u_arg &mut s);));
        }
        let roots = roots
            .iter()
            .map(|&r| {
                let e = match slot.get(&r) {
                    Some(&j) => {
                        let j = idx(j);
                        quote!(s[#j])
                    }
                    None => self.expr_tokens(r, &HashMap::new()),
                };
                (r, e)
            })
            .collect();
        let saved = self.saved() - saved_before;
        Some(Pieces { methods, calls, roots, ops: ops - saved })
    }
}
