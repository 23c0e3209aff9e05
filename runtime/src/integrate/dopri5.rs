//! Dormand–Prince 5(4), following Hairer's `dopri5.f`: the same coefficients, error norm, PI step
//! size control, initial step heuristic (`HINIT`) and dense output (`CONTD5`).
//!
//! Generic over the state dimension `X`; all stage vectors live in the [`Dopri5`] workspace, so
//! [`Integrator::integrate`] does not allocate for fixed sizes. Integration is forward in time only.

use super::{
    check_explicit_tolerances, check_input, hinit, Control, DenseOutput, IntegrateError,
    IntegrationStats, Integrator, IntegratorOptions, Outcome, Step, StepObserver,
};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector, U1};

// Butcher tableau (Dormand & Prince 1980; as in dopri5.f).
const C2: f64 = 0.2;
const C3: f64 = 0.3;
const C4: f64 = 0.8;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 0.2;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error estimate: 5th minus 4th order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output (Shampine's 4th-order interpolant, as in dopri5.f).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The 4th-order continuous extension of a step (Hairer's `CONTD5`); exact at both ends.
struct Dense<'a, X: Dim>
where
    DefaultAllocator: Allocator<X>,
{
    t_old: f64,
    h: f64,
    rcont: &'a [OVector<f64, X>; 5],
}

impl<X: Dim> DenseOutput<X> for Dense<'_, X>
where
    DefaultAllocator: Allocator<X>,
{
    fn interpolate(&self, t: f64, out: &mut OVector<f64, X>) {
        let theta = if self.h != 0.0 { (t - self.t_old) / self.h } else { 1.0 };
        let theta1 = 1.0 - theta;
        let [r1, r2, r3, r4, r5] = self.rcont;
        for i in 0..out.nrows() {
            out[i] = r1[i] + theta * (r2[i] + theta1 * (r3[i] + theta * (r4[i] + theta1 * r5[i])));
        }
    }
}

/// Workspace of the Dormand–Prince integrator.
#[derive(Clone, Debug)]
pub struct Dopri5<X: Dim>
where
    DefaultAllocator: Allocator<X>,
{
    pub options: IntegratorOptions,
    x: OVector<f64, X>,
    x_new: OVector<f64, X>,
    stage: OVector<f64, X>,
    k: [OVector<f64, X>; 7],
    rcont: [OVector<f64, X>; 5],
    t: f64,
    stats: IntegrationStats,
}

