//! A hand-written planar pendulum in Cartesian coordinates: `q = (x, y)`, `u = (vx, vy)`,
//! `M = m I`, `F = (0, −m g)`, `φ = x² + y² − l²` (so `A = [2x, 2y]`, `b = −2(vx² + vy²)`).
//!
//! Modes: `constrained` (one row), `free` (no rows), `redundant` (the constraint twice, the
//! second row scaled by 2: rank 1 of 2 rows, consistent).
#![allow(dead_code)]

use mechgen_runtime::nalgebra::{OMatrix, OVector, U2, U4};
use mechgen_runtime::{
    ConstraintInfo, ConstraintKind, Dims, ModeInfo, Model, ModelInfo, ParamInfo,
};

pub const CONSTRAINED: usize = 0;
pub const FREE: usize = 1;
pub const REDUNDANT: usize = 2;

static INFO: ModelInfo = ModelInfo {
    name: "pendulum",
    doc: "planar pendulum in Cartesian coordinates",
    coordinates: &["x", "y"],
    velocities: &["vx", "vy"],
    parameters: &[
        ParamInfo { name: "m", default: 1.0 },
        ParamInfo { name: "g", default: 9.81 },
        ParamInfo { name: "l", default: 1.0 },
    ],
    constraints: &[
        ConstraintInfo { name: "rod", kind: ConstraintKind::Position, rows: 1 },
        ConstraintInfo { name: "rod_again", kind: ConstraintKind::Position, rows: 1 },
    ],
    modes: &[
        ModeInfo {
            name: "constrained",
            constraints: &[0],
            rows: 1,
            position_rows: 1,
            reactions: &[],
            reaction_columns: 0,
            conditions: &[],
            releases: &[],
            closures: &[],
            implicit: false,
            kernel: false,
            blocks: &[],
        },
        ModeInfo {
            name: "free",
            constraints: &[],
            rows: 0,
            position_rows: 0,
            reactions: &[],
            reaction_columns: 0,
            conditions: &[],
            releases: &[],
            closures: &[],
            implicit: false,
            kernel: false,
            blocks: &[],
        },
        ModeInfo {
            name: "redundant",
            constraints: &[0, 1],
            rows: 2,
            position_rows: 2,
            reactions: &[],
            reaction_columns: 0,
            conditions: &[],
            releases: &[],
            closures: &[],
            implicit: false,
            kernel: false,
            blocks: &[],
        },
    ],
    default_mode: 0,
    default_mode_auto: false,
    outputs: &["energy"],
    fixed_coordinates: &[true, false],
    reactions: &[],
    contacts: &[],
    events: &[],
    invariants: &[],
    max_reaction_columns: 0,
    mass_diagonal: true,
};

#[derive(Clone, Debug)]
pub struct Pendulum {
    pub m: f64,
    pub g: f64,
    pub l: f64,
    /// Initial coordinates: `x0` is fixed, `y0` is a guess.
    pub x0: f64,
    pub y0: f64,
    pub vx0: f64,
    pub vy0: f64,
}

impl Pendulum {
    /// Released at rest from the horizontal position `(l, 0)`.
    pub fn horizontal(m: f64, g: f64, l: f64) -> Self {
        Self { m, g, l, x0: l, y0: 0.0, vx0: 0.0, vy0: 0.0 }
    }

    pub fn energy(&self, q: &OVector<f64, U2>, u: &OVector<f64, U2>) -> f64 {
        0.5 * self.m * u.norm_squared() + self.m * self.g * q[1]
    }

    fn rows(mode: usize) -> usize {
        INFO.modes[mode].rows
    }
}

impl Model for Pendulum {
    type Q = U2;
    type U = U2;
    type C = U2;
    type X = U4;

