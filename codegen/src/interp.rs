//! A derived model evaluated from its expression graph, implementing the runtime's
//! [`mechgen_runtime::Model`] with sizes known at run time (`Dyn`). The generator uses it to check
//! a model at its initial state before emitting code (the same runtime algorithms that will run
//! the compiled model: consistent initialization, the reaction solver); it is slow (a graph walk
//! per call) and meant for checks, not for simulation.
//!
//! Its [`ModelInfo`] is `'static`, as [`Model::info`] returns it and as the runtime's run reports
//! need it (they carry the model's names as `&'static str`), and interned
//! ([`crate::model_info`]): loading the same model again does not leak a second description.

use mechgen_runtime::nalgebra::{DMatrix, Dyn, OMatrix, OVector};
use mechgen_runtime::{Dims, Model, ModelInfo};

use crate::derive::ModeRows;
use crate::expr::{Env, NodeId};
use crate::model::ModelDef;
use crate::model_info::model_info;

/// A model evaluated by walking its graph.
#[derive(Clone)]
pub struct GraphModel<'a> {
    def: &'a ModelDef,
    modes: &'a [ModeRows],
    params: Vec<f64>,
    info: &'static ModelInfo,
    nc: usize,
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
