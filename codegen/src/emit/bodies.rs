//! The bodies of the generated `mechgen_runtime::Model` methods.

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::expr::Emitter;
use super::literals::idx;
use super::stores::{BodyWriter, Stores};
use crate::check::RankDecision;
use crate::derive::ModeRows;
use crate::expr::NodeId;
use crate::model::ir::ContactDef;
use crate::model::ModelDef;

/// One body per generated method. The per-mode methods are a `match` over the modes, each arm
/// computing only that mode's rows and returning their count.
pub(crate) struct MethodBodies {
    pub(crate) rates: TokenStream,
    pub(crate) mass: TokenStream,
    /// The diagonal of a diagonal `M` (`None` otherwise: the trait's default applies).
    pub(crate) diagonal_mass: Option<TokenStream>,
    pub(crate) force: TokenStream,
    pub(crate) constraint_accel: TokenStream,
    /// `None` when no mode has blocks (the trait's default, `None`, then applies).
    pub(crate) constraint_accel_packed: Option<TokenStream>,
    /// The inherent functions behind the arms of both, one per mode with blocks
    /// ([`accel_rows`]), and the pieces of the large bodies (`Emitter::pieces`); the tables of
    /// slots of the former (module items).
    pub(crate) accel_rows: TokenStream,
    pub(crate) slot_tables: TokenStream,
    pub(crate) position_residual: TokenStream,
    pub(crate) position_jacobian: TokenStream,
    pub(crate) velocity_residual: TokenStream,
    pub(crate) outputs: TokenStream,
    pub(crate) reaction_basis: TokenStream,
    pub(crate) conditions: TokenStream,
    pub(crate) gaps: TokenStream,
    pub(crate) gap_rates: TokenStream,
    pub(crate) events: TokenStream,
    pub(crate) invariants: TokenStream,
    pub(crate) initial_coordinates: TokenStream,
    pub(crate) initial_velocities: TokenStream,
    /// `None` when no mode has a reaction kernel (the trait's default, `None`, then applies).
    pub(crate) kernel_accel: Option<TokenStream>,
}

/// The `match` arms of the per-mode methods, one per mode in each.
#[derive(Default)]
struct ModeArms {
    constraint_accel: Vec<TokenStream>,
    constraint_accel_packed: Vec<TokenStream>,
    accel_rows: Vec<TokenStream>,
    slot_tables: Vec<TokenStream>,
    position_residual: Vec<TokenStream>,
    position_jacobian: Vec<TokenStream>,
    velocity_residual: Vec<TokenStream>,
    reaction_basis: Vec<TokenStream>,
    conditions: Vec<TokenStream>,
    kernel_accel: Vec<TokenStream>,
}

/// The method bodies, and the operations per call in them (for reports).
pub(crate) fn method_bodies(
    model: &ModelDef,
    modes: &[ModeRows],
    decisions: &[Option<RankDecision>],
    call: &Emitter,
    piece_ops: usize,
) -> (MethodBodies, usize) {
    let dims = (model.coordinates.len(), model.velocities.len());
    let mut w = BodyWriter { call, dims, piece_ops, pieces: Vec::new(), ops: 0 };
    let rates = w.vector(quote!(qdot), &model.rates);
    let force = w.vector(quote!(f), &model.force);
    let outputs = w.vector(quote!(out), &model.outputs.iter().map(|(_, x)| *x).collect::<Vec<_>>());
    let initial_velocities = w.vector(quote!(u), &model.initial_u);
    // `mass` and `constraint_accel` zero their structural zeros only when `zero_fill` (the
    // trait's `mass`, `constraint_accel`), not for the `*_nonzeros` variants.
    let mut s = Stores::guarded(quote!(zero_fill));
    s.matrix(w.call.g, quote!(m), &model.mass, true, Some(model.velocities.len()));
    let mass = w.write(s);
    let diagonal_mass = model.mass_is_diagonal().then(|| {
        let diag: Vec<NodeId> = model.mass.iter().enumerate().map(|(i, row)| row[i]).collect();
        w.vector(quote!(d), &diag)
    });
    let arms = mode_arms(&mut w, model, modes, decisions);
    let gaps = gaps_body(&mut w, model, quote!(gap), quote!(g), |c| c.gap);
    let gap_rates = gaps_body(&mut w, model, quote!(rate), quote!(out), |c| c.gap_rate);
    let events = w.vector(quote!(e), &model.events.iter().map(|e| e.expr).collect::<Vec<_>>());
    let invariants =
        w.vector(quote!(out), &model.invariants.iter().map(|i| i.expr).collect::<Vec<_>>());
    let bodies = MethodBodies {
        rates,
        mass,
        diagonal_mass,
        force,
        constraint_accel: mode_match(&arms.constraint_accel),
        constraint_accel_packed: modes
            .iter()
            .any(|m| !m.solved_blocks().is_empty())
            .then(|| mode_match(&arms.constraint_accel_packed)),
        accel_rows: arms.accel_rows.into_iter().chain(w.pieces.drain(..)).collect(),
        slot_tables: arms.slot_tables.into_iter().collect(),
        position_residual: mode_match(&arms.position_residual),
        position_jacobian: mode_match(&arms.position_jacobian),
        velocity_residual: mode_match(&arms.velocity_residual),
        outputs,
        reaction_basis: mode_match(&arms.reaction_basis),
        conditions: mode_match(&arms.conditions),
        gaps,
        gap_rates,
        events,
        invariants,
        initial_coordinates: initial_coordinates_body(call, model),
        initial_velocities,
        kernel_accel: modes
            .iter()
            .any(|m| m.kernel.is_some())
            .then(|| mode_match(&arms.kernel_accel)),
    };
    (bodies, w.ops)
}

