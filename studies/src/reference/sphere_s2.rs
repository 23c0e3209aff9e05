//! The sphere on two skew lines in mode S2, written by hand: the same parameters and equations as
//! `models/sphere_skew_lines.toml`, derived on paper and coded for speed. It is the reference
//! ("the limit") the generated right-hand side is compared with by `mechgen bench`.
//!
//! # The equations (mode S2: touch1, touch2, roll1; 5 rows)
//!
//! Coordinates `q = C = (X, Y, Z)`, quasi-velocities `u = (v, ω)`, `q̇ = v`.
//! `M = diag(m, m, m, I, I, I)` with `I = 2 m R² / 5`, `F = (−m g up, 0, 0, 0)`,
//! `up = (−sin α, 0, cos α)`.
//!
//! Line 1 passes through O along `d₁ = (cos β, 0, sin β)`; with `s = d₁·C` the centre-to-contact
//! vector is `ρ₁ = s d₁ − C` (always `⟂ d₁`), `r₁ = |ρ₁|`, `n₁ = ρ₁ / r₁`. Line 2 passes through
//! `(0, a, 0)` along `Ox`: `ρ₂ = (0, a − Y, −Z)`, `r₂ = |ρ₂|`, `n₂ = ρ₂ / r₂`.
//!
//! - touch1, `φ₁ = r₁ − R`: `∂φ₁/∂C = −n₁` (because `ρ₁ ⟂ d₁`). Row `A₀ = (−n₁, 0)`;
//!   `b₀ = −v'(∂²φ₁/∂C²)v = −(|ρ̇₁|² − (n₁·ρ̇₁)²) / r₁` with `ρ̇₁ = (d₁·v) d₁ − v`, i.e.
//!   `b₀ = −(|v|² − (d₁·v)² − (n₁·v)²) / r₁`.
//! - touch2, `φ₂ = r₂ − R`: `A₁ = (−n₂, 0)` (its x-entry is 0),
//!   `b₁ = −(v_Y² + v_Z² − (n₂·v)²) / r₂`.
//! - roll1, `v + ω × ρ₁ = 0`: rows `A₂..₄ = [I₃, −[ρ₁]×]`, `b₂..₄ = −ω × ρ̇₁`.
//!
//! # What is implemented
//!
//! The model has **one mode, S2** (index 0 here; index 1 in the generated model) and `C = Const<5>`.
//! Every trait method is implemented for it: `rates`, `mass`, `force`, `constraint_accel` (the
//! right-hand side), and also `position_residual`, `position_jacobian`, `velocity_residual`,
//! `reaction_basis` (R₁ free, μ₂ along ρ₂), `conditions`, `gaps`, `outputs`, initial values, so
//! that a whole [`simulate`](mechgen_runtime::simulate()) runs on it. Any other mode index panics
//! (like the generated code does for an index out of range). S2 has **no release targets**
//! (`ModeInfo::releases` is empty): a simulation in which a contact releases stops with an error
//! — the benchmark's run (`t_end = 1`) ends long before the first release (t ≈ 3.66).

use mechgen_models::sphere_skew_lines::Params;
use mechgen_runtime::nalgebra::{Const, DMatrix, OMatrix, OVector};
use mechgen_runtime::{
    ConstraintInfo, ConstraintKind, ContactInfo, Dims, ModeInfo, Model, ModelInfo, ParamInfo,
    ReactionInfo, ReactionKind,
};

/// Parameter names in the order of the model file (and of the generated `INFO`).
const PARAMS: &[ParamInfo] = &[
    ParamInfo { name: "m", default: 1.0 },
    ParamInfo { name: "R", default: 2.0 },
    ParamInfo { name: "a", default: 3.0 },
    ParamInfo { name: "beta", default: std::f64::consts::PI / 6.0 },
    ParamInfo { name: "alpha", default: std::f64::consts::PI / 12.0 },
    ParamInfo { name: "g", default: 9.81 },
    ParamInfo { name: "X0", default: 2.5 },
    ParamInfo { name: "omega0", default: -1.55 },
];

