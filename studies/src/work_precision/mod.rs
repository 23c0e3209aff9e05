//! `mechgen work-precision MODEL [options]`: error against cost (docs/design/integrators.md, "Work-precision") for several integrators
//! on one model.
//!
//! Every method runs at every tolerance (the adaptive ones, `rtol = atol = tol`) or step size
//! (RK4) from the consistent initial state to `t_end`. Its final state `x = (q, u)` is compared
//! with a reference solution's, `error = max_i |x_i − x_ref,i| / max(1, |x_ref,i|)`: relative for
//! components larger than 1, absolute for the others, so that neither a coordinate near zero nor
//! a large one dominates. The reference is DOP853 at `rtol = atol = 1e-13` without stabilization
//! (every stabilization leaves the exact solution as it is: it starts on the constraint manifold);
//! `--reference analytic` is kept for models with a closed form (none has one yet). A second
//! DOP853 run at `1e-12` checks the reference: their difference, printed, is about the error of
//! the looser run, so the reference's own error is likely smaller, and errors of the sweep near it
//! are not resolved.
//!
//! The cost is the median wall time of `--repeats` calls of `simulate` (nothing else is inside the
//! timed span: the model is set up once, the observer does nothing) and the right-hand side
//! evaluations. A run that fails (too many steps, step-size underflow on a stiff case, …) is kept
//! as a row with its message; only a failing reference stops the command.
//!
//! With `--long T`, every method also runs once to `T` at its middle tolerance (step size), and
//! the energy error `|E(t) − E(0)|` (for a model with an output `energy`) and the constraint
//! residuals are sampled against time: how the errors grow, which the sweep's single end time
//! does not show.
//!
//! Everything is computed first and rendered in memory; then every file is written under a
//! temporary name and renamed (`plot::write_atomic`), so a failure leaves no half-written file.

//!
//! - [`plan`]: the options and the settings to run;
//! - [`runs`]: the runs, on the model as one `dyn DynModel`;
//! - [`output`]: the CSV, the figures and the table.

pub mod output;
pub mod plan;
pub mod runs;

pub use plan::{Reference, WorkPrecisionArgs, DEFAULT_REPEATS, DEFAULT_T_END};

use mechgen_driver::models::{resolve, resolve_mode, resolve_params, Backend};
use mechgen_driver::CliError;
use std::path::Path;

/// Runs the command; returns what it prints on stdout (the table and the files written).
pub fn work_precision(args: &WorkPrecisionArgs) -> Result<String, CliError> {
    let plan = plan::plan(args)?;
    let resolved = resolve(&args.model, Backend::Generated)?;
    let info = resolved.info();
    let mode = resolve_mode(info, args.mode.as_deref())?.ok_or_else(|| {
        CliError::usage(
            "work-precision compares runs in one mode: name it with --mode (auto is for run)",
        )
    })?;
    let params = resolve_params(info, &args.sets)?;
    if args.reference == Reference::Analytic && runs::analytic_solution(info.name).is_none() {
        return Err(runs::no_closed_form(info.name));
    }
    let stem = match args.mode {
        Some(_) => format!("{}-{}", info.name, info.modes[mode].name),
        None => info.name.to_string(),
    };
    let dir = args.out.clone().unwrap_or_else(|| Path::new("out/work-precision").join(&stem));
    // Before the runs, so that an unusable directory does not cost a sweep.
    std::fs::create_dir_all(&dir)
        .map_err(|e| CliError::usage(format!("cannot create '{}': {e}", dir.display())))?;
    let sweep =
        runs::Sweep { args, plan: &plan, mode, params, backend: resolved.backend, stem, dir };
    let m = sweep.run(resolved.model)?;
    let written = output::write_outputs(&m)?;
    Ok(output::table(args, &m, &written))
}
