//! The problem families of the accuracy study: inputs `(M, F, A, b)` of one parameter each that
//! approach a singular or badly scaled configuration in a controlled way (a four-bar through its
//! change point, in two forms of the same constraints; a redundant lever with a manufacturing
//! error; a light body between heavy ones, in two arrangements). Each family says, in its doc,
//! which way `G = A M⁻¹ A'` degenerates, since that is what the study compares the formulas on.

use nalgebra::{DMatrix, DVector};

/// Standard gravity used by the mechanical families.
const GRAVITY: f64 = 9.81;

/// One set of inputs `M u̇ = F + A'λ`, `A u̇ = b`; the `f64` values are the exact inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// `M` (`n × n`, symmetric positive definite).
    pub mass: DMatrix<f64>,
    /// `F` (`n`).
    pub force: DVector<f64>,
    /// `A` (`m × n`).
    pub a: DMatrix<f64>,
    /// `b` (`m`).
    pub b: DVector<f64>,
    /// For exactly redundant inputs: a set of rows that are independent and span the others
    /// exactly (in real arithmetic on the `f64` values). The reference is computed from these rows
    /// only, which gives the same `A'λ` because `c` is consistent.
    pub independent_rows: Option<Vec<usize>>,
    /// `M` is diagonal by structure; the runtime is told so, as `ReactionSolver::for_model` does.
    pub diagonal_mass: bool,
}

impl Problem {
    pub fn rows(&self) -> usize {
        self.a.nrows()
    }
}

/// The parallelogram four-bar linkage in link angles `θ = (θ1, θ2, θ3)`: the crank (length `a`)
/// turns about the origin, the coupler (`b`) joins the crank's tip to the rocker's tip, the rocker
/// (`c`) turns about the ground pivot `(d, 0)`; angles are measured from the ground line `x`, `y`
/// points up, gravity is `−g y`.
///
/// The loop is cut at the coupler–rocker joint, so the coordinates are those of an open chain (a
/// double pendulum crank + coupler, and a simple pendulum rocker) and the joint is the constraint
/// `φ(θ) = 0`:
///
/// ```text
/// φ1 = a cos θ1 + b cos θ2 − c cos θ3 − d
/// φ2 = a sin θ1 + b sin θ2 − c sin θ3
/// ```
///
/// Each link is a uniform rod of mass `m_i` (inertia `m_i ℓ_i² / 12` about its centre). By hand:
/// - `A = ∂φ/∂θ = [[−a s1, −b s2, c s3], [a c1, b c2, −c c3]]` (`s_i = sin θi`, `c_i = cos θi`);
/// - `b = −(∂(A θ̇)/∂θ) θ̇ = −Ȧ θ̇ = [a c1 θ̇1² + b c2 θ̇2² − c c3 θ̇3², a s1 θ̇1² + b s2 θ̇2² − c s3 θ̇3²]`;
/// - `T = ½ θ̇' M θ̇` with the coupler's centre at `a e(θ1) + (b/2) e(θ2)`:
///   `M11 = m1 a²/3 + m2 a²`, `M12 = M21 = k cos(θ1 − θ2)` with `k = m2 a b / 2`,
///   `M22 = m2 b²/3`, `M33 = m3 c²/3`, the rest zero;
/// - `F = −∂V/∂θ + ∂T/∂θ − Ṁ θ̇` (Lagrange's equations with everything but `M θ̈` moved right):
///   `F1 = −(m1/2 + m2) g a c1 − k sin(θ1 − θ2) θ̇2²`, `F2 = −m2 g (b/2) c2 + k sin(θ1 − θ2) θ̇1²`,
///   `F3 = −m3 g (c/2) c3`.
///
/// (The unit tests check `A`, `b` and `F` against finite differences of `φ`, `T` and `V`.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FourBar {
    pub crank: f64,
    pub coupler: f64,
    pub rocker: f64,
    pub ground: f64,
    /// Masses of crank, coupler and rocker.
    pub masses: [f64; 3],
    pub gravity: f64,
}

