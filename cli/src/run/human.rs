//! The summary of a run for people (the default output of `mechgen run` and `mechgen`).

use super::report::{Named, RunReport};
use mechgen_driver::text::{h, stabilization_text};
use mechgen_runtime::contact::Impact;
use mechgen_runtime::Stabilization;
use std::fmt::Write as _;

/// A residual or tolerance: 3 significant digits in scientific notation.
fn e3(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.3e}")
    }
}

fn rows(n: usize) -> String {
    if n == 1 {
        "1 row".into()
    } else {
        format!("{n} rows")
    }
}

/// The summary for people (the default output of `mechgen run` and `mechgen`).
pub fn human(r: &RunReport) -> String {
    fn line(s: &mut String, k: &str, v: String) {
        let _ = writeln!(s, "{k:<22}{v}");
    }
    let mut s = String::new();
    line(&mut s, "model", r.model.to_string());
    if !r.doc.is_empty() {
        line(&mut s, "", r.doc.to_string());
    }
    line(
        &mut s,
        "mode",
        format!(
            "{}{} ({} of A u' = b: {})",
            r.run.mode,
            if r.mode_auto { ", selected by auto" } else { "" },
            rows(r.mode_rows),
            if r.mode_constraints.is_empty() {
                "none".into()
            } else {
                r.mode_constraints.join(", ")
            }
        ),
    );
    match (r.run.method.name(), r.dt) {
        // RK4 has no error control: its step is the setting that matters, the tolerances none.
        ("rk4", Some(dt)) => line(
            &mut s,
            "method",
            format!("{} ({} backend), fixed step {}", r.run.method.name(), r.backend, h(dt)),
        ),
        (_, dt) => {
            line(
                &mut s,
                "method",
                format!(
                    "{} ({} backend), rtol {:e}, atol {:e}",
                    r.run.method.name(),
                    r.backend,
                    r.rtol,
                    r.atol
                ),
            );
            if let Some(dt) = dt {
                line(&mut s, "initial step", h(dt));
            }
        }
    }
    line(&mut s, "stabilization", stabilization_text(&r.run.stabilization));
    line(
        &mut s,
        "parameters",
        r.params.iter().map(|(k, v)| format!("{k} = {}", h(*v))).collect::<Vec<_>>().join(", "),
    );
    line(&mut s, "interval", format!("t = {} .. {}", h(r.t0), h(r.t_end)));
    line(
        &mut s,
        "steps",
        format!(
            "{} accepted, {} rejected, {} rhs evaluations",
            r.run.steps, r.run.rejected, r.run.rhs_evals
        ),
    );
    if r.run.jacobians > 0 || r.run.decompositions > 0 {
        line(
            &mut s,
            "implicit solves",
            format!("{} Jacobians, {} LU decompositions", r.run.jacobians, r.run.decompositions),
        );
    }
    if matches!(r.run.stabilization, Stabilization::Projection(_)) {
        let (ip, iv) = r.run.max_projection_iterations;
        line(
            &mut s,
            "projections",
            format!(
                "{} (at most {ip} position and {iv} velocity Gauss-Newton iterations)",
                r.run.projections
            ),
        );
    }
    line(&mut s, "wall time", format!("{:.3} ms", r.run.wall_s * 1e3));
    line(
        &mut s,
        "initial position",
        format!(
            "{} Newton iterations, max |phi| = {}",
            r.run.init.position_iterations,
            e3(r.run.init.position_residual)
        ),
    );
    line(
        &mut s,
        "initial velocity",
        format!(
            "projection |du|_M = {} ({} iterations), max |r| {} -> {}",
            e3(r.run.init.velocity_change),
            r.run.init.velocity_iterations,
            e3(r.run.init.velocity_residual_before),
            e3(r.run.init.velocity_residual)
        ),
    );
    if let Some((path, rows)) = &r.csv {
        line(&mut s, "trajectory", format!("{path} ({rows} rows)"));
    }
    s.push('\n');

    // State table: initial (consistent) and final values side by side.
    let names =
        r.initial.q.iter().chain(&r.initial.u).chain(&r.initial.outputs).map(|(k, _)| k.len());
    let nw = names.max().unwrap_or(1).max(6);
    let cw = 22;
    let init_head = format!("initial (t = {})", h(r.initial.t));
    let final_head = format!("final (t = {})", h(r.final_state.t));
    let _ = writeln!(s, "{:<11}{:<nw$}  {:>cw$}  {:>cw$}", "", "", init_head, final_head);
    let group = |s: &mut String, title: &str, a: &Named, b: &Named| {
        for (i, ((k, v0), (_, v1))) in a.iter().zip(b).enumerate() {
            let t = if i == 0 { title } else { "" };
            let _ = writeln!(s, "  {t:<9}{k:<nw$}  {:>cw$}  {:>cw$}", h(*v0), h(*v1));
        }
    };
    group(&mut s, "q", &r.initial.q, &r.final_state.q);
    group(&mut s, "u", &r.initial.u, &r.final_state.u);
    group(&mut s, "outputs", &r.initial.outputs, &r.final_state.outputs);
    s.push('\n');

    line(
        &mut s,
        "constraint residual",
        format!(
            "position {}, velocity {} (max over the run); position {}, velocity {} at the end; \
             at most {} of the bound",
            e3(r.run.max_constraint_residual.position),
            e3(r.run.max_constraint_residual.velocity),
            e3(r.run.final_constraint_residual.position),
            e3(r.run.final_constraint_residual.velocity),
            e3(r.run.drift_bound_ratio)
        ),
    );
    line(
        &mut s,
        "rank of A",
        format!("min {}, max {} ({})", r.run.min_rank, r.run.max_rank, rows(r.mode_rows)),
    );
    line(
        &mut s,
        "reaction consistency",
        format!(
            "max |G lambda - c| = {} (backward error {}, relative to c {})",
            e3(r.run.max_consistency_residual),
            e3(r.run.max_consistency_residual_rel),
            e3(r.run.max_consistency_residual_rhs_rel)
        ),
    );
    if r.run.final_mode_name != r.run.mode {
        line(&mut s, "final mode", r.run.final_mode_name.to_string());
    }
    if r.has_reactions {
        let contacts = r
            .run
            .reaction_residuals
            .iter()
            .map(|(c, v)| format!("{c} {}", e3(*v)))
            .collect::<Vec<_>>()
            .join(", ");
        line(&mut s, "reaction fit", format!("max |H x - A'lambda| / |A'lambda| = {}; per contact {contacts} (a contact above {} fails the run)", e3(r.run.max_reaction_residual), e3(r.reaction_fit_tol)));
    }
    if r.run.indeterminate {
        let conditions = if !r.has_conditions {
            "no unilateral conditions declared".to_string()
        } else if r.run.unchecked_conditions.is_empty() {
            "every unilateral condition checked (none depends on the undetermined part)".to_string()
        } else {
            format!("conditions of {} not checkable (they depend on the undetermined part; no release based on them)", r.run.unchecked_conditions.join(", "))
        };
        line(&mut s, "reactions", format!("indeterminate (rank H below the unknowns): the minimum-norm ones reported; {conditions}"));
    }
    for (k, i) in r.run.invariants.iter().enumerate() {
        line(&mut s, if k == 0 { "invariants" } else { "" }, i.to_string());
    }
    if r.run.gap_grazes > 0 {
        line(
            &mut s,
            "gap grazes",
            format!(
                "{} (a gap touched 0 without approaching beyond the run's noise; not closures)",
                r.run.gap_grazes
            ),
        );
    }
    let impacts = r.events.iter().filter(|e| e.impact.is_some()).count();
    if impacts > 0 {
        let captures = r.events.iter().filter(|e| e.kind == "capture").count();
        line(&mut s, "impacts", format!("{impacts} ({captures} of them captures)"));
    }
    for (i, e) in r.events.iter().enumerate() {
        let what = match (e.reaction, e.ranks) {
            (Some(re), _) => format!("{} {} ({} fails)", e.kind, e.name, re),
            (None, Some((before, after))) => format!("rank of A {before} -> {after} in"),
            (None, None) => format!("{} {}", e.kind, e.name),
        };
        let q = e.q.iter().map(|(k, v)| format!("{k} = {}", h(*v))).collect::<Vec<_>>().join(", ");
        line(
            &mut s,
            if i == 0 { "events" } else { "" },
            format!("t = {}: {what}, {} -> {}; {q}", h(e.t), e.from_mode, e.to_mode),
        );
        if let Some(imp) = &e.impact {
            line(&mut s, "", format!("  {}", impact_line(imp, r.velocities)));
        }
    }
    if let Some(stop) = &r.stopped_early {
        let asked =
            if stop.requested { " (as asked)" } else { " -- NOT at t_end: the run is incomplete" };
        line(&mut s, "stopped", format!("at t = {}: {}{asked}", h(stop.t), stop.reason));
    }
    s
}

