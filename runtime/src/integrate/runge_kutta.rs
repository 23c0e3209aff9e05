//! The driver of the explicit adaptive Runge–Kutta methods, after Hairer's `dopri5.f` and
//! `dop853.f`: one step loop for every [`Tableau`] ([`Dopri5`](super::Dopri5),
//! [`Dop853`](super::Dop853)).
//!
//! A step from `(t, x)` with `h`: the stages of the tableau (stage 0 is `f(t, x)`, kept from the
//! previous step: FSAL), the solution `x_new = x + h Σ b_j k_j`, the error estimate of the tableau
//! (with the FSAL stage `f(t_new, x_new)` first if the estimate needs it). An accepted step
//! (`err ≤ 1`; every step with fixed steps) then evaluates the FSAL stage if not done yet, the
//! extra stages of the dense output, and its coefficients (from the unprojected step); the state
//! becomes `x_new`, the FSAL stage the next step's stage 0, and the observer is called:
//! [`StepObserver::project`] first (if it moves the state, `f` is evaluated there again, into
//! stage 0), then [`StepObserver::accepted`] with the step's dense output. The step size follows
//! Hairer's PI controller (`step_control::StepControl`); a rejected step shrinks `h` and is
//! tried again.
//!
//! Fixed steps (`adaptive = false`): steps of `h0` (or `HINIT`'s first step), the last one
//! shortened, without error control; a non-finite state is [`IntegrateError::NonFinite`].
//!
//! Counting of `f`: 1 at the start, 1 in `HINIT` (without `h0`), one per stage of an attempted
//! step (the FSAL stage too when the error estimate needs it), the FSAL stage (if not counted yet)
//! and the dense-output stages per accepted step, and 1 after each projection.
//!
//! All stage vectors live in the workspace allocated by [`Integrator::new`], so
//! [`Integrator::integrate`] does not allocate. Forward in time only.

use super::interface::{
    project_state, report, DenseOutput, IntegrationStats, Integrator, Outcome, Step, StepObserver,
};
use super::options::{check_input, IntegrateError, IntegratorOptions};
use super::step_control::{check_step_size, Attempts, StepControl};
use super::tableau::{DenseForm, ErrorEstimate, Row, Tableau};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector, U1};
use std::marker::PhantomData;

/// An explicit Runge–Kutta method: its tableau.
pub trait ExplicitMethod {
    const TABLEAU: &'static Tableau;
}

/// `out = Σ_j a_j k_j` over a sparse row, summed from the first entry on: every component gets
/// `((a₀k₀ + a₁k₁) + a₂k₂) + …`, the order of the unrolled formulas of `dopri5.f`; computed a row
/// entry at a time over all components (a loop the compiler unrolls for fixed sizes).
#[inline(always)]
fn combine<X: Dim>(out: &mut OVector<f64, X>, row: Row, k: &[OVector<f64, X>])
where
    DefaultAllocator: Allocator<X>,
{
    let ((j0, a0), rest) = row.split_first().expect("a row has a non-zero entry");
    let (a0, k0) = (*a0, &k[*j0]);
    for i in 0..out.nrows() {
        out[i] = a0 * k0[i];
    }
    for &(j, a) in rest {
        let kj = &k[j];
        for i in 0..out.nrows() {
            out[i] += a * kj[i];
        }
    }
}

/// The continuous extension of a step; exact at both ends.
struct Dense<'a, X: Dim>
where
    DefaultAllocator: Allocator<X>,
{
    t_old: f64,
    t_new: f64,
    form: DenseForm,
    rcont: &'a [OVector<f64, X>],
}

impl<X: Dim> DenseOutput<X> for Dense<'_, X>
where
    DefaultAllocator: Allocator<X>,
{
    fn interpolate(&self, t: f64, out: &mut OVector<f64, X>) {
        // θ relative to [t_old, t_new] as rounded (not to the h the stages used, which may differ
        // from t_new − t_old by an ulp; the last step's t_new is t_end exactly), so that θ is
        // exactly 0 and 1 at the ends.
        let h = self.t_new - self.t_old;
        let s = if h != 0.0 { (t - self.t_old) / h } else { 1.0 };
        let s1 = 1.0 - s;
        let r = self.rcont;
        match self.form {
            DenseForm::Contd5 => {
                let [r1, r2, r3, r4, r5] = [&r[0], &r[1], &r[2], &r[3], &r[4]];
                for i in 0..out.nrows() {
                    out[i] = r1[i] + s * (r2[i] + s1 * (r3[i] + s * (r4[i] + s1 * r5[i])));
                }
            }
            DenseForm::Contd8 => {
                let [x_old, x_new, r2, r3, r4, r5, r6, r7] =
                    [&r[0], &r[1], &r[2], &r[3], &r[4], &r[5], &r[6], &r[7]];
                for i in 0..out.nrows() {
                    let conpar = r4[i] + s * (r5[i] + s1 * (r6[i] + s * r7[i]));
                    // `CONTD8` starts with x_old + s·(x_new − x_old); written as s1·x_old + s·x_new
                    // it gives both ends exactly (the remaining terms carry a factor s·s1, exactly
                    // 0 there).
                    out[i] =
                        s1 * x_old[i] + s * x_new[i] + s * s1 * (r2[i] + s * (r3[i] + s1 * conpar));
                }
            }
        }
    }
}

