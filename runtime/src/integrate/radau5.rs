//! Radau IIA of order 5 (three stages; implicit, L-stable, stiffly accurate) for stiff systems,
//! following Hairer & Wanner, *Solving ODEs II*, Sect. IV.8, and their code `radau5.f`.
//!
//! One step from `(t, x)` with step `h` solves for the stage increments `Z = (z₁, z₂, z₃)`,
//! `zᵢ = Yᵢ − x`,
//!
//! ```text
//!     zᵢ = h Σⱼ aᵢⱼ f(t + cⱼ h, x + zⱼ),        x_new = x + z₃   (c₃ = 1: stiffly accurate)
//! ```
//!
//! **Newton.** Simplified Newton iterations with one Jacobian `J ≈ ∂f/∂x` (forward differences,
//! `radau5.f`'s increments) for all stages. The 3n×3n Newton matrix `I − h A⊗J` is not formed:
//! with Hairer's transformation `T⁻¹ A⁻¹ T = diag(γ, [[α, −β], [β, α]])` (the eigenvalues of
//! `A⁻¹`: one real, one complex pair) the iteration on `W = (T⁻¹⊗I) Z` decouples into one real
//! system with `γ/h·I − J` and one complex system with `(α + iβ)/h·I − J`, both n×n. We chose this
//! over the full real 3n×3n system because its LU costs `n³/3 + 4n³/3` instead of `9n³` flops
//! (≈5× less), each solve ≈3× less, and it needs a third of the storage; the price is the two
//! constant matrices `T`, `T⁻¹` below (checked against the Butcher matrix in the unit tests).
//! Both factorizations are in place with partial pivoting (private module `lu`), in workspace
//! allocated by [`Integrator::new`].
//!
//! **Reuse.** As `radau5.f`: the Jacobian is kept for the next step when the Newton iteration
//! contracted fast (rate `θ ≤ THET = 0.001`), and the factorizations too when, in addition, the
//! proposed new step is within `[QUOT1, QUOT2] = [1, 1.2]` times the old one (the step is then not
//! changed at all). After a rejected step the Jacobian is recomputed only if it was not computed at
//! the current state already.
//!
//! **Tolerances.** The error estimate is `O(h⁴)` while the local error of the solution is
//! `O(h⁶)`: controlling the estimate by `Tol` would give far smaller errors than asked for. As
//! `radau5.f`, the user's tolerances are transformed, `rtol' = 0.1·rtol^(2/3)`,
//! `atol' = rtol'·(atol/rtol)`, which makes the actual error roughly proportional to `rtol`; every
//! scaled norm below (Newton and error estimate) uses `sc_i = atol' + rtol'·|x_i|`. Radau5 needs
//! `atol > 0` and `rtol > 10·ε` (as `radau5.f`).
//!
//! **Step size.** `radau5.f`'s controller: `h_new = h·fac·err^(−1/4)` with the safety factor
//! `fac = min(safety, safety·(1 + 2·NIT)/(newt + 2·NIT))` lowered by the number `newt` of Newton
//! iterations, Gustafsson's predictive correction after the first accepted step, and ratio limits
//! `[fac_min, min(fac_max, 8)]` (`radau5.f` allows at most 8; [`IntegratorOptions::beta`] does not
//! apply). A step whose Newton iteration diverges or does not converge within `NIT = 7` iterations
//! is rejected (counted in [`IntegrationStats::rejected`]) and retried with half the step (or less,
//! from the observed contraction). Without `h0` the first step is `radau5.f`'s `1e-6`.
//!
//! **Dense output.** The collocation polynomial (cubic) through `(t_old, x_old)` and the three
//! stage values, of local order 4; it also gives the starting values of the next step's Newton
//! iteration by extrapolation (zero for the first step).
//!
//! **Fixed steps** (`adaptive = false`): steps of `h0` at `t0 + k·h0` without error estimate; the
//! Newton iteration is run to round-off (`rtol' = atol' = 1e-11`, up to 20 iterations) whatever the
//! tolerances. If it fails even with a fresh Jacobian, the fixed step is too large for the problem
//! and the integration ends with [`IntegrateError::NonFinite`] (the fixed-step failure the error
//! type has; adaptive mode would reject the step).

use super::interface::{
    report, DenseOutput, IntegrationStats, Integrator, Outcome, Step, StepObserver,
};
use super::options::{check_input, IntegrateError, IntegratorOptions};
use super::step_control::{check_step_size, Attempts, StepControl};
use crate::linalg::lu;
use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DMatrix, DefaultAllocator, Dim, OVector, U1};

// Nodes of Radau IIA (s = 3): the zeros of the Radau polynomial, c₁,₂ = (4 ∓ √6)/10, c₃ = 1.
const SQ6: f64 = 2.449_489_742_783_178;
const C1: f64 = (4.0 - SQ6) / 10.0;
const C2: f64 = (4.0 + SQ6) / 10.0;