impl FourBar {
    /// Crank 1, coupler 2, rocker 1, ground 2, rods of unit mass per length: a parallelogram,
    /// whose change point (all links on the ground line) is at `θ = 0`.
    pub const PARALLELOGRAM: FourBar = FourBar {
        crank: 1.0,
        coupler: 2.0,
        rocker: 1.0,
        ground: 2.0,
        masses: [1.0, 2.0, 1.0],
        gravity: GRAVITY,
    };

    /// The loop-closure residual `φ(θ)`.
    pub fn closure(&self, th: [f64; 3]) -> [f64; 2] {
        let (a, b, c, d) = (self.crank, self.coupler, self.rocker, self.ground);
        [
            a * th[0].cos() + b * th[1].cos() - c * th[2].cos() - d,
            a * th[0].sin() + b * th[1].sin() - c * th[2].sin(),
        ]
    }

    /// `A = ∂φ/∂θ` (2 × 3).
    pub fn jacobian(&self, th: [f64; 3]) -> DMatrix<f64> {
        let (a, b, c) = (self.crank, self.coupler, self.rocker);
        let (s1, c1) = th[0].sin_cos();
        let (s2, c2) = th[1].sin_cos();
        let (s3, c3) = th[2].sin_cos();
        DMatrix::from_row_slice(2, 3, &[-a * s1, -b * s2, c * s3, a * c1, b * c2, -c * c3])
    }

    /// The convective term `b = −(∂(A θ̇)/∂θ) θ̇` of `A θ̈ = b`.
    pub fn convective(&self, th: [f64; 3], w: [f64; 3]) -> DVector<f64> {
        let (a, b, c) = (self.crank, self.coupler, self.rocker);
        let (s1, c1) = th[0].sin_cos();
        let (s2, c2) = th[1].sin_cos();
        let (s3, c3) = th[2].sin_cos();
        let (w1, w2, w3) = (w[0] * w[0], w[1] * w[1], w[2] * w[2]);
        DVector::from_column_slice(&[
            a * c1 * w1 + b * c2 * w2 - c * c3 * w3,
            a * s1 * w1 + b * s2 * w2 - c * s3 * w3,
        ])
    }

    /// `k = m2 a b / 2`, the amplitude of the crank–coupler coupling `M12 = k cos(θ1 − θ2)`.
    fn coupling(&self) -> f64 {
        self.masses[1] * self.crank * self.coupler / 2.0
    }

    /// The mass matrix `M(θ)` of the open chain.
    pub fn mass_matrix(&self, th: [f64; 3]) -> DMatrix<f64> {
        let [m1, m2, m3] = self.masses;
        let (a, b, c) = (self.crank, self.coupler, self.rocker);
        let m12 = self.coupling() * (th[0] - th[1]).cos();
        DMatrix::from_row_slice(
            3,
            3,
            &[
                m1 * a * a / 3.0 + m2 * a * a,
                m12,
                0.0,
                m12,
                m2 * b * b / 3.0,
                0.0,
                0.0,
                0.0,
                m3 * c * c / 3.0,
            ],
        )
    }

    /// Kinetic energy, from the link motions directly (not through [`mass_matrix`](Self::mass_matrix)),
    /// so that the test comparing the two checks the derivation.
    pub fn kinetic_energy(&self, th: [f64; 3], w: [f64; 3]) -> f64 {
        let [m1, m2, m3] = self.masses;
        let (a, b, c) = (self.crank, self.coupler, self.rocker);
        // Rods rotating about a fixed end: ½ (m ℓ²/3) ω².
        let crank = 0.5 * m1 * a * a / 3.0 * w[0] * w[0];
        let rocker = 0.5 * m3 * c * c / 3.0 * w[2] * w[2];
        // Coupler: translation of its centre plus rotation about it.
        let vx = -a * th[0].sin() * w[0] - 0.5 * b * th[1].sin() * w[1];
        let vy = a * th[0].cos() * w[0] + 0.5 * b * th[1].cos() * w[1];
        let coupler = 0.5 * m2 * (vx * vx + vy * vy) + 0.5 * m2 * b * b / 12.0 * w[1] * w[1];
        crank + coupler + rocker
    }

