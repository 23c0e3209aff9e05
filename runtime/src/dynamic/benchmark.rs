//! What `mechgen bench` times, set up at the consistent initial state of a mode and repeated by
//! a loop that runs on the concrete model ([`Work::repeat`]): a caller that reaches the model
//! through `dyn DynModel` times the work itself, not its dispatch (one virtual call per batch of
//! repetitions, not per repetition).

use crate::init::{consistent_initial_values, InitOptions};
use crate::integrate::{on_step, Control, Dopri5, Integrator, IntegratorOptions};
use crate::model::{Model, ModelAllocator, ReactionInputs};
use crate::motion::{join_state, ModeRhs};
use crate::reaction::{ReactionOptions, ReactionSolver};
use crate::simulate::{simulate, SimOptions};
use nalgebra::{DefaultAllocator, OVector, U1};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// A piece of work to time, at the consistent initial state of the mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Benchmark {
    /// One [`ModeRhs::eval`]: `q̇`, `M`, `F`, `A`, `b`, the reaction solve, `u̇` (through the
    /// model's build-time reaction kernel where it has one).
    Rhs,
    /// The model functions alone: `rates`, and `M`, `F`, `A`, `b` as the right-hand side
    /// evaluates them ([`ReactionInputs`]).
    ModelFunctions,
    /// One reaction solve on precomputed `M`, `F`, `A`, `b`.
    Reaction,
    /// One Dormand–Prince 5(4) step of fixed size `h` (7 right-hand sides).
    Step { h: f64 },
    /// A whole [`simulate`] with these options (its `mode` replaced by the benchmark's),
    /// consistent initialization included, on the concrete model.
    Simulation(SimOptions),
    /// The same through [`DynModel::simulate`], as a program that chose its model at run time
    /// (the command line) runs it: the cost of the dispatch is the difference from
    /// [`Benchmark::Simulation`].
    SimulationDyn(SimOptions),
}

/// Work set up by [`DynModel::benchmark`].
pub struct Work<'a> {
    repeat: Box<dyn FnMut(u64) -> Duration + 'a>,
    /// Whether the right-hand side went through the model's build-time reaction kernel
    /// ([`Benchmark::Rhs`]; `false` for the others).
    pub used_kernel: bool,
}

impl Work<'_> {
    /// Does the work `times` times in a row and gives the time it took.
    pub fn repeat(&mut self, times: u64) -> Duration {
        (self.repeat)(times)
    }
}

/// `f` as [`Work`]: timed around a loop of calls.
fn timed<'a>(mut f: impl FnMut() + 'a, used_kernel: bool) -> Work<'a> {
    let repeat = move |times: u64| {
        let start = Instant::now();
        for _ in 0..times {
            f();
        }
        start.elapsed()
    };
    Work { repeat: Box::new(repeat), used_kernel }
}

/// [`DynModel::benchmark`](super::DynModel::benchmark) for a concrete model; `through_dyn` runs
/// a simulation of the same model through the vtable (for [`Benchmark::SimulationDyn`]).
pub(super) fn work<'a, M>(
    model: &'a M,
    through_dyn: impl FnMut(&SimOptions) -> Result<(), String> + 'a,
    what: Benchmark,
    mode: usize,
) -> Result<Work<'a>, String>
where
    M: Model + 'static,
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let d = model.dims();
    let init = consistent_initial_values(model, mode, 0.0, &InitOptions::default())
        .map_err(|e| e.to_string())?;
    let mut x = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    join_state(&init.q, &init.u, &mut x);
    let mut xdot = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    match what {
        Benchmark::Rhs => {
            let mut rhs = ModeRhs::new(model, mode, ReactionOptions::default());
            rhs.eval(0.0, &x, &mut xdot).map_err(|e| e.to_string())?;
            let used_kernel = rhs.used_kernel();
            Ok(timed(
                move || {
                    let r = rhs.eval(black_box(0.0), black_box(&x), &mut xdot);
                    black_box((&r, &xdot));
                },
                used_kernel,
            ))
        }
        Benchmark::ModelFunctions => {
            let mut qdot = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
            let mut inputs = ReactionInputs::new(model, mode);
            Ok(timed(
                move || {
                    let (t, q, u) = (black_box(0.0), black_box(&init.q), black_box(&init.u));
                    model.rates(t, q, u, &mut qdot);
                    let m = inputs.evaluate(model, t, q, u);
                    black_box((m, &qdot, &inputs));
                },
                false,
            ))
        }
        Benchmark::Reaction => {
            let mut inputs = ReactionInputs::new(model, mode);
            inputs.evaluate(model, 0.0, &init.q, &init.u);
            let mut solver = ReactionSolver::for_model(model, ReactionOptions::default());
            inputs.solve(model, &mut solver).map_err(|e| e.to_string())?;
            Ok(timed(
                move || {
                    let r = black_box(&inputs).solve(model, &mut solver);
                    black_box((&r, solver.udot()));
                },
                false,
            ))
        }
        Benchmark::Step { h } => {
            let mut rhs = ModeRhs::new(model, mode, ReactionOptions::default());
            let mut dp = Dopri5::new(d.x, IntegratorOptions::fixed_step(h));
            let mut one_step = move || {
                let r = dp.integrate(
                    0.0,
                    black_box(&x),
                    h,
                    |t, x, xd| rhs.eval(t, x, xd),
                    on_step(|_| Control::Continue),
                );
                black_box(dp.state());
                r.map(drop).map_err(|e| e.to_string())
            };
            one_step()?;
            Ok(timed(
                move || {
                    let _ = black_box(one_step());
                },
                false,
            ))
        }
        Benchmark::Simulation(options) => {
            let options = SimOptions { mode, ..options };
            simulate(model, &options, |_, _, _, _| Control::Continue).map_err(|e| e.to_string())?;
            Ok(timed(
                move || {
                    let r = simulate(model, black_box(&options), |_, _, _, _| Control::Continue);
                    black_box(&r);
                },
                false,
            ))
        }
        Benchmark::SimulationDyn(options) => {
            let options = SimOptions { mode, ..options };
            let mut run = through_dyn;
            run(&options)?;
            Ok(timed(
                move || {
                    let r = run(black_box(&options));
                    black_box(&r);
                },
                false,
            ))
        }
    }
}