/// What an impact did, in one line: the contacts, the velocities that jumped, the normal
/// impulses and the changes of the invariants.
fn impact_line(i: &Impact, velocities: &[&str]) -> String {
    let mut parts = vec![format!(
        "{}{}",
        if i.contacts.is_empty() { "no contact".to_string() } else { i.contacts.join(", ") },
        if i.indeterminate { " (impulses indeterminate)" } else { "" }
    )];
    for (c, n) in &i.captured {
        parts.push(format!("captured {c} after {n} bounce{}", if *n == 1 { "" } else { "s" }));
    }
    if !i.lifted.is_empty() {
        parts.push(format!("lifted {}", i.lifted.join(", ")));
    }
    let jumps: Vec<String> = velocities
        .iter()
        .zip(i.u_before.iter().zip(&i.u_after))
        .filter(|(_, (b, a))| b != a)
        .map(|(n, (b, a))| format!("{n} {} -> {}", h(*b), h(*a)))
        .collect();
    if !jumps.is_empty() {
        parts.push(jumps.join(", "));
    }
    let impulses: Vec<String> =
        i.normal_impulses.iter().map(|(c, p)| format!("{c} {}", h(*p))).collect();
    if !impulses.is_empty() {
        parts.push(format!("normal impulse {}", impulses.join(", ")));
    }
    for (n, b, a) in &i.changes {
        parts.push(format!("{n} {} -> {}", h(*b), h(*a)));
    }
    parts.join("; ")
}