    /// Potential energy of gravity (centres of the rods at their midpoints).
    pub fn potential(&self, th: [f64; 3]) -> f64 {
        let [m1, m2, m3] = self.masses;
        let (a, b, c, g) = (self.crank, self.coupler, self.rocker, self.gravity);
        g * (m1 * 0.5 * a * th[0].sin()
            + m2 * (a * th[0].sin() + 0.5 * b * th[1].sin())
            + m3 * 0.5 * c * th[2].sin())
    }

    /// `F = −∂V/∂θ + ∂T/∂θ − Ṁ θ̇`: gravity torques and the velocity terms of the open chain.
    pub fn force(&self, th: [f64; 3], w: [f64; 3]) -> DVector<f64> {
        let [m1, m2, m3] = self.masses;
        let (a, b, c, g) = (self.crank, self.coupler, self.rocker, self.gravity);
        let ks = self.coupling() * (th[0] - th[1]).sin();
        DVector::from_column_slice(&[
            -(0.5 * m1 + m2) * g * a * th[0].cos() - ks * w[1] * w[1],
            -m2 * g * 0.5 * b * th[1].cos() + ks * w[0] * w[0],
            -m3 * g * 0.5 * c * th[2].cos(),
        ])
    }

    pub fn problem(&self, th: [f64; 3], w: [f64; 3]) -> Problem {
        Problem {
            mass: self.mass_matrix(th),
            force: self.force(th, w),
            a: self.jacobian(th),
            b: self.convective(th, w),
            independent_rows: None,
            diagonal_mass: false,
        }
    }
}

/// The parallelogram at `θ = (δ, 0, δ)`, moving on its parallelogram branch `θ̇ = (1, 0, 1)`
/// (`A θ̇ = 0` there exactly: the crank and rocker columns of `A` are opposite). As `δ → 0` the
/// first row of `A`, `sin δ (−1, 0, 1)`, vanishes: `A` becomes rank 1 at the change point and
/// `cond G` grows like `1/δ²`. For every `δ > 0` that row still says `θ̈1 = θ̈3` (divided by
/// `sin δ`); a rank-1 decision drops it, and the study measures what that costs.
///
/// In this form the near-singularity is a scaling of one row (the row itself shrinks), which
/// Cholesky does not see; [`four_bar_rotated`] is the same linkage with rows that do not shrink.
pub fn four_bar(delta: f64) -> Problem {
    FourBar::PARALLELOGRAM.problem([delta, 0.0, delta], [1.0, 0.0, 1.0])
}

/// [`four_bar`] with the loop-closure equations rotated by 45°, `φ̃ = R φ`: the same constraints
/// and the same exact reaction, but both rows of `R A` stay of size 1 and become parallel as
/// `δ → 0`, so the near-singularity is no longer a row scaling (`cond Ĝ ≈ cond G`). Which of the
/// two forms a model has depends only on how its constraint equations happen to be written.
/// (`R A θ̇ = 0` still holds exactly: the rounded first and third entries of each row are
/// negatives of each other.)
pub fn four_bar_rotated(delta: f64) -> Problem {
    let mut p = four_bar(delta);
    let r = std::f64::consts::FRAC_1_SQRT_2;
    let rotation = DMatrix::from_row_slice(2, 2, &[r, r, -r, r]);
    p.a = &rotation * &p.a;
    p.b = &rotation * &p.b;
    p
}