// Eigenvalues of A⁻¹: γ real, α ± iβ; in closed form γ = 30/(6 + ∛81 − ∛9),
// α + iβ = 1/(a + ib) with a = (12 − ∛81 + ∛9)/60, b = (∛81 + ∛9)·√3/60 (checked in the tests).
const GAMMA: f64 = 3.637_834_252_744_496;
const ALPHA: f64 = 2.681_082_873_627_752;
const BETA: f64 = 3.050_430_199_247_411;

// The transformation T (columns: eigenvectors of A⁻¹, real and imaginary parts of the complex
// one) and its inverse, as published with radau5.f. The third row of T is (T31, 1, 0).
// Kept with all published digits (for comparison with the source; the compiler rounds).
#[allow(clippy::excessive_precision)]
mod transformation {
    pub const T11: f64 = 9.123_239_487_089_294_279_2e-2;
    pub const T12: f64 = -0.141_255_295_020_954_208_43;
    pub const T13: f64 = -3.002_919_410_514_742_449_2e-2;
    pub const T21: f64 = 0.241_717_932_707_107_018_96;
    pub const T22: f64 = 0.204_129_352_293_799_931_99;
    pub const T23: f64 = 0.382_942_112_757_261_937_79;
    pub const T31: f64 = 0.966_048_182_615_092_936_19;
    pub const TI11: f64 = 4.325_579_890_063_155_351_0;
    pub const TI12: f64 = 0.339_199_251_815_809_869_54;
    pub const TI13: f64 = 0.541_770_539_935_874_871_19;
    pub const TI21: f64 = -4.178_718_591_551_904_727_3;
    pub const TI22: f64 = -0.327_682_820_761_062_387_08;
    pub const TI23: f64 = 0.476_623_554_500_550_451_96;
    pub const TI31: f64 = -0.502_872_634_945_786_875_95;
    pub const TI32: f64 = 2.571_926_949_855_605_429_2;
    pub const TI33: f64 = -0.596_039_204_828_224_924_97;
}
use transformation::*;

// Error estimate (radau5.f's ESTRAD): err = (γ/h·I − J)⁻¹ (f(x) + (d₁z₁ + d₂z₂ + d₃z₃)/h), i.e.
// (I − hγ₀J)⁻¹ (hγ₀ f(x) + γ₀ Σ dᵢzᵢ) with γ₀ = 1/γ, the difference to an embedded formula of
// order 3 (Hairer & Wanner IV.8). The dᵢ make it vanish on polynomial solutions of degree ≤ 3.
const DD1: f64 = -(13.0 + 7.0 * SQ6) / 3.0;
const DD2: f64 = (-13.0 + 7.0 * SQ6) / 3.0;
const DD3: f64 = -1.0 / 3.0;

/// Newton iterations allowed per step (`radau5.f`'s `NIT`).
const NIT: usize = 7;
/// With fixed steps: the iteration goes to round-off, which may need more iterations.
const NIT_FIXED: usize = 20;
/// Scaled Newton tolerance with fixed steps: about the smallest `rtol'` radau5.f can be given.
const FIXED_NEWTON_TOL: f64 = 1e-11;
/// Keep the Jacobian when the Newton contraction rate was at most this (`radau5.f`'s `THET`).
const THET: f64 = 0.001;
/// Keep the step (and the factorizations) when `h_new/h ∈ [QUOT1, QUOT2]` and the Jacobian is kept.
const QUOT1: f64 = 1.0;
const QUOT2: f64 = 1.2;
/// radau5.f's upper limit of `h_new/h`.
const FAC_MAX: f64 = 8.0;

/// The collocation polynomial of one step, in the form
/// `u(θ) = x_old + θ·(Δ + (1 − θ)·(q₀ + θ·q₁))`, `θ = (t − t_old)/h`, `Δ = z₃`: at `θ = 0` it
/// returns `x_old` and at `θ = 1` exactly `x_old + Δ`, the new state as the step computed it
/// (bit for bit, not only up to round-off). `q₀, q₁` make it pass through the stage values
/// `x_old + zᵢ` at `θ = c₁, c₂`. (The same cubic as `radau5.f`'s `CONTR5`, which uses Newton's
/// divided differences from the right end.)
struct Collocation<'a, X: Dim>
where
    DefaultAllocator: Allocator<X>,
{
    t_old: f64,
    h: f64,
    x_old: &'a OVector<f64, X>,
    delta: &'a OVector<f64, X>,
    q: &'a [OVector<f64, X>; 2],
}

