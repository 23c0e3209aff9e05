//! The `--json` summary of a run (its keys: docs/cli.md, "--json").

use super::report::{EventReport, Named, RunReport, StateValues};
use mechgen_runtime::contact::Impact;
use mechgen_runtime::{InvariantProblem, InvariantReport, Stabilization};
use serde_json::{json, Map, Value};

/// A JSON number, or `null` when not finite.
fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

fn object(values: &Named) -> Value {
    Value::Object(values.iter().map(|&(k, v)| (k.to_string(), num(v))).collect::<Map<_, _>>())
}

fn opt(x: Option<f64>) -> Value {
    x.map_or(Value::Null, num)
}

fn state_json(s: &StateValues) -> Value {
    json!({ "t": num(s.t), "q": object(&s.q), "u": object(&s.u), "outputs": object(&s.outputs) })
}

/// `{"name": ..}`, with the gains of Baumgarte and the tolerances of the projection.
pub fn stabilization_json(s: &Stabilization) -> Value {
    match *s {
        Stabilization::None | Stabilization::Auto => json!({ "name": s.name() }),
        Stabilization::Baumgarte { alpha, beta } => {
            json!({ "name": s.name(), "alpha": num(alpha), "beta": num(beta) })
        }
        Stabilization::Projection(p) => json!({
            "name": s.name(),
            "position_tol": num(p.position_tol),
            "velocity_tol": num(p.velocity_tol),
            "max_iterations": p.max_iterations,
        }),
    }
}

