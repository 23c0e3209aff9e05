//! How accurate the reaction formulas of the seed paper (§2) are against the condition number.
//!
//! With free accelerations `a = M⁻¹F`, residual `c = b − A a` and `G = A M⁻¹ A'`, the generalized
//! reaction `A'λ` is computed for families of inputs `(M, F, A, b)` that approach a singular or
//! badly scaled configuration in a controlled way:
//!
//! - (2.6) `A' G⁻¹ c`: `G` formed in `f64` (as `B B'` with `B' = L⁻¹A'`, exactly as the runtime
//!   forms it, so that (2.6) and the runtime differ only in how `G` is solved), an unpivoted
//!   Cholesky of `G` with no rank decision;
//! - (2.5) `A' G⁺ c` as the runtime computes it: [`ReactionSolver`] with default options
//!   ([`ReactionMethod::Auto`]), and again with [`ReactionMethod::PseudoInverse`] forced;
//! - (2.4) `L B⁺ c` with `M = L L'`, `B = A L^{-T}`: `B⁺c` is the minimum-norm solution of
//!   `B x = c` from a Householder QR of `B'` with column pivoting, whose rank decision cuts at
//!   `|R_kk| ≤ 1e-12 |R_11|` (see [`B_RANK_TOL`]);
//! - the reference: the same (2.6) computation in double-double ([`Dd`]) from the same `f64`
//!   inputs (which are taken as exact), `G` of full row rank by construction, no rank decision,
//!   rounded to `f64` at the end. It is cross-checked against (2.4) in double-double
//!   ("ref Δ" in the table); both have an error of about `cond · 1e-32`.
//!
//! Every row reports `cond₂(G) = cond₂(B)²` and `cond₂(Ĝ)` of the equilibrated `Ĝ` (unit
//! diagonal; what governs a Cholesky, which is blind to a scaling of rows), both from singular
//! values of `B` computed in double-double; the exact smallest pivot of `G` relative to
//! `max G_ii`, pivoted and in the natural order (the numbers the runtime compares with
//! `rank_tol_rel` in its two factorizations); the relative error `|A'λ − ref| / |ref|` of each
//! formula; the rank the runtime decided, and its consistency residual or error.
//!
//! Where the runtime's rank decision changes inside a family's grid, the parameter where it
//! switches is located by bisection and the two bracketing values are added as rows.

// `mechgen stress` runs this study (its section "Dependent constraint gradients", through
// [`study`] and [`markdown_table`]), and so does tests/it/reaction_conditioning.rs.

use std::fmt::Write as _;

use mechgen_runtime::{ReactionError, ReactionMethod, ReactionOptions, ReactionSolver};
use nalgebra::{DMatrix, DVector, Dyn};

use super::double_double::Dd;
use super::linalg::{
    backward_substitution_transposed, cholesky, forward_substitution, gram, matmul,
    min_norm_solution, pivoted_qr, smallest_pivot_ratio, squared_condition, unit_columns, Real,
};

/// Machine epsilon of `f64` (`2⁻⁵²`), the unit of the error estimates.
pub const EPS: f64 = f64::EPSILON;

/// Relative cutoff of the rank decision of (2.4), on the diagonal of `R` (≈ singular values of
/// `B`). Why `1e-12` on `B` while the runtime uses `1e-12` on the pivots of `G`: the round-off
/// floor of an orthogonal factorization of `B` is about `n ε σ_max(B) ≈ 1e-15 σ_max`, so `1e-12`
/// keeps the same three orders of margin above round-off as the runtime's choice does above the
/// floor of `G` (`m ε max G_ii`). On the scale of `G` it is a pivot threshold of `1e-24`, which
/// is the point of (2.4): it can resolve near-dependent rows that `G` has already lost.
pub const B_RANK_TOL: f64 = 1e-12;

/// Standard gravity used by the mechanical families.
const GRAVITY: f64 = 9.81;

// ---------------------------------------------------------------------------------------------
// The inputs
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// The formulas
// ---------------------------------------------------------------------------------------------

/// What every formula starts from, for a subset of the rows of `A`.
struct Prepared<T> {
    /// `M = L L'`.
    l: DMatrix<T>,
    /// `A'` (`n × rows`).
    at: DMatrix<T>,
    /// `B' = L⁻¹ A'`.
    bt: DMatrix<T>,
    /// `c = b − A a`, `a = M⁻¹ F` (`rows × 1`).
    c: DMatrix<T>,
}