/// The description of the hand-written model: mode S2 only.
pub static INFO: ModelInfo = ModelInfo {
    name: "sphere_skew_lines (hand-written, S2)",
    doc: "Heavy sphere on two skew lines, mode S2 only (rolling on line 1, sliding on line 2), written by hand.",
    coordinates: &["X", "Y", "Z"],
    velocities: &["vX", "vY", "vZ", "wx", "wy", "wz"],
    parameters: PARAMS,
    constraints: &[
        ConstraintInfo { name: "touch1", kind: ConstraintKind::Position, rows: 1 },
        ConstraintInfo { name: "touch2", kind: ConstraintKind::Position, rows: 1 },
        ConstraintInfo { name: "roll1", kind: ConstraintKind::Velocity, rows: 3 },
    ],
    modes: &[ModeInfo {
        name: "S2",
        constraints: &[0, 1, 2],
        rows: 5,
        position_rows: 2,
        reactions: &[0, 1],
        reaction_columns: 4,
        conditions: &[0, 1],
        releases: &[],
        closures: &[],
        implicit: false, kernel: true, blocks: &[],
    }],
    default_mode: 0,
    default_mode_auto: false,
    outputs: &["omega_c1c2", "v_c1", "v_c2x", "energy", "dist_c1c2"],
    fixed_coordinates: &[true, false, false],
    reactions: &[
        ReactionInfo { name: "R1", contact: 0, kind: ReactionKind::Free, columns: 3, constraints: &[0, 2], has_condition: true },
        ReactionInfo { name: "mu2", contact: 1, kind: ReactionKind::Direction, columns: 1, constraints: &[1], has_condition: true },
    ],
    contacts: &[
        ContactInfo { name: "line1", constraints: &[0, 2], has_gap: true, restitution: 0.0, closes: &[0, 2], capture_velocity: None },
        ContactInfo { name: "line2", constraints: &[1], has_gap: true, restitution: 0.0, closes: &[1], capture_velocity: None },
    ],
    events: &[],
    invariants: &[],
    max_reaction_columns: 4,
    mass_diagonal: true,
};

/// Values that depend on the parameters only, computed once by [`SphereS2::new`] and
/// [`Model::set_param`].
#[derive(Clone, Copy, Debug)]
struct Hoisted {
    /// `d₁ = (cb, 0, sb)`.
    cb: f64,
    sb: f64,
    /// `I = 2 m R² / 5`.
    inertia: f64,
    /// `F = (fx, 0, fz, 0, 0, 0) = −m g up`.
    fx: f64,
    fz: f64,
    /// The diagonal of `M⁻¹`: `(1/m, 1/m, 1/m, 1/I, 1/I, 1/I)`.
    inv_mass: [f64; 6],
}

impl Hoisted {
    fn new(p: &Params) -> Self {
        let (sb, cb) = p.beta.sin_cos();
        let (sa, ca) = p.alpha.sin_cos();
        let mg = p.m * p.g;
        let inertia = 0.4 * p.m * p.R * p.R;
        let (im, ii) = (1.0 / p.m, 1.0 / inertia);
        Self { cb, sb, inertia, fx: mg * sa, fz: -mg * ca, inv_mass: [im, im, im, ii, ii, ii] }
    }
}

/// The sphere on two skew lines in mode S2, by hand (see the module documentation).
#[derive(Clone, Debug)]
pub struct SphereS2 {
    p: Params,
    k: Hoisted,
}

impl SphereS2 {
    pub fn new(p: Params) -> Self {
        Self { k: Hoisted::new(&p), p }
    }
    pub fn params(&self) -> &Params {
        &self.p
    }

    /// `ρ₁ = (d₁·C) d₁ − C`.
    #[inline(always)]
    fn rho1(&self, q: &OVector<f64, Const<3>>) -> [f64; 3] {
        let Hoisted { cb, sb, .. } = self.k;
        let s = cb * q[0] + sb * q[2];
        [cb * s - q[0], -q[1], sb * s - q[2]]
    }

    fn check_mode(mode: usize) {
        assert!(
            mode == 0,
            "mode index out of range (the hand-written sphere has mode S2 = 0 only)"
        );
    }
}

impl Default for SphereS2 {
    fn default() -> Self {
        Self::new(Params::default())
    }
}

type V3 = OVector<f64, Const<3>>;
type V6 = OVector<f64, Const<6>>;

/// The rank decision of S2 at the initial state, in the pivot order of the reaction solve: rows
/// 0, 2, 4 and 1 are the basis, row 3 depends on them (S2's 5 rows have rank 4). The generated
/// kernel expects the decision the build found; `studies/tests/it/hand_written.rs` checks that both are it.
pub const S2_DECISION: ([usize; 5], usize) = ([0, 2, 4, 1, 3], 4);
// `kernel_accel` sums `λ` in the order a rank-4 decision produces it.
const _: () = assert!(S2_DECISION.1 == 4);

impl Model for SphereS2 {
    type Q = Const<3>;
    type U = Const<6>;
    type C = Const<5>;
    type X = Const<9>;

