//! A hand-written particle of mass `m` sliding without friction on the outside of a fixed circle
//! of radius `R` (centre at the origin) in a vertical plane: `q = (x, y)`, `u = (vx, vy)`,
//! `M = m I`, `F = (−k x, −m g − k y)` (gravity, and an optional spring to the centre, `k = 0` by
//! default), constraint `φ = x² + y² − R²` (`A = [2x, 2y]`, `b = −2(vx² + vy²)`).
//!
//! - contact `circle` (constraint 0) with gap `√(x² + y²) − R`; contact `floor` (constraint 1,
//!   `y − floor`, never active) with gap `y − floor`;
//! - reaction `N` along the outward radial unit vector `(x, y)/r` (`R = N (x, y)/r`, `v_P = u`, so
//!   its column of `H` is `(x, y)/r`), condition `N ≥ 0` (the circle pushes, never pulls), `g = N`;
//! - modes `on_circle` (releases to `free`), `free`, `doubled` (the same constraint with two
//!   reactions along the same direction, `N` and `N_twin`: `H = [d, d]`, rank 1 of 2 columns,
//!   indeterminate), `tangential` (a single reaction `T` along the tangent `(−y, x)/r`, which cannot
//!   produce the radial `A'λ`);
//! - user event `half_height`: `y − R/2` (recorded, does not stop).
#![allow(dead_code)]

use mechgen_runtime::nalgebra::{DMatrix, OMatrix, OVector, U2, U4};
use mechgen_runtime::{
    ConstraintInfo, ConstraintKind, ContactInfo, Dims, EventInfo, ModeInfo, Model, ModelInfo,
    ParamInfo, ReactionInfo, ReactionKind,
};

pub const ON_CIRCLE: usize = 0;
pub const FREE: usize = 1;
pub const DOUBLED: usize = 2;
pub const TANGENTIAL: usize = 3;

pub const CIRCLE: usize = 0;
pub const FLOOR: usize = 1;