impl<X: Dim> DenseOutput<X> for Collocation<'_, X>
where
    DefaultAllocator: Allocator<X>,
{
    fn interpolate(&self, t: f64, out: &mut OVector<f64, X>) {
        let th = if self.h != 0.0 { (t - self.t_old) / self.h } else { 1.0 };
        let [q0, q1] = self.q;
        for i in 0..out.nrows() {
            out[i] = self.x_old[i] + th * (self.delta[i] + (1.0 - th) * (q0[i] + th * q1[i]));
        }
    }
}

/// How a Newton iteration ended.
enum Newton {
    /// Converged after this many iterations.
    Converged(usize),
    /// Diverged, did not converge within the iterations allowed, or a non-finite value appeared.
    Failed,
    /// Converging, but predicted too slowly: retry with the step multiplied by this factor.
    TooSlow(f64),
}

/// Settings of the Newton iteration for one integration.
struct NewtonSettings {
    /// Stop when the estimated remaining error (scaled) is at most this (`radau5.f`'s `FNEWT`).
    fnewt: f64,
    /// Iterations allowed.
    nit: usize,
    /// Fixed steps: no early step reduction, and a stalled iteration at round-off counts as converged.
    adaptive: bool,
}

/// Workspace of the Radau IIA integrator; everything [`Integrator::integrate`] needs is allocated
/// here, by [`Integrator::new`].
#[derive(Clone, Debug)]
pub struct Radau5<X: Dim>
where
    DefaultAllocator: Allocator<X>,
{
    pub options: IntegratorOptions,
    t: f64,
    x: OVector<f64, X>,
    /// `f(t, x)` at the current state.
    f0: OVector<f64, X>,
    /// Stage increments `zᵢ = Yᵢ − x`.
    z: [OVector<f64, X>; 3],
    /// The same transformed, `W = (T⁻¹⊗I) Z`: the Newton iteration's unknowns.
    w: [OVector<f64, X>; 3],
    /// Stage derivatives, then (in place) the Newton corrections of `W`; work vectors of the
    /// Jacobian and of the error estimate.
    fz: [OVector<f64, X>; 3],
    /// A state argument of `f`: `x + zᵢ`, `x + δ eⱼ`, `x + err`.
    work: OVector<f64, X>,
    /// Weights of the scaled norms, `atol' + rtol'·|x_i|`.
    scal: OVector<f64, X>,
    /// The last accepted step's collocation polynomial (see [`Collocation`]).
    x_old: OVector<f64, X>,
    delta: OVector<f64, X>,
    q: [OVector<f64, X>; 2],
    /// `J ≈ ∂f/∂x` (n×n, column j by a forward difference in `x_j`).
    jac: DMatrix<f64>,
    /// LU of `γ/h·I − J` and of `(α + iβ)/h·I − J`, with their pivots.
    e1: DMatrix<f64>,
    piv1: Vec<usize>,
    e2: DMatrix<Complex<f64>>,
    piv2: Vec<usize>,
    /// Right-hand side / solution of the complex system.
    cw: Vec<Complex<f64>>,
    stats: IntegrationStats,
}

impl<X: Dim> Integrator<X> for Radau5<X>
where
    DefaultAllocator: Allocator<X>,
{
    // f at the new state is evaluated after the observer.
    const RHS_AT_ACCEPTED_STATE: bool = false;

    fn new(dim: X, options: IntegratorOptions) -> Self {
        let z = || OVector::<f64, X>::zeros_generic(dim, U1);
        let n = dim.value();
        Self {
            options,
            t: 0.0,
            x: z(),
            f0: z(),
            z: [z(), z(), z()],
            w: [z(), z(), z()],
            fz: [z(), z(), z()],
            work: z(),
            scal: z(),
            x_old: z(),
            delta: z(),
            q: [z(), z()],
            jac: DMatrix::zeros(n, n),
            e1: DMatrix::zeros(n, n),
            piv1: vec![0; n],
            e2: DMatrix::from_element(n, n, Complex::new(0.0, 0.0)),
            piv2: vec![0; n],
            cw: vec![Complex::new(0.0, 0.0); n],
            stats: IntegrationStats::default(),
        }
    }

    fn t(&self) -> f64 {
        self.t
    }
    fn state(&self) -> &OVector<f64, X> {
        &self.x
    }
    fn stats(&self) -> IntegrationStats {
        self.stats
    }

    fn integrate<E, F, O>(
        &mut self,
        t0: f64,
        x0: &OVector<f64, X>,
        t_end: f64,
        rhs: F,
        observer: O,
    ) -> Result<Outcome, IntegrateError<E>>
    where
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
        O: StepObserver<X, E>,
    {
        self.run(t0, x0, t_end, rhs, observer)
    }
}