/// Four sliders `x1 … x4` on parallel vertical guides, masses `(1.3, 0.7, 2.1, 1.7)`, applied forces
/// (gravity and a spring pushing slider 2 up), three levers:
/// - lever 1 has its middle on slider 2 and its ends on sliders 1 and 3: `x1 − 2 x2 + x3 = 0`;
/// - an actuator drives slider 4 against slider 2: `ẍ2 − ẍ4 = 1/2`;
/// - lever 3, redundant by design (added for stiffness, like the seed's second rolling contact
///   in mode S1): slider 4 at the middle of 1 and 3, `x1 + x3 − 2 x4 = …`, i.e. row 1 + 2 · row 2;
///   with a manufacturing error it also picks up slider 2 with an arm `ε`: row 3 = `(1, ε, 1, −2)`.
///
/// The coefficients are dyadic (and `b3 = b1 + 2 b2` exactly), so at `ε = 0` the third row is
/// exactly dependent in `f64` and `c` is exactly consistent. For `ε > 0` the third row is an
/// independent constraint: combined with the others it says `ε ẍ2 = 0`, i.e. `ẍ2 = 0` whatever
/// the size of `ε`, so the exact reaction differs from the `ε = 0` one by `O(1)` and does not tend
/// to it. The runtime's rank decision (pivot of row 3 below `rank_tol_rel · max G_ii`, the pivot
/// being `≈ ε² |e₂' L^{-T}|²_⊥`) therefore switches from "independent" to "redundant" at
/// `ε ≈ sqrt(rank_tol_rel · max G_ii) / |e₂' L^{-T}|_⊥`; the study locates it by bisection.
pub fn redundant_levers(eps: f64) -> Problem {
    let masses = [1.3, 0.7, 2.1, 1.7];
    let force: Vec<f64> = masses
        .iter()
        .enumerate()
        .map(|(i, m)| -m * GRAVITY + if i == 1 { 15.0 } else { 0.0 })
        .collect();
    Problem {
        mass: DMatrix::from_diagonal(&DVector::from_column_slice(&masses)),
        force: DVector::from_vec(force),
        a: DMatrix::from_row_slice(
            3,
            4,
            &[1.0, -2.0, 1.0, 0.0, 0.0, 1.0, 0.0, -1.0, 1.0, eps, 1.0, -2.0],
        ),
        b: DVector::from_column_slice(&[0.0, 0.5, 1.0]),
        independent_rows: (eps == 0.0).then(|| vec![0, 1]),
        diagonal_mass: true,
    }
}

/// Two heavy blocks (masses 1.3 and 0.7) coupled through a light body of mass `μ`, all moving
/// vertically: block 1 and the light body hang on the two ends of a rope over a fixed pulley
/// (`x1 + x3 = const`), block 2 hangs from the light body on a rod (`x2 − x3 = const`). A fixed,
/// well-conditioned `A`; the light body is in both constraints, so
/// `G = [[1/1.3 + 1/μ, −1/μ], [−1/μ, 1/0.7 + 1/μ]]` has eigenvalues `≈ 2/μ` and `≈ 1.1`:
/// `cond G ∝ 1/μ` comes from `M` alone and is not a scaling of rows (the small eigenvalue lives
/// in the difference of entries of size `1/μ`, whose rounding loses the heavy masses' `1/m`).
/// The heavy masses are not dyadic on purpose: with `1` and `2`, `1/m + 1/μ` would be formed
/// exactly and hide the effect.
pub fn light_coupler(mu: f64) -> Problem {
    let masses = [1.3, 0.7, mu];
    Problem {
        mass: DMatrix::from_diagonal(&DVector::from_column_slice(&masses)),
        force: DVector::from_iterator(3, masses.iter().map(|m| -m * GRAVITY)),
        a: DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 1.0, 0.0, 1.0, -1.0]),
        b: DVector::zeros(2),
        independent_rows: None,
        diagonal_mass: true,
    }
}

