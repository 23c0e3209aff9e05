//! The classical Runge–Kutta method of order 4 with fixed steps of [`IntegratorOptions::h0`]
//! (the last step shortened to end at `t_end`), and a cubic Hermite interpolant between the ends
//! of a step as dense output (order 3, exact at both ends).
//!
//! No error control: the step size is the user's choice, as in a work-precision sweep over `h`.

use super::interface::{
    project_state, report, DenseOutput, IntegrationStats, Integrator, Outcome, Step, StepObserver,
};
use super::options::{check_input, IntegrateError, IntegratorOptions};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector, U1};

/// Cubic Hermite interpolation from the states and derivatives at both ends of a step.
struct Hermite<'a, X: Dim>
where
    DefaultAllocator: Allocator<X>,
{
    t_old: f64,
    h: f64,
    x0: &'a OVector<f64, X>,
    f0: &'a OVector<f64, X>,
    x1: &'a OVector<f64, X>,
    f1: &'a OVector<f64, X>,
}

impl<X: Dim> DenseOutput<X> for Hermite<'_, X>
where
    DefaultAllocator: Allocator<X>,
{
    fn interpolate(&self, t: f64, out: &mut OVector<f64, X>) {
        let s = if self.h != 0.0 { (t - self.t_old) / self.h } else { 1.0 };
        // Hermite basis on [0, 1].
        let h00 = (1.0 + 2.0 * s) * (1.0 - s) * (1.0 - s);
        let h10 = s * (1.0 - s) * (1.0 - s);
        let h01 = s * s * (3.0 - 2.0 * s);
        let h11 = s * s * (s - 1.0);
        for i in 0..out.nrows() {
            out[i] = h00 * self.x0[i]
                + self.h * h10 * self.f0[i]
                + h01 * self.x1[i]
                + self.h * h11 * self.f1[i];
        }
    }
}

/// Workspace of the classical Runge–Kutta method.
#[derive(Clone, Debug)]
pub struct Rk4<X: Dim>
where
    DefaultAllocator: Allocator<X>,
{
    pub options: IntegratorOptions,
    x: OVector<f64, X>,
    x_old: OVector<f64, X>,
    /// The state before a projection (the step's end as the dense output gives it).
    x_end: OVector<f64, X>,
    stage: OVector<f64, X>,
    /// `f` at the step's start and end (the end's is the next step's first stage).
    f_old: OVector<f64, X>,
    f_new: OVector<f64, X>,
    k: [OVector<f64, X>; 3],
    t: f64,
    stats: IntegrationStats,
}

impl<X: Dim> Integrator<X> for Rk4<X>
where
    DefaultAllocator: Allocator<X>,
{
    // f(t_new, x_new) is evaluated for the dense output.
    const RHS_AT_ACCEPTED_STATE: bool = true;

    fn new(dim: X, options: IntegratorOptions) -> Self {
        let z = || OVector::<f64, X>::zeros_generic(dim, U1);
        Self {
            options,
            x: z(),
            x_old: z(),
            x_end: z(),
            stage: z(),
            f_old: z(),
            f_new: z(),
            k: [z(), z(), z()],
            t: 0.0,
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
        mut rhs: F,
        mut observer: O,
    ) -> Result<Outcome, IntegrateError<E>>
    where
        F: FnMut(f64, &OVector<f64, X>, &mut OVector<f64, X>) -> Result<(), E>,
        O: StepObserver<X, E>,
    {
        // Fixed steps: no step size control to check.
        check_input(&self.options, false, t0, t_end, x0).map_err(IntegrateError::InvalidInput)?;
        let h_step = match self.options.h0 {
            Some(h) if h > 0.0 && h.is_finite() => h,
            _ => {
                return Err(IntegrateError::InvalidInput(
                    "rk4 takes fixed steps: give a positive step size h0",
                ))
            }
        };
        self.stats = IntegrationStats::default();
        self.t = t0;
        self.x.copy_from(x0);
        if t_end == t0 {
            return Ok(Outcome { t: t0, stopped: false, stats: self.stats });
        }
        let n = self.x.nrows();
        rhs(t0, &self.x, &mut self.f_old).map_err(IntegrateError::Rhs)?;
        self.stats.rhs_evals += 1;
        // Step k ends at t0 + k·h (no accumulated round-off in t); the last one at t_end.
        let mut k_step = 0usize;
        loop {
            if self.stats.accepted >= self.options.max_steps {
                return Err(IntegrateError::TooManySteps { t: self.t, steps: self.stats.accepted });
            }
            k_step += 1;
            let t = self.t;
            let mut t_new = t0 + k_step as f64 * h_step;
            let last = t_new >= t_end - 1e-12 * h_step;
            if last {
                t_new = t_end;
            }
            let h = t_new - t;
            let (x, st, k, f0) = (&self.x, &mut self.stage, &mut self.k, &self.f_old);
            for i in 0..n {
                st[i] = x[i] + 0.5 * h * f0[i];
            }
            rhs(t + 0.5 * h, st, &mut k[0]).map_err(IntegrateError::Rhs)?;
            for i in 0..n {
                st[i] = x[i] + 0.5 * h * k[0][i];
            }
            rhs(t + 0.5 * h, st, &mut k[1]).map_err(IntegrateError::Rhs)?;
            for i in 0..n {
                st[i] = x[i] + h * k[1][i];
            }
            rhs(t_new, st, &mut k[2]).map_err(IntegrateError::Rhs)?;
            self.x_old.copy_from(&self.x);
            for i in 0..n {
                self.x[i] += h / 6.0 * (f0[i] + 2.0 * k[0][i] + 2.0 * k[1][i] + k[2][i]);
            }
            if !self.x.iter().all(|v| v.is_finite()) {
                return Err(IntegrateError::NonFinite { t: t_new });
            }
            // f at the new state: the dense output's end slope and the next step's first stage.
            rhs(t_new, &self.x, &mut self.f_new).map_err(IntegrateError::Rhs)?;
            self.stats.rhs_evals += 4;
            self.stats.accepted += 1;
            self.t = t_new;
            self.x_end.copy_from(&self.x);
            // A projected state gets its own f (into k[0], free now) before the observer sees it,
            // so that the last evaluation is at the accepted state as for the other methods; the
            // dense output keeps the step's own end values.
            let projected = project_state(
                &mut observer,
                &mut rhs,
                t_new,
                &mut self.x,
                &mut self.k[0],
                &mut self.stats,
            )?;
            let dense = Hermite {
                t_old: t,
                h,
                x0: &self.x_old,
                f0: &self.f_old,
                x1: &self.x_end,
                f1: &self.f_new,
            };
            let step = Step { t_old: t, t_new, x_new: &self.x, dense: &dense };
            let end = report(&mut observer, &step, last, self.stats);
            if projected {
                std::mem::swap(&mut self.f_new, &mut self.k[0]);
            }
            std::mem::swap(&mut self.f_old, &mut self.f_new);
            if let Some(outcome) = end {
                return Ok(outcome);
            }
        }
    }
}
