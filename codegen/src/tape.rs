//! The interpreted backend: a model's expression graph compiled at run time into linear tapes
//! (one instruction per distinct non-leaf node, in topological order, operands referring to slot
//! indices) and evaluated into a slot buffer allocated once. [`TapeModel`] implements the
//! runtime's [`Model`] with `Dyn` sizes over one tape per trait method and per mode, so that every
//! runtime feature (initialization, reactions, physical forces, releases, events) works on a model
//! file that was never compiled in.
//!
//! A tape gives the same values as [`Graph::eval_many`]: every node is evaluated with the same
//! operations in the same order (`Add` folds `c₀ + Σ cᵢ·xᵢ` left to right, `Mul` folds `c·Π xᵢ`,
//! `Pow` is `powi`, calls go through [`Func::apply`]/[`Func2::apply`]), hence bit for bit.

use std::cell::RefCell;

use mechgen_runtime::nalgebra::{DMatrix, Dyn, OMatrix, OVector};
use mechgen_runtime::{Dims, ModeInfo, Model, ModelInfo};

use crate::derive::ModeRows;
use crate::expr::{Env, Func, Func2, Graph, Node, NodeId, Var};
use crate::model::ModelDef;
use crate::model_info::model_info;

/// One instruction; it writes slot `leaves + its index`.
#[derive(Clone, Copy, Debug)]
enum Instr {
    /// `c0 + Σ coefs[k]·slot[args[k]]`, `k` in `start..start + len`.
    Add {
        start: u32,
        len: u32,
        c0: f64,
    },
    /// `c · Π slot[args[k]]`, `k` in `start..start + len`.
    Mul {
        start: u32,
        len: u32,
        c: f64,
    },
    Pow {
        x: u32,
        k: i32,
    },
    Call {
        f: Func,
        x: u32,
    },
    Call2 {
        f: Func2,
        x: u32,
        y: u32,
    },
}

/// A compiled set of root expressions.
#[derive(Clone, Debug)]
pub struct Tape {
    /// Variable leaves, loaded at every evaluation: `(slot, variable)`.
    inputs: Vec<(u32, Var)>,
    /// Slots `0..leaves` hold leaves (constants are written once, at compilation).
    leaves: usize,
    instrs: Vec<Instr>,
    /// Coefficients of `Add` terms (indexed like `args`; unused, `0`, for `Mul` factors).
    coefs: Vec<f64>,
    /// Operand slots of `Add` and `Mul`.
    args: Vec<u32>,
    /// The slot of each root, in the order given.
    roots: Vec<u32>,
    /// The slot buffer, allocated once; a `RefCell` so that `&self` methods can evaluate.
    slots: RefCell<Vec<f64>>,
    /// The matrices inverted at run time whose entries (`Var::Aux`) this tape reads.
    inverses: Option<Box<Inverses>>,
}

/// Every matrix of [`Graph::inverses`], evaluated by a tape of its own and inverted in place
/// (buffers allocated once) before a tape that reads `Var::Aux` runs.
#[derive(Clone, Debug)]
struct Inverses {
    /// The entries of all blocks, row-major, block after block.
    entries: Tape,
    sizes: Vec<usize>,
    values: RefCell<Vec<f64>>,
    swaps: RefCell<Vec<usize>>,
}

impl Inverses {
    fn compile(graph: &Graph) -> Inverses {
        let entries: Vec<NodeId> =
            graph.inverses().iter().flat_map(|b| b.matrix.iter().flatten().copied()).collect();
        let sizes: Vec<usize> = graph.inverses().iter().map(|b| b.matrix.len()).collect();
        let largest = sizes.iter().copied().max().unwrap_or(0);
        Inverses {
            values: RefCell::new(vec![0.0; entries.len()]),
            swaps: RefCell::new(vec![0; largest]),
            entries: Tape::compile(graph, &entries),
            sizes,
        }
    }

    /// Evaluates and inverts every block at `env`; `f` reads the `Var::Aux` values.
    fn with_values<R>(&self, env: &Env, f: impl FnOnce(&[f64]) -> R) -> R {
        let mut values = self.values.borrow_mut();
        self.entries.eval_into(env, &mut values);
        let mut swaps = self.swaps.borrow_mut();
        let mut at = 0;
        for &n in &self.sizes {
            mechgen_runtime::linalg::invert_in_place(&mut values[at..at + n * n], n, &mut swaps);
            at += n * n;
        }
        f(&values)
    }
}