/// The `--json` summary (its keys: docs/cli.md, "--json").
pub fn json(r: &RunReport) -> String {
    let v = json!({
        "model": r.model,
        "mode": r.run.mode,
        "mode_auto": r.mode_auto,
        "final_mode": r.run.final_mode_name,
        "method": r.run.method.name(),
        "stabilization": stabilization_json(&r.run.stabilization),
        "backend": r.backend,
        "no_switch": r.no_switch,
        "rtol": num(r.rtol),
        "atol": num(r.atol),
        "dt": opt(r.dt),
        "sample": opt(r.sample),
        "t0": num(r.t0),
        "t_end": num(r.t_end),
        "params": object(&r.params),
        "steps": r.run.steps,
        "rejected": r.run.rejected,
        "rhs_evals": r.run.rhs_evals,
        "jacobians": r.run.jacobians,
        "decompositions": r.run.decompositions,
        "projections": r.run.projections,
        "max_projection_iterations": {
            "position": r.run.max_projection_iterations.0,
            "velocity": r.run.max_projection_iterations.1,
        },
        "wall_s": num(r.run.wall_s),
        "init": {
            "t": num(r.initial.t),
            "q": object(&r.initial.q),
            "u": object(&r.initial.u),
            "outputs": object(&r.initial.outputs),
            "position_iterations": r.run.init.position_iterations,
            "position_residual": num(r.run.init.position_residual),
            "velocity_residual_before": num(r.run.init.velocity_residual_before),
            "velocity_residual": num(r.run.init.velocity_residual),
            "velocity_iterations": r.run.init.velocity_iterations,
            "velocity_change": num(r.run.init.velocity_change),
        },
        "final": state_json(&r.final_state),
        // Kept as it was before `drift` (scripts read it): the same numbers as `drift.max`.
        "max_constraint_residual": { "position": num(r.run.max_constraint_residual.position), "velocity": num(r.run.max_constraint_residual.velocity) },
        "drift": {
            "max": { "position": num(r.run.max_constraint_residual.position), "velocity": num(r.run.max_constraint_residual.velocity) },
            "final": { "position": num(r.run.final_constraint_residual.position), "velocity": num(r.run.final_constraint_residual.velocity) },
            "bound_ratio": num(r.run.drift_bound_ratio),
        },
        "rank": { "min": r.run.min_rank, "max": r.run.max_rank, "rows": r.mode_rows },
        "consistency_residual": num(r.run.max_consistency_residual),
        "consistency_residual_rel": num(r.run.max_consistency_residual_rel),
        "consistency_residual_rhs_rel": num(r.run.max_consistency_residual_rhs_rel),
        "events": r.events.iter().map(|e| event_json(e, r.velocities)).collect::<Vec<_>>(),
        "indeterminate": r.run.indeterminate,
        "unchecked_conditions": r.run.unchecked_conditions,
        "reaction_residual": if r.has_reactions {
            json!({
                "max": num(r.run.max_reaction_residual),
                "contacts": r.run.reaction_residuals.iter().map(|(c, v)| (c.to_string(), num(*v))).collect::<serde_json::Map<String, Value>>(),
                "tolerance": num(r.reaction_fit_tol),
            })
        } else {
            Value::Null
        },
        "stopped_early": r.stopped_early.as_ref().map_or(Value::Null, |s| json!({
            "t": num(s.t),
            "reason": s.reason,
            "requested": s.requested,
            "failure": s.failure,
        })),
        "status": r.status(),
        "failure": r.failure(),
        "gap_grazes": r.run.gap_grazes,
        "invariants": r.run.invariants.iter().map(invariant_json).collect::<Vec<_>>(),
        "csv": r.csv.as_ref().map_or(Value::Null, |(path, rows)| json!({ "path": path, "rows": rows })),
    });
    serde_json::to_string_pretty(&v).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

/// One event of the run.
fn event_json(e: &EventReport, velocities: &[&str]) -> Value {
    json!({
        "t": num(e.t),
        "kind": e.kind,
        "constraint_or_contact": e.name,
        "reaction": e.reaction,
        "from_mode": e.from_mode,
        "to_mode": e.to_mode,
        "rank_before": e.ranks.map(|r| r.0),
        "rank_after": e.ranks.map(|r| r.1),
        "q": object(&e.q),
        "impact": e.impact.as_ref().map_or(Value::Null, |i| impact_json(i, velocities, e.impact_mode)),
    })
}

/// The impact of an event: who took part, `u` before and after, the impulses, what changed.
fn impact_json(i: &Impact, velocities: &[&str], impact_mode: Option<&str>) -> Value {
    let by_velocity = |v: &[f64]| -> Value {
        velocities
            .iter()
            .zip(v)
            .map(|(n, x)| (n.to_string(), num(*x)))
            .collect::<serde_json::Map<_, _>>()
            .into()
    };
    let pairs = |v: &[(&str, f64)]| -> Value {
        v.iter().map(|(n, x)| (n.to_string(), num(*x))).collect::<serde_json::Map<_, _>>().into()
    };
    json!({
        "contacts": i.contacts,
        "bounced": i.bounced,
        "captured": i.captured.iter().map(|(c, n)| json!({ "contact": c, "bounces": n })).collect::<Vec<_>>(),
        "lifted": i.lifted,
        "impact_mode": impact_mode,
        "u_before": by_velocity(&i.u_before),
        "u_after": by_velocity(&i.u_after),
        "impulse": by_velocity(&i.impulse),
        "normal_impulses": pairs(&i.normal_impulses),
        "gap_rates": i.gap_rates.iter().map(|(c, b, a)| (c.to_string(), json!({ "before": num(*b), "after": num(*a) }))).collect::<serde_json::Map<_, _>>(),
        "reactions": i.reactions.iter().map(|(n, x)| (n.to_string(), x.iter().map(|v| num(*v)).collect::<Value>())).collect::<serde_json::Map<_, _>>(),
        "indeterminate": i.indeterminate,
        "rank": i.rank,
        "rows": i.rows,
        "changes": i.changes.iter().map(|(n, b, a)| (n.to_string(), json!({ "before": num(*b), "after": num(*a) }))).collect::<serde_json::Map<_, _>>(),
    })
}

fn invariant_json(i: &InvariantReport) -> Value {
    json!({
        "name": i.name,
        "initial": num(i.initial),
        "max_deviation": num(i.max_deviation),
        "max_relative_deviation": opt(i.max_relative_deviation),
        "t_max_deviation": num(i.t_max_deviation),
        "tolerance": num(i.tolerance),
        "absolute": i.absolute,
        "ok": i.ok,
        "problem": i.problem.map(|p| match p {
            InvariantProblem::Exceeded { t } => json!({ "kind": "exceeded", "t": num(t) }),
            InvariantProblem::NotFinite { t } => json!({ "kind": "not_finite", "t": num(t) }),
            InvariantProblem::ZeroInitial => json!({ "kind": "zero_initial" }),
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn not_finite_is_null() {
        assert_eq!(num(f64::NAN), Value::Null);
        assert_eq!(num(1.5), json!(1.5));
    }
}