fn prepare<T: Real>(p: &Problem, rows: &[usize]) -> Option<Prepared<T>> {
    let n = p.mass.nrows();
    let l = cholesky(&p.mass.map(T::of))?;
    let at = DMatrix::from_fn(n, rows.len(), |j, k| T::of(p.a[(rows[k], j)]));
    let bt = forward_substitution(&l, &at);
    let force = DMatrix::from_fn(n, 1, |j, _| T::of(p.force[j]));
    let a_free = backward_substitution_transposed(&l, &forward_substitution(&l, &force));
    let c = DMatrix::from_fn(rows.len(), 1, |k, _| {
        (0..n).fold(T::of(p.b[rows[k]]), |s, j| s - at[(j, k)] * a_free[(j, 0)])
    });
    Some(Prepared { l, at, bt, c })
}

/// (2.6): `A' G⁻¹ c` with an unpivoted Cholesky of `G = B B'`; `None` if it breaks down.
fn formula_26<T: Real>(prep: &Prepared<T>) -> Option<DMatrix<T>> {
    let lg = cholesky(&gram(&prep.bt))?;
    let lambda = backward_substitution_transposed(&lg, &forward_substitution(&lg, &prep.c));
    Some(matmul(&prep.at, &lambda))
}

/// (2.4): `L B⁺ c`, `B⁺ c` from the pivoted QR of `B'`; also returns the rank it decided.
fn formula_24<T: Real>(prep: &Prepared<T>, tol_rel: f64) -> (DMatrix<T>, usize) {
    let qr = pivoted_qr(prep.bt.clone(), tol_rel);
    let x = min_norm_solution(&qr, &prep.c);
    (matmul(&prep.l, &x), qr.rank)
}

/// The double-double reference `A'λ`: (2.6) in double-double on the rows of full rank (all rows,
/// or [`Problem::independent_rows`]). `None` if `M` or that `G` is not positive definite.
pub fn reference_reaction(p: &Problem) -> Option<Vec<Dd>> {
    let rows: Vec<usize> = p.independent_rows.clone().unwrap_or_else(|| (0..p.rows()).collect());
    let prep = prepare::<Dd>(p, &rows)?;
    formula_26(&prep).map(|x| x.iter().copied().collect())
}

/// `|x − r| / |r|` (2-norms).
fn relative_error(x: &[f64], r: &[f64]) -> f64 {
    let num: f64 = x.iter().zip(r).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    let den: f64 = r.iter().map(|a| a * a).sum::<f64>().sqrt();
    num / den
}

fn to_f64s<T: Real>(x: &DMatrix<T>) -> Vec<f64> {
    x.iter().map(|v| v.to_f64()).collect()
}

// ---------------------------------------------------------------------------------------------
// The runtime
// ---------------------------------------------------------------------------------------------

/// What `mechgen_runtime::ReactionSolver` did with one input.
#[derive(Clone, Debug, PartialEq)]
pub struct RuntimeOutcome {
    /// The rank it decided (`None` if it failed before deciding).
    pub rank: Option<usize>,
    /// `|G λ − c| / |c|`, also when it reported the inconsistency as an error.
    pub residual_rel: Option<f64>,
    /// The error it returned, if any (an `Inconsistent` error still has a rank and residual).
    pub error: Option<String>,
    /// `|A'λ − ref| / |ref|` when it returned a reaction.
    pub rel_error: Option<f64>,
}

fn run_runtime(p: &Problem, method: ReactionMethod, reference: &[f64]) -> RuntimeOutcome {
    let (m, n) = p.a.shape();
    let options = ReactionOptions { method, ..ReactionOptions::default() };
    let mut solver = ReactionSolver::new(Dyn(n), Dyn(m), options);
    solver.diagonal_mass = p.diagonal_mass;
    match solver.solve(m, &p.mass, &p.force, &p.a, &p.b) {
        Ok(stats) => RuntimeOutcome {
            rank: Some(stats.rank),
            residual_rel: Some(stats.residual_rel()),
            error: None,
            rel_error: Some(relative_error(solver.reaction().as_slice(), reference)),
        },
        Err(e @ ReactionError::Inconsistent { relative, rank, .. }) => RuntimeOutcome {
            rank: Some(rank),
            residual_rel: Some(relative),
            error: Some(e.to_string()),
            rel_error: None,
        },
        Err(e) => RuntimeOutcome {
            rank: None,
            residual_rel: None,
            error: Some(e.to_string()),
            rel_error: None,
        },
    }
}