impl Tape {
    /// Compiles `roots` (repetitions allowed) of `graph`.
    pub fn compile(graph: &Graph, roots: &[NodeId]) -> Tape {
        let order = graph.topo_order(roots);
        let mut slot_of = std::collections::HashMap::with_capacity(order.len());
        let mut init = Vec::new();
        let mut inputs = Vec::new();
        // Leaves first, so that instruction k writes slot `leaves + k`.
        for &id in &order {
            match graph.node(id) {
                Node::Const(b) => {
                    slot_of.insert(id, init.len() as u32);
                    init.push(f64::from_bits(*b));
                }
                Node::Var(v) => {
                    slot_of.insert(id, init.len() as u32);
                    inputs.push((init.len() as u32, *v));
                    init.push(0.0);
                }
                _ => {}
            }
        }
        let leaves = init.len();
        let (mut instrs, mut coefs, mut args) = (Vec::new(), Vec::new(), Vec::new());
        for &id in &order {
            let s = |x: &NodeId| slot_of[x];
            let instr = match graph.node(id) {
                Node::Const(_) | Node::Var(_) => continue,
                Node::Add(terms, c0) => {
                    let start = args.len() as u32;
                    for (c, x) in terms.iter() {
                        coefs.push(f64::from_bits(*c));
                        args.push(s(x));
                    }
                    Instr::Add { start, len: terms.len() as u32, c0: f64::from_bits(*c0) }
                }
                Node::Mul(c, fs) => {
                    let start = args.len() as u32;
                    for x in fs.iter() {
                        coefs.push(0.0);
                        args.push(s(x));
                    }
                    Instr::Mul { start, len: fs.len() as u32, c: f64::from_bits(*c) }
                }
                Node::Pow(x, k) => Instr::Pow { x: s(x), k: *k },
                Node::Call(f, x) => Instr::Call { f: *f, x: s(x) },
                Node::Call2(f, x, y) => Instr::Call2 { f: *f, x: s(x), y: s(y) },
            };
            slot_of.insert(id, (leaves + instrs.len()) as u32);
            instrs.push(instr);
        }
        init.resize(leaves + instrs.len(), 0.0);
        let roots = roots.iter().map(|r| slot_of[r]).collect();
        let reads_aux = inputs.iter().any(|(_, v)| matches!(v, Var::Aux(_)));
        let inverses = reads_aux.then(|| Box::new(Inverses::compile(graph)));
        Tape { inputs, leaves, instrs, coefs, args, roots, slots: RefCell::new(init), inverses }
    }

    /// Number of roots.
    pub fn len(&self) -> usize {
        self.roots.len()
    }

    /// Number of instructions (distinct non-leaf nodes).
    pub fn instructions(&self) -> usize {
        self.instrs.len()
    }

    /// Evaluates every root at `env` and hands `(root index, value)` to `sink`, in root order.
    /// Does not allocate. Panics if an input the tape reads is missing from `env`.
    pub fn eval_with(&self, env: &Env, sink: impl FnMut(usize, f64)) {
        match &self.inverses {
            Some(inv) => inv.with_values(env, |aux| self.run(env, aux, sink)),
            None => self.run(env, &[], sink),
        }
    }

    fn run(&self, env: &Env, aux: &[f64], mut sink: impl FnMut(usize, f64)) {
        let mut guard = self.slots.borrow_mut();
        let s: &mut [f64] = &mut guard;
        for &(slot, v) in &self.inputs {
            s[slot as usize] = match v {
                Var::Time => env.t,
                Var::Q(i) => env.q[i],
                Var::U(i) => env.u[i],
                Var::Param(i) => env.p[i],
                Var::Reaction(i) => env.r[i],
                Var::Aux(k) => aux[k],
            };
        }
        for (k, ins) in self.instrs.iter().enumerate() {
            let v = match *ins {
                Instr::Add { start, len, c0 } => {
                    let r = start as usize..(start + len) as usize;
                    self.coefs[r.clone()]
                        .iter()
                        .zip(&self.args[r])
                        .fold(c0, |acc, (&c, &x)| acc + c * s[x as usize])
                }
                Instr::Mul { start, len, c } => self.args[start as usize..(start + len) as usize]
                    .iter()
                    .fold(c, |acc, &x| acc * s[x as usize]),
                Instr::Pow { x, k } => s[x as usize].powi(k),
                Instr::Call { f, x } => f.apply(s[x as usize]),
                Instr::Call2 { f, x, y } => f.apply(s[x as usize], s[y as usize]),
            };
            s[self.leaves + k] = v;
        }
        for (i, &r) in self.roots.iter().enumerate() {
            sink(i, s[r as usize]);
        }
    }

