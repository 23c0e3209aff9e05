//! A derived model evaluated from its expression graph, implementing the runtime's
//! [`mechgen_runtime::Model`] with sizes known at run time (`Dyn`). The generator uses it to check
//! a model at its initial state before emitting code (the same runtime algorithms that will run
//! the compiled model: consistent initialization, the reaction solver); it is slow (a graph walk
//! per call) and meant for checks, not for simulation.

use mechgen_runtime::nalgebra::{DMatrix, Dyn, OMatrix, OVector};
use mechgen_runtime::{
    ConstraintInfo, ConstraintKind, ContactInfo, Dims, EventInfo, InvariantInfo, ModeInfo, Model,
    ModelInfo, ParamInfo, ReactionInfo, ReactionKind, RowBlock,
};

use crate::derive::ModeRows;
use crate::expr::{Env, NodeId};
use crate::model::ModelDef;

/// A model evaluated by walking its graph.
#[derive(Clone)]
pub struct GraphModel<'a> {
    def: &'a ModelDef,
    modes: &'a [ModeRows],
    params: Vec<f64>,
    info: &'static ModelInfo,
    nc: usize,
}

/// `'static` copies, as `ModelInfo` wants; a checked model lives as long as the process that
/// checks it, so leaking its small description is the simple, honest choice.
fn leak<T>(v: Vec<T>) -> &'static [T] {
    Box::leak(v.into_boxed_slice())
}

fn leak_str(s: &str) -> &'static str {
    Box::leak(s.to_string().into_boxed_str())
}

/// The [`ModelInfo`] of a model and its modes' rows (leaked: see [`leak`]); shared by the
/// interpreted models ([`GraphModel`], [`crate::tape::TapeModel`]).
pub fn model_info(def: &ModelDef, modes: &[ModeRows]) -> &'static ModelInfo {
    let info = ModelInfo {
        name: leak_str(&def.name),
        doc: leak_str(&def.doc),
        coordinates: leak(def.coordinates.iter().map(|s| leak_str(s)).collect()),
        velocities: leak(def.velocities.iter().map(|s| leak_str(s)).collect()),
        parameters: leak(
            def.params.iter().map(|(n, v)| ParamInfo { name: leak_str(n), default: *v }).collect(),
        ),
        constraints: leak(
            def.constraints
                .iter()
                .map(|c| ConstraintInfo {
                    name: leak_str(&c.name),
                    kind: if c.position {
                        ConstraintKind::Position
                    } else {
                        ConstraintKind::Velocity
                    },
                    rows: c.rows.len(),
                })
                .collect(),
        ),
        modes: leak(
            def.modes
                .iter()
                .zip(modes)
                .map(|(m, r)| ModeInfo {
                    name: leak_str(&m.name),
                    constraints: leak(m.constraints.clone()),
                    rows: r.b.len(),
                    position_rows: r.phi.len(),
                    reactions: leak(m.reactions.clone()),
                    reaction_columns: r.h.first().map_or(0, |row| row.len()),
                    conditions: leak(r.conditions.iter().map(|c| c.0).collect()),
                    releases: leak(m.releases.clone()),
                    closures: leak(m.closures.clone()),
                    implicit: m.implicit,
                    kernel: false,
                    blocks: leak(
                        r.solved_blocks()
                            .iter()
                            .map(|b| RowBlock {
                                rows: leak(b.rows.clone()),
                                columns: leak(b.columns.clone()),
                                row_starts: leak(b.row_starts.clone()),
                                row_columns: leak(b.row_columns.clone()),
                                bandwidth: b.bandwidth,
                            })
                            .collect(),
                    ),
                })
                .collect(),
        ),
        default_mode: def.default_mode,
        default_mode_auto: def.default_auto,
        outputs: leak(def.outputs.iter().map(|(n, _)| leak_str(n)).collect()),
        fixed_coordinates: leak(def.fixed.clone()),
        reactions: leak(
            def.reactions
                .iter()
                .map(|r| ReactionInfo {
                    name: leak_str(&r.name),
                    contact: r.contact,
                    kind: if r.direction.is_some() {
                        ReactionKind::Direction
                    } else {
                        ReactionKind::Free
                    },
                    columns: r.columns(),
                    constraints: leak(r.constraints.clone()),
                    has_condition: r.condition.is_some(),
                })
                .collect(),
        ),
        contacts: leak(
            def.contacts
                .iter()
                .map(|c| ContactInfo {
                    name: leak_str(&c.name),
                    constraints: leak(c.constraints.clone()),
                    has_gap: c.gap.is_some(),
                    restitution: c.restitution,
                    closes: leak(c.closes.clone()),
                    capture_velocity: c.capture_velocity,
                })
                .collect(),
        ),
        events: leak(
            def.events
                .iter()
                .map(|e| EventInfo { name: leak_str(&e.name), stop: e.stop })
                .collect(),
        ),
        invariants: leak(
            def.invariants
                .iter()
                .map(|i| InvariantInfo {
                    name: leak_str(&i.name),
                    tolerance: i.tolerance,
                    absolute: i.absolute,
                })
                .collect(),
        ),
        max_reaction_columns: modes
            .iter()
            .map(|m| m.h.first().map_or(0, |r| r.len()))
            .max()
            .unwrap_or(0),
        mass_diagonal: def.mass_is_diagonal(),
    };
    Box::leak(Box::new(info))
}