    fn info(&self) -> &'static ModelInfo {
        &INFO
    }
    fn dims(&self) -> Dims<Self::Q, Self::U, Self::C, Self::X> {
        Dims { q: Const, u: Const, c: Const, x: Const }
    }

    fn param(&self, index: usize) -> f64 {
        let p = &self.p;
        match index {
            0 => p.m,
            1 => p.R,
            2 => p.a,
            3 => p.beta,
            4 => p.alpha,
            5 => p.g,
            6 => p.X0,
            7 => p.omega0,
            _ => panic!("parameter index out of range"),
        }
    }
    fn set_param(&mut self, index: usize, value: f64) {
        let p = &mut self.p;
        match index {
            0 => p.m = value,
            1 => p.R = value,
            2 => p.a = value,
            3 => p.beta = value,
            4 => p.alpha = value,
            5 => p.g = value,
            6 => p.X0 = value,
            7 => p.omega0 = value,
            _ => panic!("parameter index out of range"),
        }
        self.k = Hoisted::new(&self.p);
    }

    #[inline]
    fn rates(&self, _t: f64, _q: &V3, u: &V6, qdot: &mut V3) {
        qdot[0] = u[0];
        qdot[1] = u[1];
        qdot[2] = u[2];
    }

    #[inline]
    fn mass(&self, _t: f64, _q: &V3, m: &mut OMatrix<f64, Const<6>, Const<6>>) {
        let (mm, i) = (self.p.m, self.k.inertia);
        m.fill(0.0);
        m[(0, 0)] = mm;
        m[(1, 1)] = mm;
        m[(2, 2)] = mm;
        m[(3, 3)] = i;
        m[(4, 4)] = i;
        m[(5, 5)] = i;
    }

    #[inline]
    fn force(&self, _t: f64, _q: &V3, _u: &V6, f: &mut V6) {
        f.fill(0.0);
        f[0] = self.k.fx;
        f[2] = self.k.fz;
    }

    #[inline]
    fn constraint_accel(
        &self,
        mode: usize,
        _t: f64,
        q: &V3,
        u: &V6,
        a: &mut OMatrix<f64, Const<5>, Const<6>>,
        b: &mut OVector<f64, Const<5>>,
    ) -> usize {
        Self::check_mode(mode);
        let Hoisted { cb, sb, .. } = self.k;
        let (y, z) = (q[1], q[2]);
        let (vx, vy, vz, wx, wy, wz) = (u[0], u[1], u[2], u[3], u[4], u[5]);
        // Line 1.
        let [px, py, pz] = self.rho1(q);
        let inv1 = 1.0 / (px * px + py * py + pz * pz).sqrt();
        let (n1x, n1y, n1z) = (px * inv1, py * inv1, pz * inv1);
        let dv = cb * vx + sb * vz;
        let nv1 = n1x * vx + n1y * vy + n1z * vz;
        let vyz2 = vy * vy + vz * vz;
        // Line 2: ρ₂ = (0, a − Y, −Z).
        let (qy, qz) = (self.p.a - y, -z);
        let inv2 = 1.0 / (qy * qy + qz * qz).sqrt();
        let (n2y, n2z) = (qy * inv2, qz * inv2);
        let nv2 = n2y * vy + n2z * vz;
        // ρ̇₁ = (d₁·v) d₁ − v.
        let (rx, ry, rz) = (dv * cb - vx, -vy, dv * sb - vz);

        a.fill(0.0);
        // touch1
        a[(0, 0)] = -n1x;
        a[(0, 1)] = -n1y;
        a[(0, 2)] = -n1z;
        b[0] = -(vx * vx + vyz2 - dv * dv - nv1 * nv1) * inv1;
        // touch2
        a[(1, 1)] = -n2y;
        a[(1, 2)] = -n2z;
        b[1] = -(vyz2 - nv2 * nv2) * inv2;
        // roll1: v + ω × ρ₁ = v − [ρ₁]× ω.
        a[(2, 0)] = 1.0;
        a[(2, 4)] = pz;
        a[(2, 5)] = -py;
        a[(3, 1)] = 1.0;
        a[(3, 3)] = -pz;
        a[(3, 5)] = px;
        a[(4, 2)] = 1.0;
        a[(4, 3)] = py;
        a[(4, 4)] = -px;
        // b = −ω × ρ̇₁
        b[2] = wz * ry - wy * rz;
        b[3] = wx * rz - wz * rx;
        b[4] = wy * rx - wx * ry;
        5
    }

    fn position_residual(
        &self,
        mode: usize,
        _t: f64,
        q: &V3,
        phi: &mut OVector<f64, Const<5>>,
    ) -> usize {
        Self::check_mode(mode);
        let [px, py, pz] = self.rho1(q);
        phi[0] = (px * px + py * py + pz * pz).sqrt() - self.p.R;
        let (qy, qz) = (self.p.a - q[1], -q[2]);
        phi[1] = (qy * qy + qz * qz).sqrt() - self.p.R;
        2
    }

    fn position_jacobian(
        &self,
        mode: usize,
        _t: f64,
        q: &V3,
        jac: &mut OMatrix<f64, Const<5>, Const<3>>,
    ) -> usize {
        Self::check_mode(mode);
        let [px, py, pz] = self.rho1(q);
        let inv1 = 1.0 / (px * px + py * py + pz * pz).sqrt();
        let (qy, qz) = (self.p.a - q[1], -q[2]);
        let inv2 = 1.0 / (qy * qy + qz * qz).sqrt();
        jac[(0, 0)] = -px * inv1;
        jac[(0, 1)] = -py * inv1;
        jac[(0, 2)] = -pz * inv1;
        jac[(1, 0)] = 0.0;
        jac[(1, 1)] = -qy * inv2;
        jac[(1, 2)] = -qz * inv2;
        2
    }

    fn velocity_residual(
        &self,
        mode: usize,
        _t: f64,
        q: &V3,
        u: &V6,
        r: &mut OVector<f64, Const<5>>,
    ) -> usize {
        Self::check_mode(mode);
        let [px, py, pz] = self.rho1(q);
        let inv1 = 1.0 / (px * px + py * py + pz * pz).sqrt();
        let (qy, qz) = (self.p.a - q[1], -q[2]);
        let inv2 = 1.0 / (qy * qy + qz * qz).sqrt();
        let (vx, vy, vz, wx, wy, wz) = (u[0], u[1], u[2], u[3], u[4], u[5]);
        r[0] = -(px * vx + py * vy + pz * vz) * inv1;
        r[1] = -(qy * vy + qz * vz) * inv2;
        r[2] = vx + wy * pz - wz * py;
        r[3] = vy + wz * px - wx * pz;
        r[4] = vz + wx * py - wy * px;
        5
    }

    fn outputs(&self, _t: f64, q: &V3, u: &V6, out: &mut [f64]) {
        let [px, py, pz] = self.rho1(q);
        let (vx, vy, vz, wx, wy, wz) = (u[0], u[1], u[2], u[3], u[4], u[5]);
        // C₂ − C₁ = ρ₂ − ρ₁.
        let (ex, ey, ez) = (-px, self.p.a - q[1] - py, -q[2] - pz);
        let d = (ex * ex + ey * ey + ez * ez).sqrt();
        out[0] = (wx * ex + wy * ey + wz * ez) / d;
        let (c1x, c1y, c1z) =
            (vx + wy * pz - wz * py, vy + wz * px - wx * pz, vz + wx * py - wy * px);
        out[1] = (c1x * c1x + c1y * c1y + c1z * c1z).sqrt();
        // (v + ω × ρ₂)_x with ρ₂ = (0, a − Y, −Z).
        out[2] = vx + wy * (-q[2]) - wz * (self.p.a - q[1]);
        let (sa, ca) = self.p.alpha.sin_cos();
        out[3] = 0.5 * self.p.m * (vx * vx + vy * vy + vz * vz)
            + 0.5 * self.k.inertia * (wx * wx + wy * wy + wz * wz)
            + self.p.m * self.p.g * (-sa * q[0] + ca * q[2]);
        out[4] = d;
    }

    fn reaction_basis(&self, mode: usize, _t: f64, q: &V3, _u: &V6, h: &mut DMatrix<f64>) -> usize {
        Self::check_mode(mode);
        let [px, py, pz] = self.rho1(q);
        h.view_mut((0, 0), (6, 4)).fill(0.0);
        // R₁: (∂v_P₁/∂u)' = [I₃; [ρ₁]×].
        h[(0, 0)] = 1.0;
        h[(1, 1)] = 1.0;
        h[(2, 2)] = 1.0;
        h[(3, 1)] = -pz;
        h[(3, 2)] = py;
        h[(4, 0)] = pz;
        h[(4, 2)] = -px;
        h[(5, 0)] = -py;
        h[(5, 1)] = px;
        // μ₂: [I₃; [ρ₂]×] ρ₂ = (ρ₂, 0).
        h[(1, 3)] = self.p.a - q[1];
        h[(2, 3)] = -q[2];
        4
    }

    fn conditions(&self, mode: usize, _t: f64, q: &V3, _u: &V6, x: &[f64], g: &mut [f64]) -> usize {
        Self::check_mode(mode);
        let [px, py, pz] = self.rho1(q);
        g[0] = -(px * x[0] + py * x[1] + pz * x[2]);
        g[1] = -x[3];
        2
    }

    fn gaps(&self, _t: f64, q: &V3, g: &mut [f64]) {
        let [px, py, pz] = self.rho1(q);
        g[0] = (px * px + py * py + pz * pz).sqrt() - self.p.R;
        let (qy, qz) = (self.p.a - q[1], -q[2]);
        g[1] = (qy * qy + qz * qz).sqrt() - self.p.R;
    }

    fn events(&self, _t: f64, _q: &V3, _u: &V6, _e: &mut [f64]) {}

    fn initial_coordinates(&self, q: &mut V3) {
        q[0] = self.p.X0;
        q[1] = 2.0;
        q[2] = 1.7;
    }

    fn initial_velocities(&self, _t: f64, q: &V3, u: &mut V6) {
        let [px, py, pz] = self.rho1(q);
        // e₁₂ = (C₂ − C₁)/|C₂ − C₁|, ω₀ = omega0 e₁₂, v₀ = −ω₀ × ρ₁.
        let (ex, ey, ez) = (-px, self.p.a - q[1] - py, -q[2] - pz);
        let s = self.p.omega0 / (ex * ex + ey * ey + ez * ez).sqrt();
        let (wx, wy, wz) = (s * ex, s * ey, s * ez);
        u[0] = -(wy * pz - wz * py);
        u[1] = -(wz * px - wx * pz);
        u[2] = -(wx * py - wy * px);
        u[3] = wx;
        u[4] = wy;
        u[5] = wz;
    }

    /// The reaction kernel by hand: `A`, `b` as in `constraint_accel`, `M⁻¹` the hoisted diagonal,
    /// `G = A M⁻¹ A'` and `c = b − A M⁻¹ F` over fixed-size arrays, then the same run-time rank
    /// decision as the generated kernel (`solve_kernel_expecting::<5>`, expecting the decision
    /// at the initial state, [`S2_DECISION`]).
    fn kernel_accel(
        &self,
        mode: usize,
        t: f64,
        q: &V3,
        u: &V6,
        ctx: &mut mechgen_runtime::__private::KernelContext,
        udot: &mut V6,
        reaction: &mut V6,
    ) -> Option<
        Result<mechgen_runtime::reaction::ReactionStats, mechgen_runtime::reaction::ReactionError>,
    > {
        let mut a = OMatrix::<f64, Const<5>, Const<6>>::zeros();
        let mut b = OVector::<f64, Const<5>>::zeros();
        self.constraint_accel(mode, t, q, u, &mut a, &mut b);
        let w = &self.k.inv_mass;
        // a_free = M⁻¹F: F = (fx, 0, fz, 0, 0, 0).
        let af = [self.k.fx * w[0], 0.0, self.k.fz * w[2], 0.0, 0.0, 0.0];
        let mut g = [[0.0; 5]; 5];
        let mut c = [0.0; 5];
        for i in 0..5 {
            for j in 0..=i {
                let gij = (0..6).map(|k| a[(i, k)] * a[(j, k)] * w[k]).sum::<f64>();
                g[i][j] = gij;
                g[j][i] = gij;
            }
            c[i] = b[i] - a[(i, 0)] * af[0] - a[(i, 2)] * af[2];
        }
        let (order, rank) = S2_DECISION;
        let (lambda, stats) = match mechgen_runtime::__private::solve_kernel_expecting::<5>(
            &g, &c, ctx, &order, rank,
        ) {
            Ok(solved) => solved,
            Err(e) => return Some(Err(e)),
        };
        // λ in the order the solve produces it: the row left out (λ = 0) first, then the pivot
        // rows in reverse pivot order (the back substitution's), so that each sum waits for the
        // last λ_i only. With rank 4 of 5 that is the decision's order reversed.
        let arrival: [usize; 5] = std::array::from_fn(|k| order[4 - k]);
        for k in 0..6 {
            let r = arrival.iter().map(|&i| a[(i, k)] * lambda[i]).sum::<f64>();
            reaction[k] = r;
            udot[k] = af[k] + w[k] * r;
        }
        Some(Ok(stats))
    }
}