/// Two heavy blocks (masses 1.3 and 0.7) on a rope over a fixed pulley (`x1 + x2 = const`), and a
/// light differential (two bodies of masses `μ`, `1.9 μ`) hanging from block 2
/// (`x2 + x3 − x4 = const`). Here `G ≈ diag(1, 1/√μ) G̃ diag(1, 1/√μ)` with a well-conditioned
/// `G̃`: `cond G ∝ 1/μ` is a scaling of the second row, which Cholesky (and a QR of `B'`) does not
/// see; but a rank test relative to `max G_ii` does.
pub fn light_differential(mu: f64) -> Problem {
    let masses = [1.3, 0.7, mu, 1.9 * mu];
    Problem {
        mass: DMatrix::from_diagonal(&DVector::from_column_slice(&masses)),
        force: DVector::from_iterator(4, masses.iter().map(|m| -m * GRAVITY)),
        a: DMatrix::from_row_slice(2, 4, &[1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, -1.0]),
        b: DVector::zeros(2),
        independent_rows: None,
        diagonal_mass: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: f64 = 1e-6;

    fn shifted(th: [f64; 3], dir: [f64; 3], h: f64) -> [f64; 3] {
        [th[0] + h * dir[0], th[1] + h * dir[1], th[2] + h * dir[2]]
    }

    fn unit(i: usize) -> [f64; 3] {
        let mut e = [0.0; 3];
        e[i] = 1.0;
        e
    }

    /// A generic configuration off the parallelogram branch, so that no term vanishes.
    const TH: [f64; 3] = [0.7, -0.4, 1.9];
    const W: [f64; 3] = [1.3, -0.6, 0.8];

    #[test]
    fn four_bar_jacobian_is_the_derivative_of_the_closure() {
        let fb = FourBar::PARALLELOGRAM;
        let a = fb.jacobian(TH);
        for j in 0..3 {
            let (p, m) =
                (fb.closure(shifted(TH, unit(j), H)), fb.closure(shifted(TH, unit(j), -H)));
            for i in 0..2 {
                assert!((a[(i, j)] - (p[i] - m[i]) / (2.0 * H)).abs() < 1e-8, "A[{i},{j}]");
            }
        }
    }

    #[test]
    fn four_bar_convective_term_is_minus_a_dot_times_rates() {
        let fb = FourBar::PARALLELOGRAM;
        let ad = (fb.jacobian(shifted(TH, W, H)) - fb.jacobian(shifted(TH, W, -H))) / (2.0 * H);
        let expected = -(ad * DVector::from_column_slice(&W));
        assert!((fb.convective(TH, W) - expected).amax() < 1e-8);
    }

    #[test]
    fn four_bar_mass_and_force_follow_from_the_energies() {
        let fb = FourBar::PARALLELOGRAM;
        let w = DVector::from_column_slice(&W);
        let m = fb.mass_matrix(TH);
        assert!((0.5 * w.dot(&(&m * &w)) - fb.kinetic_energy(TH, W)).abs() < 1e-13);
        // F = −∂V/∂θ + ∂T/∂θ − Ṁ θ̇, by central differences.
        let m_dot =
            (fb.mass_matrix(shifted(TH, W, H)) - fb.mass_matrix(shifted(TH, W, -H))) / (2.0 * H);
        let m_dot_w = m_dot * &w;
        let f = fb.force(TH, W);
        for i in 0..3 {
            let d = |g: &dyn Fn([f64; 3]) -> f64| {
                (g(shifted(TH, unit(i), H)) - g(shifted(TH, unit(i), -H))) / (2.0 * H)
            };
            let expected =
                -d(&|th| fb.potential(th)) + d(&|th| fb.kinetic_energy(th, W)) - m_dot_w[i];
            assert!((f[i] - expected).abs() < 1e-6, "F[{i}] = {} vs {expected}", f[i]);
        }
    }

    #[test]
    fn parallelogram_branch_is_exact() {
        let fb = FourBar::PARALLELOGRAM;
        for delta in [1e-1, 1e-5, 1e-8] {
            let th = [delta, 0.0, delta];
            assert_eq!(fb.closure(th), [0.0, 0.0]);
            let p = four_bar(delta);
            assert_eq!(&p.a * DVector::from_column_slice(&[1.0, 0.0, 1.0]), DVector::zeros(2));
            assert_eq!(p.b, DVector::zeros(2));
            assert!(p.mass.clone().cholesky().is_some());
            let q = four_bar_rotated(delta);
            assert_eq!(&q.a * DVector::from_column_slice(&[1.0, 0.0, 1.0]), DVector::zeros(2));
        }
    }

    #[test]
    fn redundant_row_is_exactly_dependent_at_zero() {
        let p = redundant_levers(0.0);
        let combined = p.a.row(0) + p.a.row(1) * 2.0;
        assert_eq!(p.a.row(2), combined);
        assert_eq!(p.b[2], p.b[0] + 2.0 * p.b[1]);
    }
}
