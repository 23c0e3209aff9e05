//! Simulates the model compiled by `build.rs` (`models/particle.toml`): a particle on the outside
//! of a circle, which it leaves where its normal force vanishes. Prints the run's figures, the
//! model's outputs at the end and the release against its closed form, and exits with 1 when the
//! run does not certify its answer (as `mechgen run` does).
#![forbid(unsafe_code)]
use std::process::ExitCode;

use mechgen_runtime::{evaluate_forces, simulate, Control, EventKind, Model, SimOptions};

/// The generated code: one module per model file, here `models::particle`, and the registry
/// `models()` (every model as a value, to choose one by name at run time), which this program
/// does not use. Generated code does not warn about what a program leaves unused.
mod models {
    include!(concat!(env!("OUT_DIR"), "/mechgen_models.rs"));
}
use models::particle;

fn main() -> ExitCode {
    // Run-time parameters, with the model file's defaults for the others: no rebuild needed.
    let params = particle::Params { v0: 0.5, ..particle::Params::default() };
    let model = particle::Model::new(params);
    let info = model.info();

    let options = SimOptions {
        mode: info.default_mode,
        t_end: 1.5,
        ..SimOptions::default() // dopri5, rtol 1e-8, atol 1e-10, stabilization auto
    };
    // The observer sees (t, mode, q, u) at the start and after every accepted step; it could
    // write a trajectory, or stop the run with Control::Stop.
    let mut samples = 0;
    let summary = match simulate(&model, &options, |_t, _mode, _q, _u| {
        samples += 1;
        Control::Continue
    }) {
        Ok(s) => s,
        Err(e) => {
            // A failure names the time, the mode and the state.
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };

    println!("{}: {}", info.name, info.doc);
    println!(
        "run        t = {} .. {}, {} -> {}, {} steps ({} rejected, {} rhs evaluations, {} observer calls)",
        options.t0,
        summary.t,
        summary.mode,
        summary.final_mode_name,
        summary.steps,
        summary.rejected,
        summary.rhs_evals,
        samples,
    );
    println!(
        "checks     drift |phi| <= {:.1e}, |r| <= {:.1e}; reaction backward error <= {:.1e}; reaction fit <= {:.1e}",
        summary.max_constraint_residual.position,
        summary.max_constraint_residual.velocity,
        summary.max_consistency_residual_rel,
        summary.max_reaction_residual,
    );

    // The physical reaction at the consistent initial state, by name.
    let (p, init) = (model.params(), &summary.init);
    if let Ok(forces) = evaluate_forces(&model, options.mode, options.t0, &init.q, &init.u) {
        for r in &forces.reactions {
            let closed = p.m * p.g - p.m * p.v0 * p.v0 / p.R;
            println!(
                "reaction   {} = {:.12} at t = 0 (m g - m v0^2/R = {closed:.12})",
                r.name, r.values[0]
            );
        }
    }

    // The release, against the closed form.
    for e in summary.events.iter().filter(|e| e.kind == EventKind::Release) {
        let cos_theta = e.q[1] / e.q[0].hypot(e.q[1]);
        let closed = (2.0 + p.v0 * p.v0 / (p.g * p.R)) / 3.0;
        println!(
            "release    {} at t = {:.9} ({} fails): cos theta = {cos_theta:.12}, closed form {closed:.12}",
            e.name,
            e.t,
            e.reaction.unwrap_or("?"),
        );
    }

    // The model's [outputs], evaluated at the final state.
    let mut outputs = vec![0.0; info.outputs.len()];
    model.outputs(summary.t, &summary.q, &summary.u, &mut outputs);
    let q: Vec<String> = info
        .coordinates
        .iter()
        .zip(summary.q.iter())
        .map(|(n, v)| format!("{n} = {v:.6}"))
        .collect();
    let out: Vec<String> =
        info.outputs.iter().zip(&outputs).map(|(n, v)| format!("{n} = {v:.6}")).collect();
    println!("final      {}; {}", q.join(", "), out.join(", "));

    // What the run certifies beyond the errors `simulate` returns: it reached t_end (unless a
    // stop was asked for) and every declared invariant held.
    let mut failures = Vec::new();
    if let Some(stop) = summary.stopped_early.filter(|s| !s.reason.requested()) {
        failures.push(format!("stopped at t = {}: {}", stop.t, stop.reason));
    }
    for inv in &summary.invariants {
        println!("invariant  {inv}");
        if !inv.ok {
            failures.push(format!("invariant {}", inv.name));
        }
    }
    if failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        eprintln!("error: {}", failures.join("; "));
        ExitCode::FAILURE
    }
}
