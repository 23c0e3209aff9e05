//! Stores into a generated function's output buffers, and the function body that computes them.

use proc_macro2::TokenStream;
use quote::quote;

use super::expr::Emitter;
use super::literals::{idx, lit};
use crate::expr::{Graph, NodeId};

/// The stores of one function body: `(target, value)` pairs, zero fills, constants, symmetric
/// mirrors, and the bindings of the function's output buffers.
#[derive(Default)]
pub(crate) struct Stores {
    entries: Vec<(TokenStream, NodeId)>,
    /// Zero fills of a matrix, through its own methods (before the bindings).
    fills: Vec<TokenStream>,
    /// Constant entries and mirrors of computed ones (after the computed stores).
    mirrors: Vec<TokenStream>,
    /// A boolean of the generated function under which [`Stores::matrix`] zeroes the
    /// structural zeros (`zero_fill` of `mass_filling`, `constraint_accel_filling`); `None`:
    /// always.
    fill_guard: Option<TokenStream>,
    /// `let out = entries_mut(out, len);` for each output buffer of the function
    /// (`mechgen_runtime::__private::entries`: one bounds check for the body, not one per store), and
    /// the names so bound.
    bindings: Vec<TokenStream>,
    outputs: Vec<String>,
}

impl Stores {
    /// Stores whose matrix fills run only when the generated boolean `guard` is true.
    pub(crate) fn guarded(guard: TokenStream) -> Stores {
        Stores { fill_guard: Some(guard), ..Stores::default() }
    }

    /// Names of the output buffers bound by [`Stores::bind`] (not bound again as inputs).
    pub(crate) fn outputs(&self) -> &[String] {
        &self.outputs
    }