/// `√(Σᵢ (vᵢ/scᵢ)² / n)`: `radau5.f`'s RMS norm.
fn scaled_rms<X: Dim>(v: &OVector<f64, X>, scal: &OVector<f64, X>) -> f64
where
    DefaultAllocator: Allocator<X>,
{
    let n = v.nrows();
    let sum: f64 = (0..n).map(|i| (v[i] / scal[i]).powi(2)).sum();
    (sum / n.max(1) as f64).sqrt()
}

// Index loops run over several stage vectors at once; iterators would obscure the formulas.
#[allow(clippy::needless_range_loop)]
impl<X: Dim> Radau5<X>
where
    DefaultAllocator: Allocator<X>,
{
    /// `J = ∂f/∂x` at `(t, x)` by forward differences: column j from one evaluation of `f` at
    /// `x + δⱼ eⱼ`, `δⱼ = √(ε·max(1e-5, |x_j|))` (radau5.f), against the cached `f0 = f(t, x)`.
    fn jacobian<E, F>(&mut self, t: f64, rhs: &mut F) -> Result<(), E>
    where
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
    {
        let n = self.x.nrows();
        self.work.copy_from(&self.x);
        for j in 0..n {
            let xj = self.x[j];
            self.work[j] = xj + (f64::EPSILON * xj.abs().max(1e-5)).sqrt();
            // The increment actually represented in floating point.
            let delta = self.work[j] - xj;
            let result = rhs(t, &self.work, &mut self.fz[0]);
            self.stats.rhs_evals += 1;
            result?;
            for i in 0..n {
                self.jac[(i, j)] = (self.fz[0][i] - self.f0[i]) / delta;
            }
            self.work[j] = xj;
        }
        self.stats.jacobians += 1;
        Ok(())
    }

    /// Forms and factors `γ/h·I − J` and `(α + iβ)/h·I − J` (counted as one decomposition, as
    /// radau5.f's `NDEC`). `false` if either is singular.
    fn decompose(&mut self, h: f64) -> bool {
        let n = self.x.nrows();
        let (fac1, shift) = (GAMMA / h, Complex::new(ALPHA / h, BETA / h));
        for j in 0..n {
            for i in 0..n {
                self.e1[(i, j)] = -self.jac[(i, j)];
                self.e2[(i, j)] = Complex::new(-self.jac[(i, j)], 0.0);
            }
            self.e1[(j, j)] += fac1;
            self.e2[(j, j)] += shift;
        }
        self.stats.decompositions += 1;
        lu::factor(&mut self.e1, &mut self.piv1) && lu::factor(&mut self.e2, &mut self.piv2)
    }

    /// Starting values of the Newton iteration: zero on the first step, else the last step's
    /// collocation polynomial extrapolated to `t + cᵢ h` (step ratio `ratio = h/h_old`), minus the
    /// state it ended at.
    fn start_values(&mut self, first: bool, ratio: f64) {
        let n = self.x.nrows();
        if first {
            for k in 0..3 {
                self.z[k].fill(0.0);
                self.w[k].fill(0.0);
            }
            return;
        }
        // u(1 + s) − u(1) = s·(Δ − (1 + s)·q(1 + s)) for the form of `Collocation`.
        let s = [C1 * ratio, C2 * ratio, ratio];
        for i in 0..n {
            let (d, q0, q1) = (self.delta[i], self.q[0][i], self.q[1][i]);
            let [z1, z2, z3] = s.map(|s| s * (d - (1.0 + s) * (q0 + (1.0 + s) * q1)));
            self.z[0][i] = z1;
            self.z[1][i] = z2;
            self.z[2][i] = z3;
            self.w[0][i] = TI11 * z1 + TI12 * z2 + TI13 * z3;
            self.w[1][i] = TI21 * z1 + TI22 * z2 + TI23 * z3;
            self.w[2][i] = TI31 * z1 + TI32 * z2 + TI33 * z3;
        }
    }

    /// Simplified Newton iteration for the stages of the step `(t, h)` ending at `t_new`, from the
    /// starting values in `z`, `w`; radau5.f's convergence monitor: `θ` (contraction rate estimated
    /// from successive corrections), stop when `θ/(1 − θ)·‖ΔW‖ ≤ fnewt`. `faccon` and `theta`
    /// carry over between steps.
    #[allow(clippy::too_many_arguments)]
    fn newton<E, F>(
        &mut self,
        t: f64,
        h: f64,
        t_new: f64,
        settings: &NewtonSettings,
        faccon: &mut f64,
        theta: &mut f64,
        rhs: &mut F,
    ) -> Result<Newton, E>
    where
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
    {
        let n = self.x.nrows();
        let nit = settings.nit;
        // The right-hand side uses the current h (the factorization may be for a slightly
        // different one with fixed steps: that only slows convergence, not the fixed point).
        let (fac1, alphn, betan) = (GAMMA / h, ALPHA / h, BETA / h);
        let times = [t + C1 * h, t + C2 * h, t_new];
        *faccon = faccon.max(f64::EPSILON).powf(0.8);
        *theta = THET;
        let (mut dynold, mut thqold) = (0.0, 0.0);
        let mut newt = 0;
        loop {
            if newt >= nit {
                return Ok(Newton::Failed);
            }
            for k in 0..3 {
                for i in 0..n {
                    self.work[i] = self.x[i] + self.z[k][i];
                }
                let result = rhs(times[k], &self.work, &mut self.fz[k]);
                self.stats.rhs_evals += 1;
                result?;
            }
            // Right-hand sides of the decoupled systems: (T⁻¹⊗I) F(Z) − (Λ/h ⊗ I) W.
            for i in 0..n {
                let (a1, a2, a3) = (self.fz[0][i], self.fz[1][i], self.fz[2][i]);
                let g1 = TI11 * a1 + TI12 * a2 + TI13 * a3;
                let g2 = TI21 * a1 + TI22 * a2 + TI23 * a3;
                let g3 = TI31 * a1 + TI32 * a2 + TI33 * a3;
                let (w1, w2, w3) = (self.w[0][i], self.w[1][i], self.w[2][i]);
                self.fz[0][i] = g1 - fac1 * w1;
                self.cw[i] =
                    Complex::new(g2 - alphn * w2 + betan * w3, g3 - alphn * w3 - betan * w2);
            }
            lu::solve(&self.e1, &self.piv1, self.fz[0].as_mut_slice());
            lu::solve(&self.e2, &self.piv2, &mut self.cw);
            let mut sum = 0.0;
            for i in 0..n {
                self.fz[1][i] = self.cw[i].re;
                self.fz[2][i] = self.cw[i].im;
                let sc = self.scal[i];
                sum += (self.fz[0][i] / sc).powi(2)
                    + (self.fz[1][i] / sc).powi(2)
                    + (self.fz[2][i] / sc).powi(2);
            }
            newt += 1;
            let dyno = (sum / (3 * n).max(1) as f64).sqrt();
            if !dyno.is_finite() {
                return Ok(Newton::Failed);
            }
            let mut at_roundoff = false;
            if newt > 1 && newt < nit {
                let thq = dyno / dynold;
                // Rate from the last two corrections, later the geometric mean of the last two rates.
                *theta = if newt == 2 { thq } else { (thq * thqold).sqrt() };
                thqold = thq;
                if *theta < 0.99 {
                    *faccon = *theta / (1.0 - *theta);
                    if settings.adaptive {
                        // Predicted error after the remaining iterations; too large: a smaller step
                        // (with a guess of how much smaller from the rate) beats iterating on.
                        let dyth =
                            *faccon * dyno * theta.powi((nit - 1 - newt) as i32) / settings.fnewt;
                        if dyth >= 1.0 {
                            let qnewt = dyth.clamp(1e-4, 20.0);
                            return Ok(Newton::TooSlow(
                                0.8 * qnewt.powf(-1.0 / (4.0 + (nit - 1 - newt) as f64)),
                            ));
                        }
                    }
                } else if !settings.adaptive && dyno <= 1.0 {
                    // Fixed steps: corrections below 1e-11 (scaled) that no longer shrink are
                    // round-off; the iteration has converged as far as it can.
                    at_roundoff = true;
                } else {
                    return Ok(Newton::Failed);
                }
            }
            dynold = dyno.max(f64::EPSILON);
            for i in 0..n {
                let w1 = self.w[0][i] + self.fz[0][i];
                let w2 = self.w[1][i] + self.fz[1][i];
                let w3 = self.w[2][i] + self.fz[2][i];
                self.w[0][i] = w1;
                self.w[1][i] = w2;
                self.w[2][i] = w3;
                self.z[0][i] = T11 * w1 + T12 * w2 + T13 * w3;
                self.z[1][i] = T21 * w1 + T22 * w2 + T23 * w3;
                self.z[2][i] = T31 * w1 + w2;
            }
            if at_roundoff || *faccon * dyno <= settings.fnewt {
                return Ok(Newton::Converged(newt));
            }
        }
    }

    /// radau5.f's `ESTRAD`: the scaled norm of `err = (γ/h·I − J)⁻¹ (f0 + Σ dᵢzᵢ/h)` (at least
    /// 1e-10). This filters the stiff components of the raw difference `Σ dᵢzᵢ`, which would be
    /// huge for them. If the error is too large on the first step or after a rejection, where
    /// this estimate can be unreliably large for very stiff problems, it is refined once:
    /// `err = (γ/h·I − J)⁻¹ (f(t, x + err) + Σ dᵢzᵢ/h)`.
    fn error_estimate<E, F>(&mut self, t: f64, h: f64, refine: bool, rhs: &mut F) -> Result<f64, E>
    where
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
    {
        let n = self.x.nrows();
        for i in 0..n {
            let e = (DD1 * self.z[0][i] + DD2 * self.z[1][i] + DD3 * self.z[2][i]) / h;
            self.fz[0][i] = e;
            self.fz[1][i] = e + self.f0[i];
        }
        lu::solve(&self.e1, &self.piv1, self.fz[1].as_mut_slice());
        let mut err = scaled_rms(&self.fz[1], &self.scal).max(1e-10);
        if err >= 1.0 && refine {
            for i in 0..n {
                self.work[i] = self.x[i] + self.fz[1][i];
            }
            let result = rhs(t, &self.work, &mut self.fz[2]);
            self.stats.rhs_evals += 1;
            result?;
            for i in 0..n {
                self.fz[1][i] = self.fz[2][i] + self.fz[0][i];
            }
            lu::solve(&self.e1, &self.piv1, self.fz[1].as_mut_slice());
            err = scaled_rms(&self.fz[1], &self.scal).max(1e-10);
        }
        Ok(err)
    }

    /// Completes an accepted step: the collocation polynomial from `x` and `z`, then
    /// `x ← x + z₃` (computed as [`Collocation`] computes its right end).
    fn complete_step(&mut self) {
        let n = self.x.nrows();
        self.x_old.copy_from(&self.x);
        for i in 0..n {
            let d = self.z[2][i];
            // q(cᵢ) from u(cᵢ) = x_old + zᵢ; q is linear through both.
            let d1 = (self.z[0][i] / C1 - d) / (1.0 - C1);
            let d2 = (self.z[1][i] / C2 - d) / (1.0 - C2);
            let q1 = (d2 - d1) / (C2 - C1);
            self.delta[i] = d;
            self.q[1][i] = q1;
            self.q[0][i] = d1 - C1 * q1;
            self.x[i] = self.x_old[i] + d;
        }
    }

    /// [`Integrator::integrate`].
    fn run<E, F, O>(
        &mut self,
        t0: f64,
        x0: &OVector<f64, X>,
        t_end: f64,
        mut rhs: F,
        mut observer: O,
    ) -> Result<Outcome, IntegrateError<E>>
    where
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
        O: StepObserver<X, E>,
    {
        let opt = self.options;
        check_input(&opt, opt.adaptive, t0, t_end, x0).map_err(IntegrateError::InvalidInput)?;
        if opt.adaptive
            && !(opt.atol > 0.0
                && opt.rtol > 10.0 * f64::EPSILON
                && opt.atol.is_finite()
                && opt.rtol.is_finite())
        {
            return Err(IntegrateError::InvalidInput("radau5 needs atol > 0 and rtol > 10·eps"));
        }
        if opt.h_max.is_nan() || opt.h_max <= 0.0 {
            return Err(IntegrateError::InvalidInput("h_max must be positive"));
        }
        let h0 = match opt.h0 {
            Some(h) if h > 0.0 && h.is_finite() => h,
            Some(_) => return Err(IntegrateError::InvalidInput("initial step must be positive")),
            None if opt.adaptive => 1e-6,
            None => return Err(IntegrateError::InvalidInput("fixed steps need a step size h0")),
        };
        self.stats = IntegrationStats::default();
        self.t = t0;
        self.x.copy_from(x0);
        if t_end == t0 {
            return Ok(Outcome { t: t0, stopped: false, stats: self.stats });
        }
        let n = self.x.nrows();

        // Scaled tolerances of the norms (module docs); with fixed steps only Newton uses them.
        // Per component: `atol'_i = rtol'·(atol_i/rtol)` (`IntegratorOptions::atol_of`).
        let (rtol, atol, atol_tail) = if opt.adaptive {
            let rtol = 0.1 * opt.rtol.powf(2.0 / 3.0);
            let tail = opt.atol_tail.map(|(k, a)| (k, rtol * (a / opt.rtol)));
            (rtol, rtol * (opt.atol / opt.rtol), tail)
        } else {
            (FIXED_NEWTON_TOL, FIXED_NEWTON_TOL, None)
        };
        let atol_of = |i: usize| match atol_tail {
            Some((k, a)) if i >= k => a,
            _ => atol,
        };
        let settings = NewtonSettings {
            fnewt: (10.0 * f64::EPSILON / rtol).max(0.03f64.min(rtol.sqrt())),
            nit: if opt.adaptive { NIT } else { NIT_FIXED },
            adaptive: opt.adaptive,
        };
        let h_max = opt.h_max.min(t_end - t0);
        // I control with err^(1/4) (the estimate is O(h⁴)); `beta` does not apply.
        let control = StepControl::new(&opt, 0.25, 0.0, opt.fac_max.min(FAC_MAX), h_max);
        // radau5.f's safety factor lowered with the number of Newton iterations: fac = min(safety,
        // cfac/(newt + 2·NIT)), equal to `safety` after one iteration.
        let cfac = opt.safety * (1 + 2 * NIT) as f64;

        let result = rhs(t0, &self.x, &mut self.f0);
        self.stats.rhs_evals += 1;
        result.map_err(IntegrateError::Rhs)?;

        let mut t = t0;
        let mut h = h0.min(h_max);
        let mut h_old = h;
        // Fixed steps end at t0 + k·h (no accumulated round-off in t).
        let mut k_step = 0usize;
        let mut need_jac = true;
        // The Jacobian was computed at the current state (radau5.f's CALJAC).
        let mut jac_fresh = false;
        // h of the current factorizations (NaN: none).
        let mut dec_h = f64::NAN;
        let mut first = true;
        let mut reject = false;
        let mut last = false;
        let mut faccon = 1.0;
        let mut theta = THET;
        // Gustafsson's controller: step and error of the last accepted step.
        let (mut h_acc, mut err_acc) = (h, 1e-2);
        let mut attempts = Attempts::new(&opt);

        loop {
            attempts.next(t)?;
            let t_new = if opt.adaptive {
                check_step_size(t, h, opt.h_min)?;
                if t + 1.0001 * h >= t_end {
                    h = t_end - t;
                    last = true;
                }
                if last {
                    t_end
                } else {
                    t + h
                }
            } else {
                let mut t_new = t0 + (k_step + 1) as f64 * h;
                last = t_new >= t_end - 1e-12 * h;
                if last {
                    t_new = t_end;
                }
                t_new
            };
            let h_step = t_new - t;

            if need_jac {
                // (`need_jac` is set again on every path out of this attempt.)
                self.jacobian(t, &mut rhs).map_err(IntegrateError::Rhs)?;
                jac_fresh = true;
                dec_h = f64::NAN;
            }
            // Refactor when h changed (with fixed steps: more than round-off of t0 + k·h).
            let singular = if (h_step - dec_h).abs() <= 1e-10 * h_step {
                false
            } else {
                let ok = self.decompose(h_step);
                dec_h = if ok { h_step } else { f64::NAN };
                !ok
            };
            for i in 0..n {
                self.scal[i] = atol_of(i) + rtol * self.x[i].abs();
            }

            let newton = if singular {
                Newton::Failed
            } else {
                self.start_values(first, h_step / h_old);
                self.newton(t, h_step, t_new, &settings, &mut faccon, &mut theta, &mut rhs)
                    .map_err(IntegrateError::Rhs)?
            };

            // Newton failed: halve the step (radau5.f's "unexpected step rejection") or shrink it
            // as the contraction predicted.
            let newt = match newton {
                Newton::Converged(newt) => newt,
                Newton::Failed | Newton::TooSlow(_) if !opt.adaptive => {
                    if jac_fresh {
                        return Err(IntegrateError::NonFinite { t: t_new });
                    }
                    // Retry the same fixed step with a Jacobian at the current state.
                    need_jac = true;
                    continue;
                }
                Newton::Failed | Newton::TooSlow(_) => {
                    h = match newton {
                        Newton::TooSlow(f) => f * h_step,
                        _ => 0.5 * h_step,
                    };
                    reject = true;
                    last = false;
                    self.stats.rejected += 1;
                    need_jac = !jac_fresh;
                    continue;
                }
            };

            let mut h_new = h_step;
            if opt.adaptive {
                let err = self
                    .error_estimate(t, h_step, first || reject, &mut rhs)
                    .map_err(IntegrateError::Rhs)?;
                let fac = opt.safety.min(cfac / (newt + 2 * NIT) as f64);
                let mut quot = control.i_quotient(err, fac);
                h_new = h_step / quot;
                if err.is_nan() || err >= 1.0 {
                    // Rejected (a NaN error as well): shrink, by 10 on the first step as radau5.f.
                    h = if first || !h_new.is_finite() { 0.1 * h_step } else { h_new };
                    reject = true;
                    last = false;
                    self.stats.rejected += 1;
                    need_jac = !jac_fresh;
                    continue;
                }
                // Gustafsson's predictive controller: also use the trend from the last accepted step.
                if self.stats.accepted > 0 {
                    let facgus = control
                        .limit((h_acc / h_step) * (err * err / err_acc).powf(0.25) / opt.safety);
                    quot = quot.max(facgus);
                    h_new = h_step / quot;
                }
                h_acc = h_step;
                err_acc = err.max(1e-2);
            }

            // Accepted.
            self.complete_step();
            if !opt.adaptive && !self.x.iter().all(|v| v.is_finite()) {
                return Err(IntegrateError::NonFinite { t: t_new });
            }
            first = false;
            self.stats.accepted += 1;
            let t_old = t;
            t = t_new;
            self.t = t;
            h_old = h_step;
            k_step += 1;
            // f at the new state is evaluated below, after the observer: at the moved state if the
            // observer moves it, so a projection costs no extra evaluation.
            observer.project(t, &mut self.x).map_err(IntegrateError::Rhs)?;
            let dense = Collocation {
                t_old,
                h: h_step,
                x_old: &self.x_old,
                delta: &self.delta,
                q: &self.q,
            };
            let step = Step { t_old, t_new: t, x_new: &self.x, dense: &dense };
            if let Some(outcome) = report(&mut observer, &step, last, self.stats) {
                return Ok(outcome);
            }
            let result = rhs(t, &self.x, &mut self.f0);
            self.stats.rhs_evals += 1;
            result.map_err(IntegrateError::Rhs)?;
            jac_fresh = false;
            // Keep the Jacobian if Newton contracted fast.
            need_jac = theta > THET;

            if opt.adaptive {
                h_new = control.bound(h_new, h_step, reject);
                reject = false;
                if t + h_new / QUOT1 >= t_end {
                    h = t_end - t;
                    last = true;
                } else {
                    let qt = h_new / h_step;
                    // A barely larger step is not worth new factorizations: keep h (and them).
                    h = if theta <= THET && (QUOT1..=QUOT2).contains(&qt) { h_step } else { h_new };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    /// The Butcher matrix of Radau IIA, order 5 (Hairer & Wanner, Table IV.5.6).
    fn butcher() -> Matrix3<f64> {
        let s6 = 6.0f64.sqrt();
        Matrix3::new(
            (88.0 - 7.0 * s6) / 360.0,
            (296.0 - 169.0 * s6) / 1800.0,
            (-2.0 + 3.0 * s6) / 225.0,
            (296.0 + 169.0 * s6) / 1800.0,
            (88.0 + 7.0 * s6) / 360.0,
            (-2.0 - 3.0 * s6) / 225.0,
            (16.0 - s6) / 36.0,
            (16.0 + s6) / 36.0,
            1.0 / 9.0,
        )
    }

    fn t_matrix() -> (Matrix3<f64>, Matrix3<f64>) {
        let t = Matrix3::new(T11, T12, T13, T21, T22, T23, T31, 1.0, 0.0);
        let ti = Matrix3::new(TI11, TI12, TI13, TI21, TI22, TI23, TI31, TI32, TI33);
        (t, ti)
    }

    #[test]
    fn constants_match_their_closed_forms() {
        assert!((SQ6 * SQ6 - 6.0).abs() < 1e-15);
        let (c81, c9) = (81.0f64.cbrt(), 9.0f64.cbrt());
        assert!((GAMMA - 30.0 / (6.0 + c81 - c9)).abs() < 1e-14);
        let (a, b) = ((12.0 - c81 + c9) / 60.0, (c81 + c9) * 3.0f64.sqrt() / 60.0);
        let inv = Complex::new(1.0, 0.0) / Complex::new(a, -b);
        assert!((ALPHA - inv.re).abs() < 1e-14 && (BETA - inv.im).abs() < 1e-14);
    }

    #[test]
    fn transformation_diagonalizes_the_butcher_matrix() {
        let (t, ti) = t_matrix();
        assert!((t * ti - Matrix3::identity()).amax() < 1e-14, "T·T⁻¹ = I");
        // A⁻¹ T = T Λ  ⟺  T = A T Λ.
        let lambda = Matrix3::new(GAMMA, 0.0, 0.0, 0.0, ALPHA, -BETA, 0.0, BETA, ALPHA);
        let a = butcher();
        assert!((a * t * lambda - t).amax() < 1e-13, "A⁻¹T = TΛ: {}", (a * t * lambda - t).amax());
        // The nodes are the row sums; c₃ = 1 (stiffly accurate: the last row is b).
        let c = a * Vector3::repeat(1.0);
        assert!((c - Vector3::new(C1, C2, 1.0)).amax() < 1e-15);
    }

    #[test]
    fn error_estimate_vanishes_on_cubics() {
        // For x' = k tᵏ⁻¹ (x = tᵏ, k ≤ 3) from t = 0, zᵢ = (cᵢh)ᵏ, f(0) = [k = 1]: the estimate's
        // numerator h f0 + Σ dᵢ zᵢ must vanish.
        let dd = [DD1, DD2, DD3];
        let c = [C1, C2, 1.0];
        for k in 1..=3 {
            let f0 = if k == 1 { 1.0 } else { 0.0 };
            let s: f64 = f0 + (0..3).map(|i| dd[i] * c[i].powi(k)).sum::<f64>();
            assert!(s.abs() < 1e-13, "k = {k}: {s}");
        }
        // Not on quartics (else the estimate were of higher order).
        let s: f64 = (0..3).map(|i| dd[i] * c[i].powi(4)).sum();
        assert!(s.abs() > 1e-3);
    }
}