    /// Evaluates every root at `env` into `out[..self.len()]`. Does not allocate.
    pub fn eval_into(&self, env: &Env, out: &mut [f64]) {
        self.eval_with(env, |i, v| out[i] = v);
    }
}

/// The entries of `rows` that are not structural zeros: their `(row, column)` and their nodes.
/// The tapes compute these only, so that a model of many bodies costs its nonzeros.
fn nonzeros(g: &Graph, rows: &[Vec<NodeId>]) -> (Vec<(usize, usize)>, Vec<NodeId>) {
    rows.iter()
        .enumerate()
        .flat_map(|(i, r)| r.iter().enumerate().map(move |(j, &x)| ((i, j), x)))
        .filter(|&(_, x)| !g.is_zero(x))
        .unzip()
}

/// The slot of each entry `at` of `A` in the storage of `A` over the row patterns of `mode`'s
/// blocks (block after block, row after row: [`Model::constraint_accel_packed`]); empty for a
/// mode without blocks. A row's pattern holds every nonzero of the row.
fn packed_slots(mode: &ModeInfo, at: &[(usize, usize)]) -> Vec<usize> {
    if mode.blocks.is_empty() {
        return Vec::new();
    }
    // Per row of the mode: its pattern and where it starts in the packed storage.
    let mut row_of: Vec<(&[usize], usize)> = vec![(&[], 0); mode.rows];
    let mut base = 0;
    for block in mode.blocks {
        for (bi, &i) in block.rows.iter().enumerate() {
            row_of[i] = (block.row_pattern(bi), base + block.pattern_start(bi));
        }
        base += block.pattern_len();
    }
    at.iter()
        .map(|&(i, j)| {
            let (pattern, start) = row_of[i];
            let p = pattern.binary_search(&j).expect("a row's pattern holds its nonzeros");
            start + p
        })
        .collect()
}

/// The tapes of one mode.
#[derive(Clone, Debug)]
struct ModeTapes {
    /// The entries of `A` that are not structural zeros (at `accel_at`), then `b`.
    accel: Tape,
    /// `(row, column)` of each of those entries of `A`.
    accel_at: Vec<(usize, usize)>,
    /// Each one's slot in the storage of `A` over the blocks' row patterns
    /// ([`packed_slots`]; empty for a mode without blocks), and the length of that storage.
    accel_slot: Vec<usize>,
    packed_len: usize,
    rows: usize,
    phi: Tape,
    /// `∂φ/∂q` row-major (`phi.len() × nq`).
    phi_q: Tape,
    vf: Tape,
    /// `H` row-major (`n × h_cols`).
    h: Tape,
    h_cols: usize,
    conditions: Tape,
}

/// A model evaluated through compiled tapes: the interpreted backend. Sizes are `Dyn`; no method
/// allocates.
#[derive(Clone, Debug)]
pub struct TapeModel {
    info: &'static ModelInfo,
    nq: usize,
    n: usize,
    nc: usize,
    params: Vec<f64>,
    rates: Tape,
    /// The entries of `M` that are not structural zeros, at `mass_at`.
    mass: Tape,
    mass_at: Vec<(usize, usize)>,
    force: Tape,
    outputs: Tape,
    /// The gap functions of the contacts that have one.
    gaps: Tape,
    /// Per contact: its root in `gaps` (and in `gap_rates`), if it has a gap.
    gap_index: Vec<Option<usize>>,
    /// The rates of the gaps, roots in the order of `gaps`.
    gap_rates: Tape,
    events: Tape,
    invariants: Tape,
    initial_q: Tape,
    initial_u: Tape,
    modes: Vec<ModeTapes>,
}