    /// Binds the output buffer `target` (a parameter of the generated function: a slice, or a
    /// matrix or vector of contiguous storage) to its first `len` entries.
    fn bind(&mut self, target: &TokenStream, len: usize) {
        let name = target.to_string();
        if len == 0 || self.outputs.contains(&name) {
            return;
        }
        let len = idx(len);
        self.bindings
            .push(quote!(let #target = ::mechgen_runtime::__private::entries_mut(#target, #len);));
        self.outputs.push(name);
    }

    /// Stores `xs` into `target[i]`; constants are filled, never computed. For a local array
    /// of the body; [`Stores::output`] for a buffer the function was given.
    pub(crate) fn vector(&mut self, g: &Graph, target: TokenStream, xs: &[NodeId]) {
        for (i, &x) in xs.iter().enumerate() {
            let i = idx(i);
            match g.as_const(x) {
                Some(c) => {
                    let c = lit(c);
                    self.mirrors.push(quote!(#target[#i] = #c;));
                }
                None => self.entries.push((quote!(#target[#i]), x)),
            }
        }
    }

    /// [`Stores::vector`] into the output buffer `target`, bound to its first `xs.len()` entries.
    pub(crate) fn output(&mut self, g: &Graph, target: TokenStream, xs: &[NodeId]) {
        self.bind(&target, xs.len());
        self.vector(g, target, xs);
    }

    /// Stores `xs` into `target[slots[k]]` (`slots` a table of the generated code, so that one
    /// body serves two layouts); every entry is written, structural zeros as `0.0`.
    pub(crate) fn slots(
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
                    self.mirrors.push(quote!(#target[#slots[#k]] = #c;));
                }
                None => self.entries.push((quote!(#target[#slots[#k]]), x)),
            }
        }
    }

    /// Rows of the output matrix `target`; with `symmetric`, only the upper triangle is
    /// computed. With `stride` (the rows of its storage, known at build time) the entries are
    /// stored at their column-major offsets into its bound storage; without, by `(i, j)`.
    pub(crate) fn matrix(
        &mut self,
        g: &Graph,
        target: TokenStream,
        rows: &[Vec<NodeId>],
        symmetric: bool,
        stride: Option<usize>,
    ) {
        let (m, cols) = (rows.len(), rows.first().map_or(0, |r| r.len()));
        let at = |i: usize, j: usize| match stride {
            Some(s) => {
                let k = idx(i + j * s);
                quote!(#target[#k])
            }
            None => {
                let (ti, tj) = (idx(i), idx(j));
                quote!(#target[(#ti, #tj)])
            }
        };
        let mut zeros = 0;
        let mut len = 0;
        for (i, r) in rows.iter().enumerate() {
            for (j, &x) in r.iter().enumerate() {
                if g.is_zero(x) {
                    zeros += 1;
                    continue;
                }
                if symmetric && j < i {
                    continue;
                }
                let (here, there) = (at(i, j), at(j, i));
                len = len.max(i + j * stride.unwrap_or(0) + 1);
                match g.as_const(x) {
                    Some(c) => {
                        let c = lit(c);
                        self.mirrors.push(quote!(#here = #c;));
                    }
                    None => self.entries.push((here.clone(), x)),
                }
                if symmetric && j > i {
                    len = len.max(j + i * stride.unwrap_or(0) + 1);
                    self.mirrors.push(quote!(#there = #here;));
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
        if stride.is_some() {
            self.bind(&target, len);
        }
    }
}

impl Stores {
    /// Stores the structurally nonzero entries of `rows` into the local array `target[i][j]`
    /// (declared zero-filled by the caller); with `symmetric`, only the lower triangle is
    /// computed and mirrored.
    pub(crate) fn array2(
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

/// The statements of `stores`: `lets`, fills, bindings, computed stores (each root's expression
/// in `roots`), mirrors.
fn stores_statements(
    stores: &Stores,
    lets: &[TokenStream],
    roots: &std::collections::HashMap<NodeId, TokenStream>,
) -> TokenStream {
    let fills = &stores.fills;
    let bindings = &stores.bindings;
    let assigns = stores.entries.iter().map(|(target, x)| {
        let e = &roots[x];
        quote!(#target = #e;)
    });
    let mirrors = &stores.mirrors;
    quote! { #(#lets)* #(#fills)* #(#bindings)* #(#assigns)* #(#mirrors)* }
}

/// Turns `Stores` into per-call function bodies, and counts their operations for reports.
pub(crate) struct BodyWriter<'a> {
    pub(crate) call: &'a Emitter<'a>,
    /// Coordinates and velocities of the model: the lengths of `q` and `u`.
    pub(crate) dims: (usize, usize),
    /// Operations per piece of a large body, and the methods of the bodies written in pieces
    /// so far ([`Emitter::pieces`]).
    pub(crate) piece_ops: usize,
    pub(crate) pieces: Vec<TokenStream>,
    /// Operations in all bodies written so far.
    pub(crate) ops: usize,
}

impl BodyWriter<'_> {
    /// One body shares subexpressions across all its stores (for example `A` and `b` of a mode):
    /// the inputs it reads bound to slices, the run-time inverses it reads, its `let` bindings,
    /// then fills, computed stores and mirrors.
    ///
    /// A large body without run-time inverses is computed in pieces ([`Emitter::pieces`]), whose
    /// methods go to [`BodyWriter::pieces`].
    pub(crate) fn write(&mut self, stores: Stores) -> TokenStream {
        let roots: Vec<NodeId> = stores.entries.iter().map(|e| e.1).collect();
        let (prelude, inverse_entries) = self.inverses_prelude(&roots);
        let (inputs, reads) = self.input_bindings(&[&roots, &inverse_entries], stores.outputs());
        if prelude.is_empty() {
            if let Some(p) = self.call.pieces(&roots, self.piece_ops, self.pieces.len(), reads) {
                self.ops += p.ops;
                self.pieces.extend(p.methods);
                let calls = p.calls;
                let body = stores_statements(&stores, &[], &p.roots);
                return quote! { #inputs #calls #body };
            }
        }
        let body = self.stores_body(&stores);
        quote! { #inputs #prelude #body }
    }

    /// `let q = entries(q, nq);` and `let u = entries(u, n);` for the coordinates and velocities
    /// that `roots` read (not for a name the body writes): one bounds check for the body, not
    /// one per read.
    fn input_bindings(
        &self,
        roots: &[&[NodeId]],
        outputs: &[String],
    ) -> (TokenStream, (bool, bool)) {
        let g = self.call.g;
        let all: Vec<NodeId> = roots.iter().flat_map(|r| r.iter().copied()).collect();
        let (mut reads_q, mut reads_u) = (false, false);
        for id in g.topo_order(&all) {
            match g.node(id) {
                crate::expr::Node::Var(crate::expr::Var::Q(_)) => reads_q = true,
                crate::expr::Node::Var(crate::expr::Var::U(_)) => reads_u = true,
                _ => {}
            }
        }
        let (nq, n) = self.dims;
        let mut out = TokenStream::new();
        let mut bound = [false; 2];
        for (k, (reads, name, len)) in
            [(reads_q, "q", nq), (reads_u, "u", n)].into_iter().enumerate()
        {
            if reads && len > 0 && !outputs.iter().any(|o| o == name) {
                let (name, len) = (quote::format_ident!("{}", name), idx(len));
                out.extend(quote!(let #name = ::mechgen_runtime::__private::entries(#name, #len);));
                bound[k] = true;
            }
        }
        (out, (bound[0], bound[1]))
    }

    /// The statements of `stores` (bindings, fills, computed stores, mirrors), without the
    /// run-time inverses they read.
    fn stores_body(&mut self, stores: &Stores) -> TokenStream {
        let roots: Vec<NodeId> = stores.entries.iter().map(|e| e.1).collect();
        let body = self.call.body(&roots);
        self.ops += body.ops;
        stores_statements(stores, &body.lets, &body.roots)
    }

    /// `let auxB = inverse(M_B);` for every matrix inverted at run time that `roots` read
    /// (directly, or through the entries of another such matrix), in registration order; and
    /// the entries of those matrices.
    fn inverses_prelude(&mut self, roots: &[NodeId]) -> (TokenStream, Vec<NodeId>) {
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
        let mut entries = Vec::new();
        for b in needed {
            let block = &g.inverses()[b];
            entries.extend(block.matrix.iter().flatten().copied());
            let n = idx(block.matrix.len());
            let mut s = Stores::default();
            s.array2(g, quote!(m), &block.matrix, false);
            let body = self.stores_body(&s);
            let name = quote::format_ident!("aux{}", b);
            out.extend(quote! {
                let #name = {
                    let mut m = [[0.0f64; #n]; #n];
                    #body
                    ::mechgen_runtime::__private::inverse::<#n>(&m)
                };
            });
        }
        (out, entries)
    }

    /// The body of a function that stores `xs` into its output vector `target`.
    pub(crate) fn vector(&mut self, target: TokenStream, xs: &[NodeId]) -> TokenStream {
        let mut s = Stores::default();
        s.output(self.call.g, target, xs);
        self.write(s)
    }

    /// The body of a function that stores `rows` into its output matrix `target`
    /// ([`Stores::matrix`]).
    pub(crate) fn matrix(
        &mut self,
        target: TokenStream,
        rows: &[Vec<NodeId>],
        symmetric: bool,
        stride: Option<usize>,
    ) -> TokenStream {
        let mut s = Stores::default();
        s.matrix(self.call.g, target, rows, symmetric, stride);
        self.write(s)
    }
}