/// The rank the runtime (default options) decides, whether or not it then reports an error.
fn runtime_rank(p: &Problem) -> Option<usize> {
    let (m, n) = p.a.shape();
    let mut solver = ReactionSolver::new(Dyn(n), Dyn(m), ReactionOptions::default());
    solver.diagonal_mass = p.diagonal_mass;
    match solver.solve(m, &p.mass, &p.force, &p.a, &p.b) {
        Ok(stats) => Some(stats.rank),
        Err(ReactionError::Inconsistent { rank, .. }) => Some(rank),
        Err(_) => None,
    }
}

// ---------------------------------------------------------------------------------------------
// The study
// ---------------------------------------------------------------------------------------------

/// One input of one family and what each formula made of it.
#[derive(Clone, Debug, PartialEq)]
pub struct ConditioningRow {
    pub family: &'static str,
    /// Name of the family's parameter (`δ`, `ε`, `μ`).
    pub parameter_name: &'static str,
    pub parameter: f64,
    /// Found by bisection: one of the two values bracketing the runtime's rank switch.
    pub at_switch: bool,
    /// Rows of `A`.
    pub rows: usize,
    /// Rows of `A` exactly dependent (by construction, in real arithmetic on the `f64` inputs).
    pub exactly_redundant: bool,
    /// `cond₂(G) = (σ_max(B) / σ_min(B))²` (singular values in double-double), infinite when
    /// exactly redundant.
    pub cond_g: f64,
    /// `cond₂(Ĝ)` of the equilibrated `Ĝ = D^{-1/2} G D^{-1/2}`, `D = diag G` (unit diagonal):
    /// what bounds the error of a Cholesky of `G`, which does not see a scaling of the rows.
    pub cond_g_scaled: f64,
    /// Exact smallest pivot of the pivoted Cholesky of `G` over `max G_ii` (0 when exactly
    /// redundant): what the runtime's pivoted factorization compares with `rank_tol_rel`.
    pub pivot_ratio: f64,
    /// The same for the pivots in the natural row order: what the runtime's first attempt
    /// ([`ReactionMethod::Auto`] with no decision remembered) compares with `rank_tol_rel`.
    pub pivot_ratio_natural: f64,
    /// Error of (2.6); `None` when the Cholesky of `G` broke down.
    pub err_26: Option<f64>,
    /// Error of (2.4).
    pub err_24: f64,
    /// Rank decided by (2.4).
    pub rank_24: usize,
    /// The runtime with default options ([`ReactionMethod::Auto`]).
    pub auto: RuntimeOutcome,
    /// The runtime with [`ReactionMethod::PseudoInverse`].
    pub pinv: RuntimeOutcome,
    /// `|ref(2.6 in Dd) − ref(2.4 in Dd)| / |ref|`: how far the reference can be trusted.
    pub reference_check: f64,
    /// The reference `A'λ`, rounded.
    pub reference: Vec<f64>,
}

/// A family of inputs: a parameter grid, in the order in which the inputs get worse.
struct Family {
    name: &'static str,
    parameter: &'static str,
    grid: Vec<f64>,
    build: fn(f64) -> Problem,
}

fn decades(from: i32, to: i32, step: i32) -> Vec<f64> {
    (0..).map(|k| from - k * step).take_while(|&e| e >= to).map(|e| 10f64.powi(e)).collect()
}

fn families() -> Vec<Family> {
    let mut eps = decades(-2, -14, 1);
    eps.push(0.0);
    vec![
        Family { name: "four-bar", parameter: "δ", grid: decades(-1, -8, 1), build: four_bar },
        Family {
            name: "four-bar, rotated closure",
            parameter: "δ",
            grid: decades(-1, -8, 1),
            build: four_bar_rotated,
        },
        Family { name: "redundant levers", parameter: "ε", grid: eps, build: redundant_levers },
        // 1 … 1e-12 as asked, and on to 1e-16 to see the runtime's rank decision change.
        Family {
            name: "light coupler",
            parameter: "μ",
            grid: decades(0, -16, 2),
            build: light_coupler,
        },
        Family {
            name: "light differential",
            parameter: "μ",
            grid: decades(0, -16, 2),
            build: light_differential,
        },
    ]
}