impl TapeModel {
    /// Compiles every quantity of `def` (and of `derived`, its derivation) into tapes.
    pub(crate) fn new(def: &ModelDef, rows: &[ModeRows]) -> TapeModel {
        let g = &def.graph;
        let info = model_info(def, rows);
        let nc = rows.iter().map(|m| m.b.len()).max().unwrap_or(0).max(1);
        let modes = rows
            .iter()
            .zip(info.modes)
            .map(|(r, mode)| {
                let (accel_at, mut accel) = nonzeros(g, &r.a);
                accel.extend(&r.b);
                let accel_slot = packed_slots(mode, &accel_at);
                let phi_q: Vec<NodeId> = r.phi_q.iter().flatten().copied().collect();
                let h: Vec<NodeId> = r.h.iter().flatten().copied().collect();
                let conditions: Vec<NodeId> = r.conditions.iter().map(|c| c.1).collect();
                ModeTapes {
                    accel: Tape::compile(g, &accel),
                    accel_at,
                    accel_slot,
                    packed_len: mode.packed_len(),
                    rows: r.b.len(),
                    phi: Tape::compile(g, &r.phi),
                    phi_q: Tape::compile(g, &phi_q),
                    vf: Tape::compile(g, &r.vf),
                    h: Tape::compile(g, &h),
                    h_cols: r.h.first().map_or(0, |row| row.len()),
                    conditions: Tape::compile(g, &conditions),
                }
            })
            .collect();
        let (mass_at, mass) = nonzeros(g, &def.mass);
        let outputs: Vec<NodeId> = def.outputs.iter().map(|o| o.1).collect();
        let gap_roots: Vec<NodeId> = def.contacts.iter().filter_map(|c| c.gap).collect();
        let rate_roots: Vec<NodeId> = def.contacts.iter().filter_map(|c| c.gap_rate).collect();
        debug_assert_eq!(gap_roots.len(), rate_roots.len(), "derive gives every gap its rate");
        let mut k = 0;
        let gap_index = def
            .contacts
            .iter()
            .map(|c| {
                c.gap.map(|_| {
                    k += 1;
                    k - 1
                })
            })
            .collect();
        let events: Vec<NodeId> = def.events.iter().map(|e| e.expr).collect();
        let invariants: Vec<NodeId> = def.invariants.iter().map(|i| i.expr).collect();
        TapeModel {
            info,
            nq: def.coordinates.len(),
            n: def.velocities.len(),
            nc,
            params: def.params.iter().map(|p| p.1).collect(),
            rates: Tape::compile(g, &def.rates),
            mass: Tape::compile(g, &mass),
            mass_at,
            force: Tape::compile(g, &def.force),
            outputs: Tape::compile(g, &outputs),
            gaps: Tape::compile(g, &gap_roots),
            gap_index,
            gap_rates: Tape::compile(g, &rate_roots),
            events: Tape::compile(g, &events),
            invariants: Tape::compile(g, &invariants),
            initial_q: Tape::compile(g, &def.initial_q),
            initial_u: Tape::compile(g, &def.initial_u),
            modes,
        }
    }

    /// Evaluates `tape`, one root per contact with a gap, into `g` by contact (NaN without one).
    fn scatter_gaps(&self, tape: &Tape, env: &Env<'_>, g: &mut [f64]) {
        let index = &self.gap_index;
        let mut k = 0;
        // Roots come in contact order, so the i-th root is the i-th contact with a gap.
        tape.eval_with(env, |_, v| {
            while index[k].is_none() {
                g[k] = f64::NAN;
                k += 1;
            }
            g[k] = v;
            k += 1;
        });
        for (slot, gi) in g.iter_mut().zip(index).skip(k) {
            debug_assert!(gi.is_none());
            *slot = f64::NAN;
        }
    }

    /// Instructions over all tapes (a size figure for reports).
    pub fn instructions(&self) -> usize {
        let common = [
            &self.rates,
            &self.mass,
            &self.force,
            &self.outputs,
            &self.gaps,
            &self.gap_rates,
            &self.events,
            &self.invariants,
            &self.initial_q,
            &self.initial_u,
        ];
        common.iter().map(|t| t.instructions()).sum::<usize>()
            + self
                .modes
                .iter()
                .map(|m| {
                    [&m.accel, &m.phi, &m.phi_q, &m.vf, &m.h, &m.conditions]
                        .iter()
                        .map(|t| t.instructions())
                        .sum::<usize>()
                })
                .sum::<usize>()
    }

