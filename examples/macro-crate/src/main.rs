//! Two models compiled where they are used, by `mechgen_macros::model!`, without a build
//! script: a bead on a hoop from its model file (`models/hoop.toml`), and a mass on a spring
//! from a model text. Runs both, compares the spring with its closed form, and exits with 1
//! when a run does not certify its answer (as `mechgen run` does).
#![forbid(unsafe_code)]
use std::process::ExitCode;

use mechgen_runtime::{simulate, Control, Model, SimOptions, Summary};

// `pub mod hoop { ... }`: the module a build script would write for the file. Editing the file
// rebuilds this crate.
mechgen_macros::model!("models/hoop.toml");

// A model's text: a literal of several lines. Its errors are located inside the string.
mechgen_macros::model! {
    r#"
[model]
name = "spring"
doc = "A mass on a linear spring: x(t) = x0 cos(sqrt(k/m) t)."

[parameters]
m = 2.0
k = 8.0
x0 = 0.1

[coordinates]
x = "v"

[velocities]
u = ["v"]

[dynamics]
mass = "diag(m)"
force = ["-k * x"]

[initial]
fixed = ["x"]
q = { x = "x0" }
u = { v = 0 }

[outputs]
energy = "m * v.powi(2) / 2 + k * x.powi(2) / 2"

[[invariants]]
name = "energy"
expr = "m * v.powi(2) / 2 + k * x.powi(2) / 2"
tolerance = 1e-6
"#
}

/// Runs `model` from its model file's initial state to `t_end`; the failures its summary shows
/// (a stop before `t_end`, an invariant that did not hold) are added to `failures`.
fn run<M: Model>(model: &M, t_end: f64, failures: &mut Vec<String>) -> Option<Summary<M>>
where
    mechgen_runtime::nalgebra::DefaultAllocator:
        mechgen_runtime::ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let options = SimOptions { mode: info.default_mode, t_end, ..SimOptions::default() };
    let summary = match simulate(model, &options, |_, _, _, _| Control::Continue) {
        Ok(s) => s,
        Err(e) => {
            failures.push(format!("{}: {e}", info.name));
            return None;
        }
    };
    println!(
        "{:<8} t = 0 .. {}, {} steps, drift |phi| <= {:.1e}",
        info.name, summary.t, summary.steps, summary.max_constraint_residual.position
    );
    if let Some(stop) = summary.stopped_early.as_ref().filter(|s| !s.reason.requested()) {
        failures.push(format!("{}: stopped at t = {}: {}", info.name, stop.t, stop.reason));
    }
    for inv in &summary.invariants {
        println!("         invariant {inv}");
        if !inv.ok {
            failures.push(format!("{}: invariant {}", info.name, inv.name));
        }
    }
    Some(summary)
}

fn main() -> ExitCode {
    let mut failures = Vec::new();
    run(&hoop::Model::default(), 5.0, &mut failures);

    let spring = spring::Model::default();
    let t_end = 3.0;
    if let Some(summary) = run(&spring, t_end, &mut failures) {
        let p = spring.params();
        let exact = p.x0 * ((p.k / p.m).sqrt() * t_end).cos();
        let error = (summary.q[0] - exact).abs();
        println!("         x({t_end}) = {:.12}, closed form {exact:.12}", summary.q[0]);
        if error > 1e-6 * p.x0 {
            failures.push(format!("spring: x(t_end) is {error:.1e} from its closed form"));
        }
    }

    if failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        eprintln!("error: {}", failures.join("; "));
        ExitCode::FAILURE
    }
}