static INFO: ModelInfo = ModelInfo {
    name: "circle",
    doc: "particle sliding on the outside of a fixed circle",
    coordinates: &["x", "y"],
    velocities: &["vx", "vy"],
    parameters: &[
        ParamInfo { name: "m", default: 1.0 },
        ParamInfo { name: "g", default: 9.81 },
        ParamInfo { name: "R", default: 1.0 },
        ParamInfo { name: "k", default: 0.0 },
        ParamInfo { name: "floor", default: 0.0 },
    ],
    constraints: &[
        ConstraintInfo { name: "circle", kind: ConstraintKind::Position, rows: 1 },
        ConstraintInfo { name: "floor", kind: ConstraintKind::Position, rows: 1 },
    ],
    modes: &[
        ModeInfo {
            name: "on_circle",
            constraints: &[0],
            rows: 1,
            position_rows: 1,
            reactions: &[0],
            reaction_columns: 1,
            conditions: &[0],
            releases: &[(CIRCLE, FREE)],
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
            implicit: true,
            kernel: false,
            blocks: &[],
        },
        ModeInfo {
            name: "doubled",
            constraints: &[0],
            rows: 1,
            position_rows: 1,
            reactions: &[0, 1],
            reaction_columns: 2,
            conditions: &[0, 1],
            releases: &[(CIRCLE, FREE)],
            closures: &[],
            implicit: false,
            kernel: false,
            blocks: &[],
        },
        ModeInfo {
            name: "tangential",
            constraints: &[0],
            rows: 1,
            position_rows: 1,
            reactions: &[2],
            reaction_columns: 1,
            conditions: &[],
            releases: &[(CIRCLE, FREE)],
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
    reactions: &[
        ReactionInfo {
            name: "N",
            contact: CIRCLE,
            kind: ReactionKind::Direction,
            columns: 1,
            constraints: &[0],
            has_condition: true,
        },
        ReactionInfo {
            name: "N_twin",
            contact: CIRCLE,
            kind: ReactionKind::Direction,
            columns: 1,
            constraints: &[0],
            has_condition: true,
        },
        ReactionInfo {
            name: "T",
            contact: CIRCLE,
            kind: ReactionKind::Direction,
            columns: 1,
            constraints: &[0],
            has_condition: false,
        },
    ],
    contacts: &[
        ContactInfo {
            name: "circle",
            constraints: &[0],
            has_gap: true,
            restitution: 0.0,
            closes: &[0],
            capture_velocity: None,
        },
        ContactInfo {
            name: "floor",
            constraints: &[1],
            has_gap: true,
            restitution: 0.0,
            closes: &[1],
            capture_velocity: None,
        },
    ],
    events: &[EventInfo { name: "half_height", stop: false }],
    invariants: &[],
    max_reaction_columns: 2,
    mass_diagonal: true,
};

#[derive(Clone, Debug)]
pub struct Circle {
    pub m: f64,
    pub g: f64,
    pub r: f64,
    pub k: f64,
    pub floor: f64,
    /// Initial state: `x0` fixed, `y0` a guess (corrected onto the circle in the constrained modes).
    pub x0: f64,
    pub y0: f64,
    pub vx0: f64,
    pub vy0: f64,
}

impl Circle {
    /// At the top, with horizontal speed `v0`.
    pub fn from_top(m: f64, g: f64, r: f64, v0: f64) -> Self {
        Self { m, g, r, k: 0.0, floor: 0.0, x0: 0.0, y0: r, vx0: v0, vy0: 0.0 }
    }

    pub fn energy(&self, q: &OVector<f64, U2>, u: &OVector<f64, U2>) -> f64 {
        0.5 * self.m * u.norm_squared() + self.m * self.g * q[1] + 0.5 * self.k * q.norm_squared()
    }

    fn circle_rows(mode: usize) -> usize {
        INFO.modes[mode].rows
    }
}

impl Model for Circle {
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
        [self.m, self.g, self.r, self.k, self.floor][index]
    }
    fn set_param(&mut self, index: usize, value: f64) {
        match index {
            0 => self.m = value,
            1 => self.g = value,
            2 => self.r = value,
            3 => self.k = value,
            4 => self.floor = value,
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
        q: &OVector<f64, U2>,
        _u: &OVector<f64, U2>,
        f: &mut OVector<f64, U2>,
    ) {
        f[0] = -self.k * q[0];
        f[1] = -self.m * self.g - self.k * q[1];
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
        let rows = Self::circle_rows(mode);
        if rows == 1 {
            a[(0, 0)] = 2.0 * q[0];
            a[(0, 1)] = 2.0 * q[1];
            b[0] = -2.0 * u.norm_squared();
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
        let rows = Self::circle_rows(mode);
        if rows == 1 {
            phi[0] = q.norm_squared() - self.r * self.r;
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
        let rows = Self::circle_rows(mode);
        if rows == 1 {
            jac[(0, 0)] = 2.0 * q[0];
            jac[(0, 1)] = 2.0 * q[1];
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
        let rows = Self::circle_rows(mode);
        if rows == 1 {
            r[0] = 2.0 * q.dot(u);
        }
        rows
    }
    fn outputs(&self, _t: f64, q: &OVector<f64, U2>, u: &OVector<f64, U2>, out: &mut [f64]) {
        out[0] = self.energy(q, u);
    }
    fn reaction_basis(
        &self,
        mode: usize,
        _t: f64,
        q: &OVector<f64, U2>,
        _u: &OVector<f64, U2>,
        h: &mut DMatrix<f64>,
    ) -> usize {
        // v_P = u, so ∂v_P/∂u = I and the column of R = μ d is d.
        let r = q.norm();
        let (dx, dy) = (q[0] / r, q[1] / r);
        match mode {
            ON_CIRCLE => {
                h[(0, 0)] = dx;
                h[(1, 0)] = dy;
                1
            }
            DOUBLED => {
                for j in 0..2 {
                    h[(0, j)] = dx;
                    h[(1, j)] = dy;
                }
                2
            }
            TANGENTIAL => {
                h[(0, 0)] = -dy;
                h[(1, 0)] = dx;
                1
            }
            _ => 0,
        }
    }
    fn conditions(
        &self,
        mode: usize,
        _t: f64,
        _q: &OVector<f64, U2>,
        _u: &OVector<f64, U2>,
        x: &[f64],
        g: &mut [f64],
    ) -> usize {
        // `N >= 0` holds while g = N >= 0.
        match mode {
            ON_CIRCLE => {
                g[0] = x[0];
                1
            }
            DOUBLED => {
                g[0] = x[0];
                g[1] = x[1];
                2
            }
            _ => 0,
        }
    }
    fn gaps(&self, _t: f64, q: &OVector<f64, U2>, g: &mut [f64]) {
        g[CIRCLE] = q.norm() - self.r;
        g[FLOOR] = q[1] - self.floor;
    }
    fn events(&self, _t: f64, q: &OVector<f64, U2>, _u: &OVector<f64, U2>, e: &mut [f64]) {
        e[0] = q[1] - 0.5 * self.r;
    }
    fn initial_coordinates(&self, q: &mut OVector<f64, U2>) {
        q[0] = self.x0;
        q[1] = self.y0;
    }
    fn initial_velocities(&self, _t: f64, _q: &OVector<f64, U2>, u: &mut OVector<f64, U2>) {
        u[0] = self.vx0;
        u[1] = self.vy0;
    }
}