    fn env<'a>(&'a self, t: f64, q: &'a [f64], u: &'a [f64], r: &'a [f64]) -> Env<'a> {
        Env { t, q, u, p: &self.params, r }
    }
}

type V = OVector<f64, Dyn>;

impl Model for TapeModel {
    type Q = Dyn;
    type U = Dyn;
    type C = Dyn;
    type X = Dyn;

    fn info(&self) -> &'static ModelInfo {
        self.info
    }

    fn dims(&self) -> Dims<Dyn, Dyn, Dyn, Dyn> {
        Dims { q: Dyn(self.nq), u: Dyn(self.n), c: Dyn(self.nc), x: Dyn(self.nq + self.n) }
    }

    fn param(&self, index: usize) -> f64 {
        self.params[index]
    }

    fn set_param(&mut self, index: usize, value: f64) {
        self.params[index] = value;
    }

    fn rates(&self, t: f64, q: &V, u: &V, qdot: &mut V) {
        self.rates.eval_into(&self.env(t, q.as_slice(), u.as_slice(), &[]), qdot.as_mut_slice());
    }

    fn mass(&self, t: f64, q: &V, m: &mut OMatrix<f64, Dyn, Dyn>) {
        m.fill(0.0);
        self.mass_nonzeros(t, q, m);
    }

    fn mass_nonzeros(&self, t: f64, q: &V, m: &mut OMatrix<f64, Dyn, Dyn>) {
        let at = &self.mass_at;
        self.mass.eval_with(&self.env(t, q.as_slice(), &[], &[]), |k, v| m[at[k]] = v);
    }

    fn diagonal_mass(&self, t: f64, q: &V, d: &mut V) -> bool {
        if !self.info.mass_diagonal {
            return false;
        }
        // Every nonzero of a diagonal `M` is on the diagonal; a zero there stays zero.
        d.fill(0.0);
        let at = &self.mass_at;
        self.mass.eval_with(&self.env(t, q.as_slice(), &[], &[]), |k, v| d[at[k].0] = v);
        true
    }

    fn force(&self, t: f64, q: &V, u: &V, f: &mut V) {
        self.force.eval_into(&self.env(t, q.as_slice(), u.as_slice(), &[]), f.as_mut_slice());
    }

    fn constraint_accel(
        &self,
        mode: usize,
        t: f64,
        q: &V,
        u: &V,
        a: &mut OMatrix<f64, Dyn, Dyn>,
        b: &mut V,
    ) -> usize {
        let rows = self.modes[mode].rows;
        a.view_mut((0, 0), (rows, self.n)).fill(0.0);
        self.constraint_accel_nonzeros(mode, t, q, u, a, b)
    }

    fn constraint_accel_nonzeros(
        &self,
        mode: usize,
        t: f64,
        q: &V,
        u: &V,
        a: &mut OMatrix<f64, Dyn, Dyn>,
        b: &mut V,
    ) -> usize {
        let tapes = &self.modes[mode];
        let (at, an) = (&tapes.accel_at, tapes.accel_at.len());
        tapes.accel.eval_with(&self.env(t, q.as_slice(), u.as_slice(), &[]), |k, v| {
            if k < an {
                a[at[k]] = v;
            } else {
                b[k - an] = v;
            }
        });
        tapes.rows
    }

    fn constraint_accel_packed(
        &self,
        mode: usize,
        t: f64,
        q: &V,
        u: &V,
        a: &mut [f64],
        b: &mut V,
    ) -> Option<usize> {
        let tapes = &self.modes[mode];
        if self.info.modes[mode].blocks.is_empty() {
            return None;
        }
        let (slot, an) = (&tapes.accel_slot, tapes.accel_slot.len());
        // The tape computes the nonzeros; the pattern's other entries are zeros.
        a[..tapes.packed_len].fill(0.0);
        tapes.accel.eval_with(&self.env(t, q.as_slice(), u.as_slice(), &[]), |k, v| {
            if k < an {
                a[slot[k]] = v;
            } else {
                b[k - an] = v;
            }
        });
        Some(tapes.rows)
    }

    fn position_residual(&self, mode: usize, t: f64, q: &V, phi: &mut V) -> usize {
        let tape = &self.modes[mode].phi;
        tape.eval_into(&self.env(t, q.as_slice(), &[], &[]), phi.as_mut_slice());
        tape.len()
    }

    fn position_jacobian(
        &self,
        mode: usize,
        t: f64,
        q: &V,
        jac: &mut OMatrix<f64, Dyn, Dyn>,
    ) -> usize {
        let tapes = &self.modes[mode];
        let nq = self.nq;
        tapes
            .phi_q
            .eval_with(&self.env(t, q.as_slice(), &[], &[]), |k, v| jac[(k / nq, k % nq)] = v);
        tapes.phi.len()
    }

    fn velocity_residual(&self, mode: usize, t: f64, q: &V, u: &V, r: &mut V) -> usize {
        let tape = &self.modes[mode].vf;
        tape.eval_into(&self.env(t, q.as_slice(), u.as_slice(), &[]), r.as_mut_slice());
        tape.len()
    }

    fn outputs(&self, t: f64, q: &V, u: &V, out: &mut [f64]) {
        self.outputs.eval_into(&self.env(t, q.as_slice(), u.as_slice(), &[]), out);
    }

    fn reaction_basis(&self, mode: usize, t: f64, q: &V, u: &V, h: &mut DMatrix<f64>) -> usize {
        let tapes = &self.modes[mode];
        let cols = tapes.h_cols;
        if cols > 0 {
            tapes.h.eval_with(&self.env(t, q.as_slice(), u.as_slice(), &[]), |k, v| {
                h[(k / cols, k % cols)] = v
            });
        }
        cols
    }

    fn conditions(&self, mode: usize, t: f64, q: &V, u: &V, x: &[f64], g: &mut [f64]) -> usize {
        let tape = &self.modes[mode].conditions;
        tape.eval_into(&self.env(t, q.as_slice(), u.as_slice(), x), g);
        tape.len()
    }

    fn gaps(&self, t: f64, q: &V, g: &mut [f64]) {
        self.scatter_gaps(&self.gaps, &self.env(t, q.as_slice(), &[], &[]), g);
    }

    fn gap_rates(&self, t: f64, q: &V, u: &V, out: &mut [f64]) {
        self.scatter_gaps(&self.gap_rates, &self.env(t, q.as_slice(), u.as_slice(), &[]), out);
    }

    fn events(&self, t: f64, q: &V, u: &V, e: &mut [f64]) {
        self.events.eval_into(&self.env(t, q.as_slice(), u.as_slice(), &[]), e);
    }

    fn invariants(&self, t: f64, q: &V, u: &V, out: &mut [f64]) {
        self.invariants.eval_into(&self.env(t, q.as_slice(), u.as_slice(), &[]), out);
    }

    fn initial_coordinates(&self, q: &mut V) {
        self.initial_q.eval_into(&self.env(0.0, &[], &[], &[]), q.as_mut_slice());
    }

    fn initial_velocities(&self, t: f64, q: &V, u: &mut V) {
        self.initial_u.eval_into(&self.env(t, q.as_slice(), &[], &[]), u.as_mut_slice());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tape gives exactly the values of `Graph::eval_many`, repeated roots and leaf roots included.
    #[test]
    fn tape_matches_eval_many_bit_for_bit() {
        let mut g = Graph::new();
        let x = g.var(Var::Q(0));
        let y = g.var(Var::U(0));
        let p = g.var(Var::Param(0));
        let t = g.var(Var::Time);
        let r = g.var(Var::Reaction(1));
        let xy = g.mul(x, y);
        let s = g.sum(&[xy, p, t]);
        let s3 = g.scale(3.0, s);
        let sin = g.call(Func::Sin, s3);
        let pw = g.powi(sin, -3);
        let at = g.call2(Func2::Atan2, pw, r);
        let two = g.constant(2.0);
        let sq = g.call(Func::Sqrt, x);
        let e = g.sum(&[at, sq, xy]);
        let roots = [e, x, two, at, e, pw];
        let tape = Tape::compile(&g, &roots);
        for &(q0, u0) in &[(0.3, 0.7), (1.45, -0.6), (0.2, 13.0)] {
            let env = Env { t: 0.25, q: &[q0], u: &[u0], p: &[1.5], r: &[0.0, -0.4] };
            let want = g.eval_many(&roots, &env);
            let mut got = vec![0.0; roots.len()];
            tape.eval_into(&env, &mut got);
            assert_eq!(
                want.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                got.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
    }
}