impl<X: Dim> Integrator<X> for Dopri5<X>
where
    DefaultAllocator: Allocator<X>,
{
    // FSAL: stage 7 is f(t_new, x_new).
    const RHS_AT_ACCEPTED_STATE: bool = true;

    fn new(dim: X, options: IntegratorOptions) -> Self {
        let z = || OVector::<f64, X>::zeros_generic(dim, U1);
        Self {
            options,
            x: z(),
            x_new: z(),
            stage: z(),
            k: [z(), z(), z(), z(), z(), z(), z()],
            rcont: [z(), z(), z(), z(), z()],
            t: 0.0,
            stats: IntegrationStats::default(),
        }
    }

    fn state(&self) -> &OVector<f64, X> {
        &self.x
    }
    fn t(&self) -> f64 {
        self.t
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

impl<X: Dim> Dopri5<X>
where
    DefaultAllocator: Allocator<X>,
{
    /// [`hinit`] with order 5, `f(t, x)` in `k[0]`, the extra evaluation into `k[1]`
    /// (overwritten by the first step).
    fn initial_step<E, F>(&mut self, t: f64, h_max: f64, rhs: &mut F) -> Result<f64, E>
    where
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
    {
        let (f0, rest) = self.k.split_at_mut(1);
        let h =
            hinit(5, &self.options, t, &self.x, &f0[0], &mut self.stage, &mut rest[0], h_max, rhs)?;
        self.stats.rhs_evals += 1;
        Ok(h)
    }

    // Index loops run over several stage vectors at once; iterators would obscure the formulas.
    #[allow(clippy::needless_range_loop)]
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
        check_explicit_tolerances(&opt).map_err(IntegrateError::InvalidInput)?;
        self.stats = IntegrationStats::default();
        self.t = t0;
        self.x.copy_from(x0);
        if t_end == t0 {
            return Ok(Outcome { t: t0, stopped: false, stats: self.stats });
        }
        let n = self.x.nrows();
        let h_max = opt.h_max.min(t_end - t0);
        rhs(t0, &self.x, &mut self.k[0]).map_err(IntegrateError::Rhs)?;
        self.stats.rhs_evals += 1;
        let mut h = match opt.h0 {
            Some(h) if h > 0.0 => h.min(h_max),
            Some(_) => return Err(IntegrateError::InvalidInput("initial step must be positive")),
            None => self.initial_step(t0, h_max, &mut rhs).map_err(IntegrateError::Rhs)?,
        };
        let expo1 = 0.2 - opt.beta * 0.75;
        let mut facold: f64 = 1e-4;
        let mut reject = false;
        let mut last = false;
        let mut attempts = 0usize;
        let mut t = t0;

        loop {
            if attempts >= opt.max_steps {
                return Err(IntegrateError::TooManySteps { t, steps: attempts });
            }
            if opt.adaptive && (0.1 * h.abs() <= t.abs() * f64::EPSILON || h < opt.h_min) {
                return Err(IntegrateError::StepSizeUnderflow { t, h });
            }
            if t + 1.01 * h >= t_end {
                h = t_end - t;
                last = true;
            }
            attempts += 1;

            // Stages 2..7 (k[0] holds f(t, x) by FSAL).
            let (x, st, k) = (&self.x, &mut self.stage, &mut self.k);
            for i in 0..n {
                st[i] = x[i] + h * A21 * k[0][i];
            }
            rhs(t + C2 * h, st, &mut k[1]).map_err(IntegrateError::Rhs)?;
            for i in 0..n {
                st[i] = x[i] + h * (A31 * k[0][i] + A32 * k[1][i]);
            }
            rhs(t + C3 * h, st, &mut k[2]).map_err(IntegrateError::Rhs)?;
            for i in 0..n {
                st[i] = x[i] + h * (A41 * k[0][i] + A42 * k[1][i] + A43 * k[2][i]);
            }
            rhs(t + C4 * h, st, &mut k[3]).map_err(IntegrateError::Rhs)?;
            for i in 0..n {
                st[i] = x[i] + h * (A51 * k[0][i] + A52 * k[1][i] + A53 * k[2][i] + A54 * k[3][i]);
            }
            rhs(t + C5 * h, st, &mut k[4]).map_err(IntegrateError::Rhs)?;
            for i in 0..n {
                st[i] = x[i]
                    + h * (A61 * k[0][i]
                        + A62 * k[1][i]
                        + A63 * k[2][i]
                        + A64 * k[3][i]
                        + A65 * k[4][i]);
            }
            let t_new = if last { t_end } else { t + h };
            rhs(t_new, st, &mut k[5]).map_err(IntegrateError::Rhs)?;
            for i in 0..n {
                self.x_new[i] = x[i]
                    + h * (A71 * k[0][i]
                        + A73 * k[2][i]
                        + A74 * k[3][i]
                        + A75 * k[4][i]
                        + A76 * k[5][i]);
            }
            rhs(t_new, &self.x_new, &mut k[6]).map_err(IntegrateError::Rhs)?;
            self.stats.rhs_evals += 6;

            // Error norm: RMS of err_i / (atol + rtol·max(|x_i|, |x_new_i|)).
            let mut err = 0.0;
            for i in 0..n {
                let e = h
                    * (E1 * k[0][i]
                        + E3 * k[2][i]
                        + E4 * k[3][i]
                        + E5 * k[4][i]
                        + E6 * k[5][i]
                        + E7 * k[6][i]);
                let sk = opt.atol + opt.rtol * self.x[i].abs().max(self.x_new[i].abs());
                err += (e / sk).powi(2);
            }
            let err = (err / n.max(1) as f64).sqrt();

            let accept = if opt.adaptive {
                err <= 1.0
            } else {
                if !self.x_new.iter().all(|v| v.is_finite()) {
                    return Err(IntegrateError::NonFinite { t: t_new });
                }
                true
            };

            if accept {
                // Dense output coefficients (CONTD5), before k[0] is overwritten.
                let k = &self.k;
                for i in 0..n {
                    let ydiff = self.x_new[i] - self.x[i];
                    let bspl = h * k[0][i] - ydiff;
                    self.rcont[0][i] = self.x[i];
                    self.rcont[1][i] = ydiff;
                    self.rcont[2][i] = bspl;
                    self.rcont[3][i] = ydiff - h * k[6][i] - bspl;
                    self.rcont[4][i] = h
                        * (D1 * k[0][i]
                            + D3 * k[2][i]
                            + D4 * k[3][i]
                            + D5 * k[4][i]
                            + D6 * k[5][i]
                            + D7 * k[6][i]);
                }
                let t_old = t;
                t = t_new;
                self.t = t;
                // FSAL: f(t_new, x_new) is the first stage of the next step.
                self.k.swap(0, 6);
                std::mem::swap(&mut self.x, &mut self.x_new);
                self.stats.accepted += 1;
                if observer.project(t, &mut self.x).map_err(IntegrateError::Rhs)? {
                    rhs(t, &self.x, &mut self.k[0]).map_err(IntegrateError::Rhs)?;
                    self.stats.rhs_evals += 1;
                }
                // θ from t_new − t_old (not h): the last step's t_new is t_end exactly.
                let dense = Dense { t_old, h: t_new - t_old, rcont: &self.rcont };
                let control =
                    observer.accepted(&Step { t_old, t_new, x_new: &self.x, dense: &dense });
                if control == Control::Stop {
                    return Ok(Outcome { t, stopped: true, stats: self.stats });
                }
                if last {
                    return Ok(Outcome { t, stopped: false, stats: self.stats });
                }
                if opt.adaptive {
                    // PI controller (Hairer): fac = err^expo1 / facold^beta, limited, with safety.
                    let fac11 = err.powf(expo1);
                    let fac = (fac11 / facold.powf(opt.beta) / opt.safety)
                        .clamp(1.0 / opt.fac_max, 1.0 / opt.fac_min);
                    let mut h_new = (h / fac).min(h_max);
                    if reject {
                        h_new = h_new.min(h);
                    }
                    facold = err.max(1e-4);
                    h = h_new;
                }
                reject = false;
            } else {
                // Rejected: shrink (a NaN error counts as the largest shrink).
                let fac = if err.is_finite() {
                    (err.powf(expo1) / opt.safety).min(1.0 / opt.fac_min)
                } else {
                    1.0 / opt.fac_min
                };
                h /= fac;
                reject = true;
                last = false;
                self.stats.rejected += 1;
            }
        }
    }
}