fn evaluate(family: &Family, parameter: f64, at_switch: bool) -> ConditioningRow {
    let problem = (family.build)(parameter);
    let m = problem.rows();
    let all: Vec<usize> = (0..m).collect();
    let exactly_redundant = problem.independent_rows.is_some();
    let reference_rows = problem.independent_rows.clone().unwrap_or_else(|| all.clone());

    let dd = prepare::<Dd>(&problem, &reference_rows).expect("M is positive definite");
    let reference = to_f64s(&formula_26(&dd).expect("the reference rows have full rank"));
    let (check, _) = formula_24(&dd, 0.0);
    let reference_check = relative_error(&to_f64s(&check), &reference);
    // Condition numbers and pivots of the G of all rows, in double-double (for exactly
    // redundant inputs they are infinite and zero by construction).
    let (cond_g, cond_g_scaled, pivot_ratio, pivot_ratio_natural) = if exactly_redundant {
        (f64::INFINITY, f64::INFINITY, 0.0, 0.0)
    } else {
        let g = gram(&dd.bt);
        (
            squared_condition(&dd.bt),
            squared_condition(&unit_columns(&dd.bt)),
            smallest_pivot_ratio(&g, true),
            smallest_pivot_ratio(&g, false),
        )
    };

    let single = prepare::<f64>(&problem, &all).expect("M is positive definite");
    let err_26 = formula_26(&single).map(|x| relative_error(x.as_slice(), &reference));
    let (x24, rank_24) = formula_24(&single, B_RANK_TOL);

    ConditioningRow {
        family: family.name,
        parameter_name: family.parameter,
        parameter,
        at_switch,
        rows: m,
        exactly_redundant,
        cond_g,
        cond_g_scaled,
        pivot_ratio,
        pivot_ratio_natural,
        err_26,
        err_24: relative_error(x24.as_slice(), &reference),
        rank_24,
        auto: run_runtime(&problem, ReactionMethod::Auto, &reference),
        pinv: run_runtime(&problem, ReactionMethod::PseudoInverse, &reference),
        reference_check,
        reference,
    }
}

/// Bisection (on a log scale) of the parameter where the runtime stops deciding full rank,
/// between `full` (full rank) and `deficient`; returns the bracket `(full, deficient)`, 0.1 % wide.
fn bisect_switch(build: fn(f64) -> Problem, mut full: f64, mut deficient: f64) -> (f64, f64) {
    for _ in 0..100 {
        if (full / deficient).ln().abs() < 1e-3 {
            break;
        }
        let mid = (full * deficient).sqrt();
        let p = build(mid);
        if runtime_rank(&p) == Some(p.rows()) {
            full = mid;
        } else {
            deficient = mid;
        }
    }
    (full, deficient)
}

/// Runs every family over its grid (and the bisection of the runtime's rank switch).
pub fn study() -> Vec<ConditioningRow> {
    let mut rows = Vec::new();
    for family in families() {
        let grid: Vec<ConditioningRow> =
            family.grid.iter().map(|&p| evaluate(&family, p, false)).collect();
        let full = |r: &ConditioningRow| r.auto.rank == Some(r.rows);
        let switch =
            grid.windows(2).position(|w| full(&w[0]) && !full(&w[1]) && w[1].parameter > 0.0);
        for (i, row) in grid.iter().enumerate() {
            rows.push(row.clone());
            if Some(i) == switch {
                let (hi, lo) = bisect_switch(family.build, row.parameter, grid[i + 1].parameter);
                rows.push(evaluate(&family, hi, true));
                rows.push(evaluate(&family, lo, true));
            }
        }
    }
    rows
}

fn sci(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.is_infinite() {
        "∞".into()
    } else if x.is_nan() {
        "NaN".into()
    } else {
        format!("{x:.1e}")
    }
}

fn parameter_text(r: &ConditioningRow) -> String {
    if r.parameter == 0.0 {
        "0".into()
    } else if r.at_switch {
        format!("{:.3e}", r.parameter)
    } else {
        format!("{:.0e}", r.parameter)
    }
}

fn runtime_error_text(o: &RuntimeOutcome) -> String {
    match (o.rel_error, &o.error) {
        (Some(e), _) => sci(e),
        (None, Some(err)) if err.starts_with("inconsistent") => "inconsistent".into(),
        (None, _) => "error".into(),
    }
}