impl<'a> GraphModel<'a> {
    pub(crate) fn new(def: &'a ModelDef, modes: &'a [ModeRows]) -> GraphModel<'a> {
        let nc = modes.iter().map(|m| m.b.len()).max().unwrap_or(0).max(1);
        let info = model_info(def, modes);
        GraphModel { def, modes, params: def.params.iter().map(|p| p.1).collect(), info, nc }
    }

    fn eval(&self, roots: &[NodeId], t: f64, q: &[f64], u: &[f64], r: &[f64]) -> Vec<f64> {
        self.def.graph.eval_many(roots, &Env { t, q, u, p: &self.params, r })
    }
}

type V = OVector<f64, Dyn>;

impl Model for GraphModel<'_> {
    type Q = Dyn;
    type U = Dyn;
    type C = Dyn;
    type X = Dyn;

    fn info(&self) -> &'static ModelInfo {
        self.info
    }

    fn dims(&self) -> Dims<Dyn, Dyn, Dyn, Dyn> {
        let (nq, n) = (self.def.coordinates.len(), self.def.velocities.len());
        Dims { q: Dyn(nq), u: Dyn(n), c: Dyn(self.nc), x: Dyn(nq + n) }
    }

    fn param(&self, index: usize) -> f64 {
        self.params[index]
    }

    fn set_param(&mut self, index: usize, value: f64) {
        self.params[index] = value;
    }

    fn rates(&self, t: f64, q: &V, u: &V, qdot: &mut V) {
        qdot.copy_from_slice(&self.eval(&self.def.rates, t, q.as_slice(), u.as_slice(), &[]));
    }

    fn mass(&self, t: f64, q: &V, m: &mut OMatrix<f64, Dyn, Dyn>) {
        let n = self.def.velocities.len();
        let roots: Vec<NodeId> = self.def.mass.iter().flatten().copied().collect();
        let v = self.eval(&roots, t, q.as_slice(), &[], &[]);
        for i in 0..n {
            for j in 0..n {
                m[(i, j)] = v[i * n + j];
            }
        }
    }

    fn force(&self, t: f64, q: &V, u: &V, f: &mut V) {
        f.copy_from_slice(&self.eval(&self.def.force, t, q.as_slice(), u.as_slice(), &[]));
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
        let rows = &self.modes[mode];
        let n = self.def.velocities.len();
        let mut roots: Vec<NodeId> = rows.a.iter().flatten().copied().collect();
        roots.extend(&rows.b);
        let v = self.eval(&roots, t, q.as_slice(), u.as_slice(), &[]);
        let m = rows.b.len();
        for i in 0..m {
            for j in 0..n {
                a[(i, j)] = v[i * n + j];
            }
            b[i] = v[m * n + i];
        }
        m
    }

    fn position_residual(&self, mode: usize, t: f64, q: &V, phi: &mut V) -> usize {
        let rows = &self.modes[mode].phi;
        for (i, x) in self.eval(rows, t, q.as_slice(), &[], &[]).into_iter().enumerate() {
            phi[i] = x;
        }
        rows.len()
    }

    fn position_jacobian(
        &self,
        mode: usize,
        t: f64,
        q: &V,
        jac: &mut OMatrix<f64, Dyn, Dyn>,
    ) -> usize {
        let rows = &self.modes[mode].phi_q;
        let nq = self.def.coordinates.len();
        let roots: Vec<NodeId> = rows.iter().flatten().copied().collect();
        let v = self.eval(&roots, t, q.as_slice(), &[], &[]);
        for i in 0..rows.len() {
            for j in 0..nq {
                jac[(i, j)] = v[i * nq + j];
            }
        }
        rows.len()
    }

    fn velocity_residual(&self, mode: usize, t: f64, q: &V, u: &V, r: &mut V) -> usize {
        let rows = &self.modes[mode].vf;
        for (i, x) in self.eval(rows, t, q.as_slice(), u.as_slice(), &[]).into_iter().enumerate() {
            r[i] = x;
        }
        rows.len()
    }

    fn outputs(&self, t: f64, q: &V, u: &V, out: &mut [f64]) {
        let roots: Vec<NodeId> = self.def.outputs.iter().map(|o| o.1).collect();
        out.copy_from_slice(&self.eval(&roots, t, q.as_slice(), u.as_slice(), &[]));
    }

    fn reaction_basis(&self, mode: usize, t: f64, q: &V, u: &V, h: &mut DMatrix<f64>) -> usize {
        let rows = &self.modes[mode].h;
        let cols = rows.first().map_or(0, |r| r.len());
        let roots: Vec<NodeId> = rows.iter().flatten().copied().collect();
        let v = self.eval(&roots, t, q.as_slice(), u.as_slice(), &[]);
        for i in 0..rows.len() {
            for j in 0..cols {
                h[(i, j)] = v[i * cols + j];
            }
        }
        cols
    }

    fn conditions(&self, mode: usize, t: f64, q: &V, u: &V, x: &[f64], g: &mut [f64]) -> usize {
        let roots: Vec<NodeId> = self.modes[mode].conditions.iter().map(|c| c.1).collect();
        let v = self.eval(&roots, t, q.as_slice(), u.as_slice(), x);
        g[..v.len()].copy_from_slice(&v);
        v.len()
    }

    fn gaps(&self, t: f64, q: &V, g: &mut [f64]) {
        for (i, c) in self.def.contacts.iter().enumerate() {
            g[i] = c.gap.map_or(f64::NAN, |x| self.eval(&[x], t, q.as_slice(), &[], &[])[0]);
        }
    }

    fn gap_rates(&self, t: f64, q: &V, u: &V, out: &mut [f64]) {
        for (i, c) in self.def.contacts.iter().enumerate() {
            out[i] = c
                .gap_rate
                .map_or(f64::NAN, |x| self.eval(&[x], t, q.as_slice(), u.as_slice(), &[])[0]);
        }
    }

    fn events(&self, t: f64, q: &V, u: &V, e: &mut [f64]) {
        let roots: Vec<NodeId> = self.def.events.iter().map(|e| e.expr).collect();
        e.copy_from_slice(&self.eval(&roots, t, q.as_slice(), u.as_slice(), &[]));
    }

    fn invariants(&self, t: f64, q: &V, u: &V, out: &mut [f64]) {
        let roots: Vec<NodeId> = self.def.invariants.iter().map(|i| i.expr).collect();
        out.copy_from_slice(&self.eval(&roots, t, q.as_slice(), u.as_slice(), &[]));
    }

    fn initial_coordinates(&self, q: &mut V) {
        q.copy_from_slice(&self.eval(&self.def.initial_q, 0.0, &[], &[], &[]));
    }

    fn initial_velocities(&self, t: f64, q: &V, u: &mut V) {
        u.copy_from_slice(&self.eval(&self.def.initial_u, t, q.as_slice(), &[], &[]));
    }
}