fn mode_match(arms: &[TokenStream]) -> TokenStream {
    quote! {
        match mode {
            #(#arms)*
            _ => panic!("mode index out of range"),
        }
    }
}

/// Each arm stores the mode's rows and evaluates to how many it stored.
fn mode_arms(
    w: &mut BodyWriter,
    model: &ModelDef,
    modes: &[ModeRows],
    decisions: &[Option<RankDecision>],
) -> ModeArms {
    let mut arms = ModeArms::default();
    let nc = modes.iter().map(|m| m.b.len()).max().unwrap_or(0).max(1);
    for (mode, m) in modes.iter().enumerate() {
        let k = idx(mode);
        let rows = idx(m.b.len());
        if m.solved_blocks().is_empty() {
            let mut s = Stores::guarded(quote!(zero_fill));
            s.matrix(w.call.g, quote!(a), &m.a, false, Some(nc));
            s.output(w.call.g, quote!(b), &m.b);
            let body = w.write(s);
            arms.constraint_accel.push(quote!(#k => { #body #rows }));
            arms.constraint_accel_packed.push(quote!(#k => None,));
        } else {
            accel_rows(w, &mut arms, mode, m, (nc, model.velocities.len()));
        }
        let prow = idx(m.phi.len());
        let body = w.vector(quote!(phi), &m.phi);
        arms.position_residual.push(quote!(#k => { #body #prow }));
        let body = w.matrix(quote!(jac), &m.phi_q, false, Some(nc));
        arms.position_jacobian.push(quote!(#k => { #body #prow }));
        let body = w.vector(quote!(r), &m.vf);
        arms.velocity_residual.push(quote!(#k => { #body #rows }));
        let cols = idx(m.h.first().map_or(0, |r| r.len()));
        // A mode without reactions stores nothing, not even a zero fill.
        let body = if m.h.first().is_some_and(|r| !r.is_empty()) {
            // `h` may have more rows than `n` (the caller's buffer): stored by `(i, j)`.
            w.matrix(quote!(h), &m.h, false, None)
        } else {
            w.write(Stores::default())
        };
        arms.reaction_basis.push(quote!(#k => { #body #cols }));
        let conds: Vec<NodeId> = m.conditions.iter().map(|c| c.1).collect();
        let ncond = idx(conds.len());
        let body = w.vector(quote!(g), &conds);
        arms.conditions.push(quote!(#k => { #body #ncond }));
        let body = kernel_arm(w, m, decisions.get(mode).and_then(|d| d.as_ref()));
        arms.kernel_accel.push(quote!(#k => #body,));
    }
    arms
}

/// `A` and `b` of a mode with blocks: one body, `accel_rows_<mode>`, that stores the entries
/// of `A` over the blocks' row patterns (`packed_slots`) through a table of slots, and `b`.
/// `constraint_accel_packed` calls it with the identity table, into the packed storage the
/// block solve reads; `constraint_accel` with the entries' offsets in the column-major matrix
/// (`nc` rows, after zeroing the rows when asked to). One body for both layouts keeps the
/// generated code, and `rustc`'s time, at one copy of the rows; not inlined into either caller,
/// for the same reason.
fn accel_rows(
    w: &mut BodyWriter,
    arms: &mut ModeArms,
    mode: usize,
    m: &ModeRows,
    (nc, n): (usize, usize),
) {
    let g = w.call.g;
    let (k, rows) = (idx(mode), idx(m.b.len()));
    let (slots, offsets) = packed_slots(m, nc);
    let len = idx(slots.len());
    let mut s = Stores::default();
    s.slots(g, quote!(a), quote!(at), &slots);
    s.output(g, quote!(b), &m.b);
    let body = w.write(s);
    let f = format_ident!("accel_rows_{}", mode);
    let (dense, packed) = (format_ident!("ACCEL_AT_{}", mode), format_ident!("PACKED_AT_{}", mode));
    let offsets = offsets.into_iter().map(idx);
    arms.accel_rows.push(quote! {
        #[inline(never)]
        #[allow(clippy::too_many_arguments)]
        fn #f(
            &self,
            t: f64,
            q: &OVector<f64, <Self as ::mechgen_runtime::Model>::Q>,
            u: &OVector<f64, <Self as ::mechgen_runtime::Model>::U>,
            a: &mut [f64],
            at: &[usize; #len],
            b: &mut OVector<f64, <Self as ::mechgen_runtime::Model>::C>,
        ) {
            #body
        }
    });
    arms.slot_tables.push(quote! {
        static #dense: [usize; #len] = [#(#offsets),*];
        static #packed: [usize; #len] = ::mechgen_runtime::__private::identity_slots::<#len>();
    });
    let fill = m.a.iter().flatten().any(|&x| g.is_zero(x)).then(|| {
        let n = idx(n);
        quote!(if zero_fill { a.view_mut((0, 0), (#rows, #n)).fill(0.0); })
    });
    arms.constraint_accel.push(quote! {
        #k => {
            #fill
            self.#f(t, q, u, a.as_mut_slice(), &#dense, b);
            #rows
        }
    });
    arms.constraint_accel_packed.push(quote! {
        #k => {
            self.#f(t, q, u, a, &#packed, b);
            Some(#rows)
        }
    });
}

/// The entries of `A` of a mode over its blocks' row patterns, block after block and row after
/// row (the layout of `Model::constraint_accel_packed`), and each one's offset in the
/// column-major matrix of `nc` rows.
fn packed_slots(m: &ModeRows, nc: usize) -> (Vec<NodeId>, Vec<usize>) {
    let mut slots = Vec::new();
    let mut offsets = Vec::new();
    for block in m.solved_blocks() {
        for (bi, &i) in block.rows.iter().enumerate() {
            for &j in block.row_pattern(bi) {
                slots.push(m.a[i][j]);
                offsets.push(i + j * nc);
            }
        }
    }
    (slots, offsets)
}

/// `u̇` and `A'λ` of one mode from its reaction kernel: `G`, `c`, `a = M⁻¹F`, the nonzeros of
/// `K = M⁻¹A'` and `A` in local arrays (one body, shared subexpressions), the run-time rank
/// decision in `solve_kernel::<R>` (`solve_kernel_expecting` with the mode's `decision` at the
/// initial state, when there is one), then `u̇ = a + K λ` and `A'λ` over the nonzeros only.
/// A mode with blocks ([`ModeRows::solved_blocks`]) has each block's `G` and `c` in arrays of
/// the block's size, solved one after the other ([`kernel_solve_in_blocks`]).
fn kernel_arm(w: &mut BodyWriter, m: &ModeRows, decision: Option<&RankDecision>) -> TokenStream {
    let Some(r) = &m.kernel else { return quote!(None) };
    let g = w.call.g;
    let (rows, n) = (m.b.len(), r.a_free.len());
    let blocks = m.solved_blocks();
    let mut s = Stores::default();
    s.vector(g, quote!(af), &r.a_free);
    s.vector(g, quote!(mp), &r.pivots);
    let mut arrays = Vec::new();
    if rows > 0 {
        if blocks.is_empty() {
            s.array2(g, quote!(gm), &r.g, true);
            s.vector(g, quote!(c), &r.c);
            let tr = idx(rows);
            arrays.push(quote!(let mut gm = [[0.0f64; #tr]; #tr]; let mut c = [0.0f64; #tr];));
        }
        for (k, block) in blocks.iter().enumerate() {
            let (gk, ck, tb) =
                (format_ident!("g{}", k), format_ident!("c{}", k), idx(block.rows.len()));
            let sub: Vec<Vec<NodeId>> = block
                .rows
                .iter()
                .map(|&i| block.rows.iter().map(|&j| r.g[i][j]).collect())
                .collect();
            let c: Vec<NodeId> = block.rows.iter().map(|&i| r.c[i]).collect();
            s.array2(g, quote!(#gk), &sub, true);
            s.vector(g, quote!(#ck), &c);
            arrays.push(quote!(let mut #gk = [[0.0f64; #tb]; #tb]; let mut #ck = [0.0f64; #tb];));
        }
        s.array2(g, quote!(km), &r.k, false);
        s.array2(g, quote!(am), &m.a, false);
    }
    let body = w.write(s);
    let (tr, tn) = (idx(rows), idx(n));
    let np = idx(r.pivots.len());
    let mass_check = quote! {
        if !mp.iter().all(|&x| x > 0.0) {
            return Some(Err(::mechgen_runtime::reaction::ReactionError::MassNotPositiveDefinite));
        }
    };
    let (solve, order) = if blocks.is_empty() {
        let expected = expected_decision(rows, decision.map(|d| (d.rank, d.order.as_deref())));
        // The decision at the initial state, expected along the motion (`solve_kernel_expecting`).
        let solve = match expected {
            Some((order, rank)) => {
                let (order, rank) = (order.iter().map(|&o| idx(o)), idx(rank));
                quote!(match ::mechgen_runtime::__private::solve_kernel_expecting::<#tr>(&gm, &c, ctx, &[#(#order),*], #rank) {
                    Ok(solved) => solved,
                    Err(e) => return Some(Err(e)),
                })
            }
            _ => quote!(match ::mechgen_runtime::__private::solve_kernel::<#tr>(&gm, &c, ctx) {
                Ok(solved) => solved,
                Err(e) => return Some(Err(e)),
            }),
        };
        (solve, arrival_order(rows, expected))
    } else {
        kernel_solve_in_blocks(m, decision)
    };
    let udot = (0..n).map(|j| {
        let tj = idx(j);
        let terms = order.iter().copied().filter(|&i| !g.is_zero(r.k[j][i])).map(|i| {
            let ti = idx(i);
            quote!(+ km[#tj][#ti] * lambda[#ti])
        });
        quote!(udot[#tj] = af[#tj] #(#terms)*;)
    });
    let reaction = (0..n).map(|j| {
        let tj = idx(j);
        let nz: Vec<usize> = order.iter().copied().filter(|&i| !g.is_zero(m.a[i][j])).collect();
        if nz.is_empty() {
            return quote!(reaction[#tj] = 0.0;);
        }
        let terms = nz.iter().map(|&i| {
            let ti = idx(i);
            quote!(am[#ti][#tj] * lambda[#ti])
        });
        quote!(reaction[#tj] = #(#terms)+*;)
    });
    let outs = quote! {
        let udot = ::mechgen_runtime::__private::entries_mut(udot, #tn);
        let reaction = ::mechgen_runtime::__private::entries_mut(reaction, #tn);
    };
    if rows == 0 {
        return quote!({
            let mut af = [0.0f64; #tn];
            let mut mp = [0.0f64; #np];
            #body
            #mass_check
            #outs
            #(#udot)*
            #(#reaction)*
            Some(Ok(::mechgen_runtime::reaction::ReactionStats::UNCONSTRAINED))
        });
    }
    quote!({
        let mut af = [0.0f64; #tn];
        #(#arrays)*
        let mut km = [[0.0f64; #tr]; #tn];
        let mut am = [[0.0f64; #tn]; #tr];
        let mut mp = [0.0f64; #np];
        #body
        #mass_check
        let (lambda, stats) = #solve;
        #outs
        #(#udot)*
        #(#reaction)*
        Some(Ok(stats))
    })
}

/// The solve of a kernel mode with blocks: block `k`'s `G` and `c` (the arrays `g<k>`, `c<k>`)
/// go to `solve_kernel_block::<B>` (`_expecting` its decision at the initial state, when there
/// is one), its `λ` into the mode's, and `finish_kernel_blocks` makes the one consistency test
/// over all rows (the runtime's kernel step, `mechgen_runtime::__private`). An expression for `(lambda, stats)`, and
/// the order in which `λ`'s rows arrive (block after block, each as [`arrival_order`]).
fn kernel_solve_in_blocks(
    m: &ModeRows,
    decision: Option<&RankDecision>,
) -> (TokenStream, Vec<usize>) {
    let tr = idx(m.b.len());
    let mut order = Vec::new();
    let solves = m.solved_blocks().iter().enumerate().map(|(k, block)| {
        let (gk, ck, tk, tb) =
            (format_ident!("g{}", k), format_ident!("c{}", k), idx(k), idx(block.rows.len()));
        let bd = decision.and_then(|d| d.blocks.get(k)).and_then(|d| d.as_ref());
        let expected = expected_decision(block.rows.len(), bd.map(|(o, r)| (*r, Some(&o[..]))));
        order.extend(arrival_order(block.rows.len(), expected).into_iter().map(|p| block.rows[p]));
        let call = match expected {
            Some((o, rank)) => {
                let (o, rank) = (o.iter().map(|&x| idx(x)), idx(rank));
                quote!(::mechgen_runtime::__private::solve_kernel_block_expecting::<#tb>(&#gk, &#ck, ctx, #tk, &mut blocks, &[#(#o),*], #rank))
            }
            None => quote!(::mechgen_runtime::__private::solve_kernel_block::<#tb>(&#gk, &#ck, ctx, #tk, &mut blocks)),
        };
        let scatter = block.rows.iter().enumerate().map(|(p, &i)| {
            let (tp, ti) = (idx(p), idx(i));
            quote!(lambda[#ti] = lb[#tp];)
        });
        quote! {
            let lb = match #call {
                Ok(lb) => lb,
                Err(e) => return Some(Err(e)),
            };
            #(#scatter)*
        }
    });
    let solves: Vec<TokenStream> = solves.collect();
    let solve = quote!({
        let mut blocks = ::mechgen_runtime::__private::KernelBlocks::new();
        let mut lambda = [0.0f64; #tr];
        #(#solves)*
        match ::mechgen_runtime::__private::finish_kernel_blocks(&blocks, &lambda, ctx) {
            Ok(stats) => (lambda, stats),
            Err(e) => return Some(Err(e)),
        }
    });
    (solve, order)
}

/// The decision a kernel expects for `rows` rows (`order`, `rank`): the one at the initial
/// state (`decision`: its rank and order), when it orders all `rows`.
fn expected_decision(
    rows: usize,
    decision: Option<(usize, Option<&[usize]>)>,
) -> Option<(&[usize], usize)> {
    match decision {
        Some((rank, Some(order))) if order.len() == rows && rank <= rows => Some((order, rank)),
        _ => None,
    }
}

/// The rows of `λ` in the order the sums `a + K λ` and `A'λ` take them: under the expected
/// decision, the rows it leaves out (whose `λ_i` is 0) first, then the pivot rows in reverse
/// pivot order, the order in which the back substitution produces them, so that each sum waits
/// for the last `λ_i` only (one product and one addition after it); row order without one.
fn arrival_order(rows: usize, expected: Option<(&[usize], usize)>) -> Vec<usize> {
    match expected {
        Some((order, rank)) => {
            let (pivots, left_out) = order.split_at(rank);
            let mut left_out = left_out.to_vec();
            left_out.sort_unstable();
            left_out.into_iter().chain(pivots.iter().rev().copied()).collect()
        }
        _ => (0..rows).collect(),
    }
}

/// Gaps (or their rates, `of` picks which) are stored densely in `dense` first, then scattered
/// to their contacts in `out`; a contact without a gap gets NaN.
fn gaps_body(
    w: &mut BodyWriter,
    model: &ModelDef,
    dense: TokenStream,
    out: TokenStream,
    of: impl Fn(&ContactDef) -> Option<NodeId>,
) -> TokenStream {
    let mut no_gap = TokenStream::new();
    for (i, c) in model.contacts.iter().enumerate() {
        if of(c).is_none() {
            let i = idx(i);
            no_gap.extend(quote!(#out[#i] = f64::NAN;));
        }
    }
    let with_gap: Vec<NodeId> = model.contacts.iter().filter_map(&of).collect();
    let mut s = Stores::default();
    s.vector(w.call.g, dense.clone(), &with_gap);
    let stores = w.write(s);
    let scatter =
        model.contacts.iter().enumerate().filter(|(_, c)| of(c).is_some()).enumerate().map(
            |(k, (i, _))| {
                let (k, i) = (idx(k), idx(i));
                quote!(#out[#i] = #dense[#k];)
            },
        );
    let (ng, nc) = (idx(with_gap.len()), idx(model.contacts.len()));
    let bind = (!model.contacts.is_empty())
        .then(|| quote!(let #out = ::mechgen_runtime::__private::entries_mut(#out, #nc);));
    quote! {
        let mut #dense = [0.0f64; #ng];
        #stores
        #bind
        #no_gap
        #(#scatter)*
    }
}

/// Initial coordinates: parameter expressions, evaluated once, so not counted in the operations
/// per call.
fn initial_coordinates_body(call: &Emitter, model: &ModelDef) -> TokenStream {
    let body = call.body(&model.initial_q);
    let lets = &body.lets;
    let stores = model.initial_q.iter().enumerate().map(|(i, r)| {
        let (i, e) = (idx(i), &body.roots[r]);
        quote!(q[#i] = #e;)
    });
    let nq = idx(model.initial_q.len());
    quote! {
        #(#lets)*
        let q = ::mechgen_runtime::__private::entries_mut(q, #nq);
        #(#stores)*
    }
}