/// The rows as a Markdown table. Errors are `|A'λ − ref| / |ref|`; "fail" is a breakdown of the
/// Cholesky of `G`; "inconsistent" is the runtime's consistency error (no reaction returned).
pub fn markdown_table(rows: &[ConditioningRow]) -> String {
    let mut s = String::new();
    s.push_str(
        "| family | param | cond(G) | cond(Ĝ) | pivot ratio: pivoted | natural | (2.6) | (2.5) runtime | (2.5) pinv | (2.4) | rank runtime | rank (2.4) | residual runtime | flag | ref Δ |\n",
    );
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let rank = r.auto.rank.map_or("—".into(), |k| format!("{k}/{}", r.rows));
        let mut pinv = runtime_error_text(&r.pinv);
        if r.pinv.rank != r.auto.rank {
            let _ = write!(pinv, " (rank {})", r.pinv.rank.map_or("—".into(), |k| k.to_string()));
        }
        let flag = match (&r.auto.error, r.auto.rank) {
            (Some(e), _) if e.starts_with("inconsistent") => "inconsistent",
            (Some(_), _) => "error",
            (None, Some(k)) if k < r.rows => "rank-deficient",
            _ => "",
        };
        let _ = writeln!(
            s,
            "| {}{} | {} = {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {}/{} | {} | {} | {} |",
            r.family,
            if r.at_switch { " (switch)" } else { "" },
            r.parameter_name,
            parameter_text(r),
            sci(r.cond_g),
            sci(r.cond_g_scaled),
            sci(r.pivot_ratio),
            sci(r.pivot_ratio_natural),
            r.err_26.map_or("fail".into(), sci),
            runtime_error_text(&r.auto),
            pinv,
            sci(r.err_24),
            rank,
            r.rank_24,
            r.rows,
            r.auto.residual_rel.map_or("—".into(), sci),
            flag,
            sci(r.reference_check),
        );
    }
    s
}

/// Largest `err / scale` over the rows where `f` gives `(err, scale)`.
fn max_ratio<'a>(
    rows: impl Iterator<Item = &'a ConditioningRow>,
    f: impl Fn(&ConditioningRow) -> Option<(f64, f64)>,
) -> Option<(f64, &'a ConditioningRow)> {
    rows.filter_map(|r| f(r).map(|(e, s)| (e / s, r))).filter(|(k, _)| k.is_finite()).fold(
        None,
        |best, (k, r)| match best {
            Some((b, _)) if b >= k => best,
            _ => Some((k, r)),
        },
    )
}

fn at(r: &ConditioningRow) -> String {
    format!("{} {} = {}", r.family, r.parameter_name, parameter_text(r))
}

/// `(lo, hi)` of `f` over `rows` (`None` if `f` gives nothing).
fn range<'a>(
    rows: impl Iterator<Item = &'a ConditioningRow>,
    f: impl Fn(&ConditioningRow) -> Option<f64>,
) -> Option<(f64, f64)> {
    rows.filter_map(f).fold(None, |acc, x| match acc {
        None => Some((x, x)),
        Some((lo, hi)) => Some((lo.min(x), hi.max(x))),
    })
}

/// Least-squares slope of `log error` against `log cond(Ĝ)` over the rows whose error is above
/// round-off (`> 10 ε`) and not saturated (`< 0.1`): the `p` in "error ∝ cond(Ĝ)^p". `None`
/// with fewer than three such rows or no spread in `cond(Ĝ)`.
fn growth_exponent<'a>(
    rows: impl Iterator<Item = &'a ConditioningRow>,
    err: impl Fn(&ConditioningRow) -> Option<f64>,
) -> Option<f64> {
    let points: Vec<(f64, f64)> = rows
        .filter(|r| r.cond_g_scaled.is_finite() && !r.at_switch)
        .filter_map(|r| {
            err(r).filter(|&e| e > 10.0 * EPS && e < 0.1).map(|e| (r.cond_g_scaled.ln(), e.ln()))
        })
        .collect();
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let (mx, my) =
        (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 1.0).then(|| sxy / sxx)
}

/// "(2.6) error ∝ cond(Ĝ)^0.98" or, when it stays at round-off, its largest value.
fn growth_text(
    label: &str,
    rows: &[&ConditioningRow],
    err: impl Fn(&ConditioningRow) -> Option<f64> + Copy,
) -> String {
    match growth_exponent(rows.iter().copied(), err) {
        Some(p) => format!("{label} error ∝ cond(Ĝ)^{p:.2}"),
        None => {
            let worst = range(rows.iter().copied().filter(|r| r.cond_g_scaled.is_finite()), err)
                .map_or(f64::NAN, |(_, hi)| hi);
            format!("{label} error stays at round-off (≤ {})", sci(worst))
        }
    }
}

/// "δ from 1e-6 to 1e-8" for rows in grid order.
fn span(rows: &[&ConditioningRow]) -> String {
    match (rows.first(), rows.last()) {
        (Some(a), Some(b)) if a.parameter == b.parameter => {
            format!("{} = {}", a.parameter_name, parameter_text(a))
        }
        (Some(a), Some(b)) => {
            format!("{} from {} to {}", a.parameter_name, parameter_text(a), parameter_text(b))
        }
        _ => String::new(),
    }
}