/// Workspace of an explicit Runge–Kutta method `M`.
#[derive(Clone, Debug)]
pub struct RungeKutta<X: Dim, M>
where
    DefaultAllocator: Allocator<X>,
{
    pub options: IntegratorOptions,
    x: OVector<f64, X>,
    x_new: OVector<f64, X>,
    /// A stage's argument; after the solution, `Σ b_j k_j`.
    stage: OVector<f64, X>,
    /// The sums `Σ e_j k_j` of the error estimate.
    work: OVector<f64, X>,
    /// The stages ([`Tableau::stage_count`]); `k[fsal]` is `f(t_new, x_new)`, the next step's k[0].
    k: Vec<OVector<f64, X>>,
    /// The dense output's coefficients ([`Tableau::dense_count`]).
    rcont: Vec<OVector<f64, X>>,
    t: f64,
    stats: IntegrationStats,
    method: PhantomData<M>,
}

impl<X: Dim, M: ExplicitMethod> Integrator<X> for RungeKutta<X, M>
where
    DefaultAllocator: Allocator<X>,
{
    const RHS_AT_ACCEPTED_STATE: bool = M::TABLEAU.rhs_at_accepted_state();

    fn new(dim: X, options: IntegratorOptions) -> Self {
        let z = || OVector::<f64, X>::zeros_generic(dim, U1);
        Self {
            options,
            x: z(),
            x_new: z(),
            stage: z(),
            work: z(),
            k: (0..M::TABLEAU.stage_count()).map(|_| z()).collect(),
            rcont: (0..M::TABLEAU.dense_count()).map(|_| z()).collect(),
            t: 0.0,
            stats: IntegrationStats::default(),
            method: PhantomData,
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

/// The tolerances of an explicit method: they scale its error norm, and [`hinit`]'s, which also
/// chooses the first of fixed steps when no `h0` is given.
fn check_tolerances(opt: &IntegratorOptions) -> Result<(), &'static str> {
    if (opt.adaptive || opt.h0.is_none())
        && !(opt.rtol >= 0.0 && opt.atol >= 0.0 && opt.rtol + opt.atol > 0.0)
    {
        return Err("tolerances must be non-negative, not both zero");
    }
    Ok(())
}

/// Hairer's `HINIT` for an explicit method of order `order`: an initial step from the sizes of
/// `x` and `f0 = f(t, x)` and a finite-difference estimate of the second derivative, such that
/// `h^order · max(‖f‖, ‖f'‖) = 0.01` in the tolerances' norm, at most `100·h` of the first guess and
/// `h_max`. Evaluates `f` once (an explicit Euler step into `stage`, its derivative into `f1`).
#[allow(clippy::too_many_arguments)]
fn hinit<X: Dim, E, F>(
    order: u32,
    options: &IntegratorOptions,
    t: f64,
    x: &OVector<f64, X>,
    f0: &OVector<f64, X>,
    stage: &mut OVector<f64, X>,
    f1: &mut OVector<f64, X>,
    h_max: f64,
    rhs: &mut F,
) -> Result<f64, E>
where
    DefaultAllocator: Allocator<X>,
    F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
{
    let n = x.nrows();
    let rtol = options.rtol;
    let (mut dnf, mut dny) = (0.0, 0.0);
    for i in 0..n {
        let sk = options.atol_of(i) + rtol * x[i].abs();
        dnf += (f0[i] / sk).powi(2);
        dny += (x[i] / sk).powi(2);
    }
    let mut h = if dnf <= 1e-10 || dny <= 1e-10 { 1e-6 } else { (dny / dnf).sqrt() * 0.01 };
    h = h.min(h_max);
    // An explicit Euler step, for the second derivative.
    for i in 0..n {
        stage[i] = x[i] + h * f0[i];
    }
    rhs(t + h, stage, f1)?;
    let mut der2: f64 = 0.0;
    for i in 0..n {
        let sk = options.atol_of(i) + rtol * x[i].abs();
        der2 += ((f1[i] - f0[i]) / sk).powi(2);
    }
    der2 = der2.sqrt() / h;
    let der12 = der2.abs().max(dnf.sqrt());
    let h1 =
        if der12 <= 1e-15 { (h * 1e-3).max(1e-6) } else { (0.01 / der12).powf(1.0 / order as f64) };
    Ok((100.0 * h).min(h1).min(h_max))
}

// Index loops run over several stage vectors at once; iterators would obscure the formulas.
#[allow(clippy::needless_range_loop)]
impl<X: Dim, M: ExplicitMethod> RungeKutta<X, M>
where
    DefaultAllocator: Allocator<X>,
{
    /// [`hinit`] with the tableau's order, `f(t, x)` in `k[0]`, the extra evaluation into `k[1]`
    /// (overwritten by the first step).
    fn initial_step<E, F>(&mut self, t: f64, h_max: f64, rhs: &mut F) -> Result<f64, E>
    where
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
    {
        let (f0, rest) = self.k.split_at_mut(1);
        let order = M::TABLEAU.order;
        let h = hinit(
            order,
            &self.options,
            t,
            &self.x,
            &f0[0],
            &mut self.stage,
            &mut rest[0],
            h_max,
            rhs,
        )?;
        self.stats.rhs_evals += 1;
        Ok(h)
    }

    /// Evaluates stage `s` (`s ≥ 1`) of the step of size `h` from `x`:
    /// `k[s] = f(t_s, x + h Σ_j a_sj k[j])`.
    #[inline(always)]
    fn eval_stage<E, F>(
        &mut self,
        rhs: &mut F,
        t_s: f64,
        h: f64,
        row: Row,
        s: usize,
    ) -> Result<(), E>
    where
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
    {
        // Rows only refer to earlier stages, so those are read while k[s] is written.
        let (done, rest) = self.k.split_at_mut(s);
        match row {
            &[(j, a)] if M::TABLEAU.prescale_single_terms => {
                for i in 0..self.x.nrows() {
                    self.stage[i] = self.x[i] + h * a * done[j][i];
                }
            }
            _ => {
                combine(&mut self.stage, row, done);
                for i in 0..self.x.nrows() {
                    self.stage[i] = self.x[i] + h * self.stage[i];
                }
            }
        }
        rhs(t_s, &self.stage, &mut rest[0])
    }

    /// The tableau's error estimate of the step of size `h` from `x` to `x_new`, with `Σ b_j k_j`
    /// in `stage`.
    fn error(&mut self, h: f64) -> f64 {
        let opt = &self.options;
        let n = self.x.nrows();
        let (x, x_new, work) = (&self.x, &self.x_new, &mut self.work);
        let sk = |i: usize| opt.atol_of(i) + opt.rtol * x[i].abs().max(x_new[i].abs());
        match M::TABLEAU.error {
            ErrorEstimate::Embedded(e) => {
                // RMS of err_i / (atol + rtol·max(|x_i|, |x_new_i|)).
                combine(work, e, &self.k);
                let mut err = 0.0;
                for i in 0..n {
                    err += (h * work[i] / sk(i)).powi(2);
                }
                (err / n.max(1) as f64).sqrt()
            }
            ErrorEstimate::Combined { er, bhh } => {
                // Two sums of squares, each over the components in order.
                let (mut err5, mut err3) = (0.0, 0.0);
                combine(work, bhh, &self.k);
                for i in 0..n {
                    err3 += ((self.stage[i] - work[i]) / sk(i)).powi(2);
                }
                combine(work, er, &self.k);
                for i in 0..n {
                    err5 += (work[i] / sk(i)).powi(2);
                }
                // dop853.f: err = |h|·err5 / sqrt(n·(err5 + 0.01·err3)) (err5, err3 squared sums).
                let mut deno = err5 + 0.01 * err3;
                if deno <= 0.0 {
                    deno = 1.0;
                }
                h.abs() * err5 * (1.0 / (n.max(1) as f64 * deno)).sqrt()
            }
        }
    }

    /// The dense output's coefficients of the step of size `h` from `x` to `x_new` (with
    /// `k[fsal] = f(t_new, x_new)` and the dense-output stages evaluated).
    fn dense_coefficients(&mut self, h: f64) {
        let tab = M::TABLEAU;
        let fsal = tab.fsal();
        let k = &self.k;
        for i in 0..self.x.nrows() {
            let ydiff = self.x_new[i] - self.x[i];
            let bspl = h * k[0][i] - ydiff;
            self.rcont[0][i] = self.x[i];
            self.rcont[1][i] = match tab.dense.form {
                DenseForm::Contd5 => ydiff,
                DenseForm::Contd8 => self.x_new[i],
            };
            self.rcont[2][i] = bspl;
            self.rcont[3][i] = ydiff - h * k[fsal][i] - bspl;
        }
        for (m, &row) in tab.dense.rows.iter().enumerate() {
            let r = &mut self.rcont[4 + m];
            combine(r, row, k);
            for i in 0..r.nrows() {
                r[i] *= h;
            }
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
        let tab = M::TABLEAU;
        let opt = self.options;
        check_input(&opt, opt.adaptive, t0, t_end, x0).map_err(IntegrateError::InvalidInput)?;
        check_tolerances(&opt).map_err(IntegrateError::InvalidInput)?;
        self.stats = IntegrationStats::default();
        self.t = t0;
        self.x.copy_from(x0);
        if t_end == t0 {
            return Ok(Outcome { t: t0, stopped: false, stats: self.stats });
        }
        let n = self.x.nrows();
        let fsal = tab.fsal();
        let error_needs_fsal = tab.error_needs_fsal();
        let h_max = opt.h_max.min(t_end - t0);
        rhs(t0, &self.x, &mut self.k[0]).map_err(IntegrateError::Rhs)?;
        self.stats.rhs_evals += 1;
        let mut h = match opt.h0 {
            Some(h) if h > 0.0 => h.min(h_max),
            Some(_) => return Err(IntegrateError::InvalidInput("initial step must be positive")),
            None => self.initial_step(t0, h_max, &mut rhs).map_err(IntegrateError::Rhs)?,
        };
        let control = StepControl::new(
            &opt,
            tab.expo.0 - opt.beta * tab.expo.1,
            opt.beta,
            opt.fac_max,
            h_max,
        );
        let mut facold: f64 = 1e-4;
        let mut reject = false;
        let mut last = false;
        let mut attempts = Attempts::new(&opt);
        let mut t = t0;

        loop {
            attempts.next(t)?;
            if opt.adaptive {
                check_step_size(t, h, opt.h_min)?;
            }
            if t + 1.01 * h >= t_end {
                h = t_end - t;
                last = true;
            }
            let t_new = if last { t_end } else { t + h };

            // Stages 1.. (k[0] holds f(t, x) by FSAL); a stage with c = 1 is evaluated at t_new,
            // which is t_end exactly on the last step.
            for (s, &(c, row)) in tab.stages.iter().enumerate() {
                let t_s = if c == 1.0 { t_new } else { t + c * h };
                self.eval_stage(&mut rhs, t_s, h, row, s + 1).map_err(IntegrateError::Rhs)?;
            }
            // The solution; Σ b_j k_j kept in `stage` for the error estimate.
            combine(&mut self.stage, tab.b, &self.k);
            for i in 0..n {
                self.x_new[i] = self.x[i] + h * self.stage[i];
            }
            if error_needs_fsal {
                rhs(t_new, &self.x_new, &mut self.k[fsal]).map_err(IntegrateError::Rhs)?;
            }
            self.stats.rhs_evals += tab.stages.len() + usize::from(error_needs_fsal);
            let err = self.error(h);

            let accept = if opt.adaptive {
                // A NaN error (non-finite stages) compares false: rejected.
                err <= 1.0
            } else {
                if !self.x_new.iter().all(|v| v.is_finite()) {
                    return Err(IntegrateError::NonFinite { t: t_new });
                }
                true
            };

            if accept {
                // The FSAL stage f(t_new, x_new): the dense output's end slope and the next step's
                // first stage; then the stages of the dense output only.
                if !error_needs_fsal {
                    rhs(t_new, &self.x_new, &mut self.k[fsal]).map_err(IntegrateError::Rhs)?;
                }
                for (s, &(c, row)) in tab.dense.stages.iter().enumerate() {
                    self.eval_stage(&mut rhs, t + c * h, h, row, fsal + 1 + s)
                        .map_err(IntegrateError::Rhs)?;
                }
                self.stats.rhs_evals += usize::from(!error_needs_fsal) + tab.dense.stages.len();
                // Before k[0] is overwritten, from the unprojected step.
                self.dense_coefficients(h);

                let t_old = t;
                t = t_new;
                self.t = t;
                self.k.swap(0, fsal);
                std::mem::swap(&mut self.x, &mut self.x_new);
                self.stats.accepted += 1;
                // A moved state gets its own f: the FSAL stage no longer matches it.
                project_state(
                    &mut observer,
                    &mut rhs,
                    t,
                    &mut self.x,
                    &mut self.k[0],
                    &mut self.stats,
                )?;
                let dense = Dense { t_old, t_new, form: tab.dense.form, rcont: &self.rcont };
                let step = Step { t_old, t_new, x_new: &self.x, dense: &dense };
                if let Some(outcome) = report(&mut observer, &step, last, self.stats) {
                    return Ok(outcome);
                }
                if opt.adaptive {
                    // PI controller (Hairer): h_new = h / q, q = err^expo1 / facold^β / safety.
                    let q = control.pi_quotient(err, facold);
                    h = control.bound(h / q, h, reject);
                    facold = err.max(1e-4);
                }
                reject = false;
            } else {
                // Rejected: shrink.
                h /= control.reject_quotient(err);
                reject = true;
                last = false;
                self.stats.rejected += 1;
            }
        }
    }
}
