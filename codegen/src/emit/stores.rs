//! Stores into a generated function's output buffers, and the function body that computes them.

use proc_macro2::TokenStream;
use quote::quote;

use super::expr::Emitter;
use super::{idx, lit};
use crate::expr::{Graph, NodeId};

/// The stores of one function body: `(target, value)` pairs, zero fills, symmetric mirrors.
#[derive(Default)]
pub(super) struct Stores {
    entries: Vec<(TokenStream, NodeId)>,
    fills: Vec<TokenStream>,
    mirrors: Vec<TokenStream>,
    /// A boolean of the generated function under which [`Stores::matrix`] zeroes the
    /// structural zeros (`zero_fill` of `mass_filling`, `constraint_accel_filling`); `None`:
    /// always.
    fill_guard: Option<TokenStream>,
}

impl Stores {
    /// Stores whose matrix fills run only when the generated boolean `guard` is true.
    pub(super) fn guarded(guard: TokenStream) -> Stores {
        Stores { fill_guard: Some(guard), ..Stores::default() }
    }

    /// Stores `xs` into `target[i]`; constants are filled, never computed.
    pub(super) fn vector(&mut self, g: &Graph, target: TokenStream, xs: &[NodeId]) {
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

    /// Stores `xs` into `target[slots[k]]` (`slots` a table of the generated code, so that one
    /// body serves two layouts); every entry is written, structural zeros as `0.0`.
    pub(super) fn slots(
        &mut self,
        g: &Graph,
        target: TokenStream,
        slots: TokenStream,
        xs: &[NodeId],
    ) {
        for (k, &x) in xs.iter().enumerate() {
            let k = idx(k);
            match g.as_const(x) {
                Some(c) => {
                    let c = lit(c);
                    self.fills.push(quote!(#target[#slots[#k]] = #c;));
                }
                None => self.entries.push((quote!(#target[#slots[#k]]), x)),
            }
        }
    }

    /// Rows of a matrix; with `symmetric`, only the upper triangle is computed.
    pub(super) fn matrix(
        &mut self,
        g: &Graph,
        target: TokenStream,
        rows: &[Vec<NodeId>],
        symmetric: bool,
    ) {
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
        // One fill of the used block rather than a store per structural zero.
        if zeros > 0 && m > 0 {
            let (m, cols) = (idx(m), idx(cols));
            let fill = quote!(#target.view_mut((0, 0), (#m, #cols)).fill(0.0););
            self.fills.push(match &self.fill_guard {
                Some(guard) => quote!(if #guard { #fill }),
                None => fill,
            });
        }
    }
}

impl Stores {
    /// Stores the structurally nonzero entries of `rows` into the local array `target[i][j]`
    /// (declared zero-filled by the caller); with `symmetric`, only the lower triangle is
    /// computed and mirrored.
    pub(super) fn array2(
        &mut self,
        g: &Graph,
        target: TokenStream,
        rows: &[Vec<NodeId>],
        symmetric: bool,
    ) {
        for (i, r) in rows.iter().enumerate() {
            for (j, &x) in r.iter().enumerate() {
                if g.is_zero(x) || (symmetric && j > i) {
                    continue;
                }
                let (ti, tj) = (idx(i), idx(j));
                match g.as_const(x) {
                    Some(c) => {
                        let c = lit(c);
                        self.fills.push(quote!(#target[#ti][#tj] = #c;));
                    }
                    None => self.entries.push((quote!(#target[#ti][#tj]), x)),
                }
                if symmetric && j < i {
                    self.mirrors.push(quote!(#target[#tj][#ti] = #target[#ti][#tj];));
                }
            }
        }
    }
}

/// Turns `Stores` into per-call function bodies, and counts their operations for reports.
pub(super) struct BodyWriter<'a> {
    pub(super) call: &'a Emitter<'a>,
    /// Operations in all bodies written so far.
    pub(super) ops: usize,
}

impl BodyWriter<'_> {
    /// One body shares subexpressions across all its stores (for example `A` and `b` of a mode):
    /// bindings first, then fills, computed stores and mirrors.
    pub(super) fn write(&mut self, stores: Stores) -> TokenStream {
        let roots: Vec<NodeId> = stores.entries.iter().map(|e| e.1).collect();
        let prelude = self.inverses_prelude(&roots);
        let body = self.stores_body(&stores);
        quote! { #prelude #body }
    }

    /// The statements of `stores` (bindings, fills, computed stores, mirrors), without the
    /// run-time inverses they read.
    fn stores_body(&mut self, stores: &Stores) -> TokenStream {
        let roots: Vec<NodeId> = stores.entries.iter().map(|e| e.1).collect();
        let body = self.call.body(&roots);
        self.ops += body.ops;
        let lets = &body.lets;
        let fills = &stores.fills;
        let assigns = stores.entries.iter().map(|(target, x)| {
            let e = &body.roots[x];
            quote!(#target = #e;)
        });
        let mirrors = &stores.mirrors;
        quote! { #(#lets)* #(#fills)* #(#assigns)* #(#mirrors)* }
    }

    /// `let auxB = inverse(M_B);` for every matrix inverted at run time that `roots` read
    /// (directly, or through the entries of another such matrix), in registration order.
    fn inverses_prelude(&mut self, roots: &[NodeId]) -> TokenStream {
        let g = self.call.g;
        let blocks_read = |nodes: &[NodeId]| -> Vec<usize> {
            let mut bs: Vec<usize> = g
                .topo_order(nodes)
                .into_iter()
                .filter_map(|id| match g.node(id) {
                    crate::expr::Node::Var(crate::expr::Var::Aux(k)) => Some(g.inverse_of(*k).1),
                    _ => None,
                })
                .collect();
            bs.sort_unstable();
            bs.dedup();
            bs
        };
        let mut needed = blocks_read(roots);
        let mut k = 0;
        while k < needed.len() {
            let entries: Vec<NodeId> =
                g.inverses()[needed[k]].matrix.iter().flatten().copied().collect();
            for b in blocks_read(&entries) {
                if !needed.contains(&b) {
                    needed.push(b);
                }
            }
            k += 1;
        }
        needed.sort_unstable();
        let mut out = TokenStream::new();
        for b in needed {
            let block = &g.inverses()[b];
            let n = idx(block.matrix.len());
            let mut s = Stores::default();
            s.array2(g, quote!(m), &block.matrix, false);
            let body = self.stores_body(&s);
            let name = quote::format_ident!("aux{}", b);
            out.extend(quote! {
                let #name = {
                    let mut m = [[0.0f64; #n]; #n];
                    #body
                    ::mechgen_runtime::linalg::inverse::<#n>(&m)
                };
            });
        }
        out
    }

    /// The body of a function that stores `xs` into the vector `target`.
    pub(super) fn vector(&mut self, target: TokenStream, xs: &[NodeId]) -> TokenStream {
        let mut s = Stores::default();
        s.vector(self.call.g, target, xs);
        self.write(s)
    }

    /// The body of a function that stores `rows` into the matrix `target`.
    pub(super) fn matrix(
        &mut self,
        target: TokenStream,
        rows: &[Vec<NodeId>],
        symmetric: bool,
    ) -> TokenStream {
        let mut s = Stores::default();
        s.matrix(self.call.g, target, rows, symmetric);
        self.write(s)
    }
}