/// A short account of where each formula loses accuracy, with the numbers taken from `rows`.
pub fn findings(rows: &[ConditioningRow]) -> String {
    let defaults = ReactionOptions::default();
    let tol = defaults.rank_tol_rel;
    let mut s = String::new();
    let finite = || rows.iter().filter(|r| r.cond_g.is_finite());

    // (2.6): against cond(G) and against the equilibrated cond(Ĝ).
    let _ = write!(s, "- (2.6), unpivoted Cholesky of G formed in f64: ");
    let kept = |r: &ConditioningRow| r.err_26.filter(|&e| e < 0.5);
    if let (Some((k, _)), Some((k_hat, r_hat))) = (
        max_ratio(finite(), |r| kept(r).map(|e| (e, r.cond_g * EPS))),
        max_ratio(finite(), |r| kept(r).map(|e| (e, r.cond_g_scaled * EPS))),
    ) {
        let _ = write!(
            s,
            "error ≤ {k:.2}·cond(G)·ε wherever it kept a digit, and ≤ {k_hat:.2}·cond(Ĝ)·ε (largest at {}), Ĝ = G with unit diagonal",
            at(r_hat)
        );
    }
    // The input where a row scaling makes cond(G) most misleading while (2.6) stays accurate.
    if let Some(r) = finite()
        .filter(|r| r.err_26.is_some_and(|e| e < 1e3 * EPS))
        .max_by(|a, b| (a.cond_g / a.cond_g_scaled).total_cmp(&(b.cond_g / b.cond_g_scaled)))
    {
        let _ = write!(
            s,
            " — a scaling of rows costs it nothing: at {} cond(G) = {} but cond(Ĝ) = {}, error {}",
            at(r),
            sci(r.cond_g),
            sci(r.cond_g_scaled),
            r.err_26.map_or("—".into(), sci)
        );
    }
    let lost: Vec<&ConditioningRow> =
        finite().filter(|r| !r.err_26.is_some_and(|e| e < 0.5)).collect();
    if let Some(r) = lost.iter().min_by(|a, b| a.cond_g_scaled.total_cmp(&b.cond_g_scaled)) {
        let _ = write!(
            s,
            "; no correct digit (error ≥ 0.5, or the Cholesky of G broke down) from cond(Ĝ) ≈ {} on ({}: {})",
            sci(r.cond_g_scaled),
            at(r),
            r.err_26.map_or("breakdown".into(), |e| format!("error {}", sci(e)))
        );
    }
    let redundant: Vec<&ConditioningRow> = rows.iter().filter(|r| r.exactly_redundant).collect();
    for r in &redundant {
        let _ = write!(
            s,
            "; on the exactly redundant input ({}) {}",
            at(r),
            match r.err_26 {
                Some(e) => format!("the Cholesky happened to get a positive round-off pivot, and with a consistent c the huge λ it implies still gives A'λ to {}", sci(e)),
                None => "the Cholesky broke down".into(),
            }
        );
    }
    let _ = writeln!(s, ".");

    // (2.4)
    let _ =
        write!(s, "- (2.4), L B⁺c from a column-pivoted QR of B' (cutoff {B_RANK_TOL:.0e} on B): ");
    let full_24 = |r: &ConditioningRow| r.rank_24 == r.rows;
    if let (Some((k, _)), Some((k_hat, r_hat))) = (
        max_ratio(finite(), |r| full_24(r).then_some((r.err_24, r.cond_g.sqrt() * EPS))),
        max_ratio(finite(), |r| full_24(r).then_some((r.err_24, r.cond_g_scaled.sqrt() * EPS))),
    ) {
        let _ = write!(
            s,
            "error ≤ {k:.2}·sqrt(cond(G))·ε = {k:.2}·cond(B)·ε, and ≤ {k_hat:.2}·sqrt(cond(Ĝ))·ε (largest at {}), while it keeps full rank",
            at(r_hat)
        );
    }
    if let Some(r) = finite().filter(|r| full_24(r)).max_by(|a, b| a.cond_g.total_cmp(&b.cond_g)) {
        let _ = write!(
            s,
            "; it keeps full rank up to cond(G) = {} ({}, error {})",
            sci(r.cond_g),
            at(r),
            sci(r.err_24)
        );
    }
    if let Some(r) = finite().filter(|r| !full_24(r)).min_by(|a, b| a.cond_g.total_cmp(&b.cond_g)) {
        let _ = write!(
            s,
            " and declares a row dependent from cond(G) = {} on ({}: error {}, as the runtime below its switch)",
            sci(r.cond_g),
            at(r),
            sci(r.err_24)
        );
    }
    if let Some((_, hi)) = range(redundant.iter().copied(), |r| Some(r.err_24)) {
        let _ = write!(s, "; on exactly redundant inputs its error is ≤ {}", sci(hi));
    }
    let _ = writeln!(s, ".");

    // The runtime, family by family.
    let _ = writeln!(
        s,
        "- Per family, and (2.5) in the runtime (default options: Auto, rank_tol_rel = {tol:.0e} on the pivots of G relative to max G_ii, consistency_tol_rel = {:.0e}):",
        defaults.consistency_tol_rel
    );
    let mut names: Vec<&str> = rows.iter().map(|r| r.family).collect();
    names.dedup();
    for name in names {
        let fam: Vec<&ConditioningRow> = rows.iter().filter(|r| r.family == name).collect();
        let mut parts: Vec<String> = Vec::new();
        let max_cond =
            fam.iter().map(|r| r.cond_g_scaled).filter(|c| c.is_finite()).fold(0.0, f64::max);
        parts.push(format!(
            "cond(Ĝ) up to {}: {}, {} (fits over the rows above round-off, (2.4) while it keeps full rank)",
            sci(max_cond),
            growth_text("(2.6)", &fam, |r| r.err_26),
            growth_text("(2.4)", &fam, |r| (r.rank_24 == r.rows).then_some(r.err_24))
        ));
        let is_full = |r: &ConditioningRow| r.auto.rank == Some(r.rows);
        let full_ok: Vec<&ConditioningRow> =
            fam.iter().copied().filter(|r| is_full(r) && r.auto.error.is_none()).collect();
        if let Some((k, r)) = max_ratio(full_ok.iter().copied(), |r| {
            r.auto.rel_error.map(|e| (e, r.cond_g_scaled * EPS))
        }) {
            let worst =
                range(full_ok.iter().copied(), |r| r.auto.rel_error).map_or(0.0, |(_, hi)| hi);
            parts.push(format!(
                "the runtime, where it keeps full rank and returns, has error ≤ {k:.2}·cond(Ĝ)·ε (largest at {}), at most {}",
                at(r),
                sci(worst)
            ));
        }
        let alarm: Vec<&ConditioningRow> =
            fam.iter().copied().filter(|r| is_full(r) && r.auto.error.is_some()).collect();
        if !alarm.is_empty() {
            let residual = range(alarm.iter().copied(), |r| r.auto.residual_rel)
                .map_or(f64::NAN, |(_, hi)| hi);
            let e26 = range(alarm.iter().copied(), |r| r.err_26).map_or(f64::NAN, |(_, hi)| hi);
            let e24 =
                range(alarm.iter().copied(), |r| Some(r.err_24)).map_or(f64::NAN, |(_, hi)| hi);
            parts.push(format!(
                "with full rank decided it still reports the constraints inconsistent for {} (consistency residual (backward error) up to {}), though they are consistent and (2.6) on the same G is accurate to {}, (2.4) to {}: the residual of a backward-stable solve is about ε·|G||λ|, which can exceed ε·|c| by up to cond(G)",
                span(&alarm),
                sci(residual),
                sci(e26),
                sci(e24)
            ));
        }
        let switch: Vec<&ConditioningRow> = fam.iter().copied().filter(|r| r.at_switch).collect();
        if let [hi, lo] = switch[..] {
            let mut text = format!(
                "it decides rank {} below {} = {:.3e} (bisection; full rank at {:.3e}), where the exact smallest pivot ratio is {:.2e} in the natural order and {:.2e} pivoted",
                lo.auto.rank.map_or("?".into(), |k| k.to_string()),
                lo.parameter_name,
                lo.parameter,
                hi.parameter,
                hi.pivot_ratio_natural,
                hi.pivot_ratio
            );
            // Which pivot test the switch is: the ratio that equals rank_tol_rel at the bracket
            // (the bracket is 0.1 % wide, the ratios vary like a low power of the parameter).
            let crosses = |ratio: f64| (ratio / tol - 1.0).abs() < 0.02;
            let _ = write!(
                text,
                "{}",
                if crosses(hi.pivot_ratio_natural) {
                    " — where the natural-order pivots cross rank_tol_rel: Auto's first attempt (the natural order at full rank) decides"
                } else if crosses(hi.pivot_ratio) {
                    " — where the pivoted factorization's pivot crosses rank_tol_rel"
                } else {
                    " — not where a pivot ratio crosses rank_tol_rel: the runtime's decision is more than the relative pivot test there"
                }
            );
            // Pivot ratios ∝ parameter^k: k from the last two grid rows above the switch, to
            // predict where each reaches the tolerance.
            let above: Vec<&ConditioningRow> = fam
                .iter()
                .copied()
                .filter(|r| !r.at_switch && r.parameter > hi.parameter && r.pivot_ratio > 0.0)
                .collect();
            if let [.., p, q] = above[..] {
                let predict = |ratio: fn(&ConditioningRow) -> f64| {
                    let k = (ratio(q) / ratio(p)).ln() / (q.parameter / p.parameter).ln();
                    (k, q.parameter * (tol / ratio(q)).powf(1.0 / k))
                };
                let (k_nat, at_nat) = predict(|r| r.pivot_ratio_natural);
                let (_, at_piv) = predict(|r| r.pivot_ratio);
                let _ = write!(
                    text,
                    "; the ratios scale like {}^{k_nat:.2} and reach {tol:.0e} at {at_nat:.3e} in the natural order (Auto's first attempt with no decision remembered) and at {at_piv:.3e} pivoted (PseudoInverse, and Auto when the remembered decision fails)",
                    hi.parameter_name
                );
            }
            parts.push(text);
        } else if fam.iter().all(|r| is_full(r) || r.exactly_redundant) {
            parts.push("it keeps full rank on the whole grid".into());
        }
        let below: Vec<&ConditioningRow> = fam
            .iter()
            .copied()
            .filter(|r| r.auto.rank.is_some_and(|k| k < r.rows) && !r.exactly_redundant)
            .collect();
        let inconsistent: Vec<&ConditioningRow> =
            below.iter().copied().filter(|r| r.auto.error.is_some()).collect();
        if let Some((_, worst)) = range(inconsistent.iter().copied(), |r| r.auto.residual_rel) {
            parts.push(format!("below the switch it reports the constraints inconsistent (consistency residual (backward error) up to {}) for {}", sci(worst), span(&inconsistent)));
        }
        let silent: Vec<&ConditioningRow> =
            below.iter().copied().filter(|r| r.auto.error.is_none()).collect();
        if let Some((lo, hi)) = range(silent.iter().copied(), |r| r.auto.rel_error) {
            let residual = range(silent.iter().copied(), |r| r.auto.residual_rel)
                .map_or(f64::NAN, |(_, hi)| hi);
            parts.push(format!(
                "it returns the rank-deficient reaction without an error for {} (consistency residual (backward error) ≤ {}), with error {} … {} against the exact reaction",
                span(&silent),
                sci(residual),
                sci(lo),
                sci(hi)
            ));
        }
        if let Some(red) = fam.iter().find(|r| r.exactly_redundant) {
            let mut text = format!(
                "on the exactly redundant input it decides rank {}/{}, error {}, residual {}",
                red.auto.rank.map_or("?".into(), |k| k.to_string()),
                red.rows,
                runtime_error_text(&red.auto),
                red.auto.residual_rel.map_or("—".into(), sci)
            );
            // How far the exact reaction at the smallest ε > 0 is from the redundant one.
            if let Some(small) = fam
                .iter()
                .filter(|r| r.parameter > 0.0)
                .min_by(|a, b| a.parameter.total_cmp(&b.parameter))
            {
                let _ = write!(
                    text,
                    "; the exact reaction at {} = {} differs from it by {} (relative): the perturbed row is a constraint of its own however small {} is",
                    small.parameter_name,
                    parameter_text(small),
                    sci(relative_error(&small.reference, &red.reference)),
                    small.parameter_name
                );
            }
            parts.push(text);
        }
        let _ = writeln!(s, "  - {name}: {}.", parts.join("; "));
    }

    // The reference.
    if let Some(worst) = rows.iter().max_by(|a, b| a.reference_check.total_cmp(&b.reference_check))
    {
        let _ = writeln!(
            s,
            "- Reference: (2.6) and (2.4) in double-double agree to {} or better (worst at {}, cond(G) = {}, i.e. about cond(G)·{:.0e}); smaller differences of the f64 formulas from it are not resolved there.",
            sci(worst.reference_check),
            at(worst),
            sci(worst.cond_g),
            worst.reference_check / worst.cond_g
        );
    }
    s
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