    fn info(&self) -> &'static ModelInfo {
        &INFO
    }
    fn dims(&self) -> Dims<U2, U2, U2, U4> {
        Dims { q: U2, u: U2, c: U2, x: U4 }
    }
    fn param(&self, index: usize) -> f64 {
        [self.m, self.g, self.l][index]
    }
    fn set_param(&mut self, index: usize, value: f64) {
        match index {
            0 => self.m = value,
            1 => self.g = value,
            2 => self.l = value,
            _ => panic!("no parameter {index}"),
        }
    }
    fn rates(
        &self,
        _t: f64,
        _q: &OVector<f64, U2>,
        u: &OVector<f64, U2>,
        qdot: &mut OVector<f64, U2>,
    ) {
        qdot.copy_from(u);
    }
    fn mass(&self, _t: f64, _q: &OVector<f64, U2>, m: &mut OMatrix<f64, U2, U2>) {
        m.fill(0.0);
        m[(0, 0)] = self.m;
        m[(1, 1)] = self.m;
    }
    fn force(
        &self,
        _t: f64,
        _q: &OVector<f64, U2>,
        _u: &OVector<f64, U2>,
        f: &mut OVector<f64, U2>,
    ) {
        f[0] = 0.0;
        f[1] = -self.m * self.g;
    }
    fn constraint_accel(
        &self,
        mode: usize,
        _t: f64,
        q: &OVector<f64, U2>,
        u: &OVector<f64, U2>,
        a: &mut OMatrix<f64, U2, U2>,
        b: &mut OVector<f64, U2>,
    ) -> usize {
        let rows = Self::rows(mode);
        for i in 0..rows {
            let s = (i + 1) as f64;
            a[(i, 0)] = s * 2.0 * q[0];
            a[(i, 1)] = s * 2.0 * q[1];
            b[i] = -s * 2.0 * u.norm_squared();
        }
        rows
    }
    fn position_residual(
        &self,
        mode: usize,
        _t: f64,
        q: &OVector<f64, U2>,
        phi: &mut OVector<f64, U2>,
    ) -> usize {
        let rows = Self::rows(mode);
        for i in 0..rows {
            phi[i] = (i + 1) as f64 * (q.norm_squared() - self.l * self.l);
        }
        rows
    }
    fn position_jacobian(
        &self,
        mode: usize,
        _t: f64,
        q: &OVector<f64, U2>,
        jac: &mut OMatrix<f64, U2, U2>,
    ) -> usize {
        let rows = Self::rows(mode);
        for i in 0..rows {
            let s = (i + 1) as f64;
            jac[(i, 0)] = s * 2.0 * q[0];
            jac[(i, 1)] = s * 2.0 * q[1];
        }
        rows
    }
    fn velocity_residual(
        &self,
        mode: usize,
        _t: f64,
        q: &OVector<f64, U2>,
        u: &OVector<f64, U2>,
        r: &mut OVector<f64, U2>,
    ) -> usize {
        let rows = Self::rows(mode);
        for i in 0..rows {
            r[i] = (i + 1) as f64 * 2.0 * q.dot(u);
        }
        rows
    }
    fn outputs(&self, _t: f64, q: &OVector<f64, U2>, u: &OVector<f64, U2>, out: &mut [f64]) {
        out[0] = self.energy(q, u);
    }
    fn reaction_basis(
        &self,
        _mode: usize,
        _t: f64,
        _q: &OVector<f64, U2>,
        _u: &OVector<f64, U2>,
        _h: &mut mechgen_runtime::nalgebra::DMatrix<f64>,
    ) -> usize {
        0
    }
    fn conditions(
        &self,
        _mode: usize,
        _t: f64,
        _q: &OVector<f64, U2>,
        _u: &OVector<f64, U2>,
        _x: &[f64],
        _g: &mut [f64],
    ) -> usize {
        0
    }
    fn gaps(&self, _t: f64, _q: &OVector<f64, U2>, _g: &mut [f64]) {}
    fn events(&self, _t: f64, _q: &OVector<f64, U2>, _u: &OVector<f64, U2>, _e: &mut [f64]) {}
    fn initial_coordinates(&self, q: &mut OVector<f64, U2>) {
        q[0] = self.x0;
        q[1] = self.y0;
    }
    fn initial_velocities(&self, _t: f64, _q: &OVector<f64, U2>, u: &mut OVector<f64, U2>) {
        u[0] = self.vx0;
        u[1] = self.vy0;
    }
}
