//! What `mechgen` prints and writes: the model list, the human and JSON summaries, the CSV file.

use super::files::{CreateError, OutFile};
use super::run::{EventReport, Named, RunReport, StateValues};
use super::CliError;
use mechgen_runtime::{Impact, InvariantProblem, InvariantReport, ModelInfo, Stabilization};
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// `mechgen list`: `name  nq=.. n=..  modes: A(rows) B(rows)  default A`, names aligned.
pub fn list(models: &[&ModelInfo]) -> String {
    let width = models.iter().map(|m| m.name.len()).max().unwrap_or(0);
    let mut s = String::new();
    for m in models {
        let modes = |implicit: bool| -> Vec<String> {
            m.modes
                .iter()
                .filter(|md| md.implicit == implicit)
                .map(|md| format!("{}({})", md.name, md.rows))
                .collect()
        };
        let default = m.modes.get(m.default_mode).map_or("?", |md| md.name);
        let after = modes(true);
        let after = if after.is_empty() {
            String::new()
        } else {
            format!("  after releases and closures: {}", after.join(" "))
        };
        let _ = writeln!(
            s,
            "{:<width$}  nq={} n={}  modes: {}  default {}{after}",
            m.name,
            m.coordinates.len(),
            m.velocities.len(),
            modes(false).join(" "),
            default
        );
    }
    s
}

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

/// The stabilization for people: `none`, `baumgarte (alpha = 10, beta = 10)`, `projection`.
pub fn stabilization_text(s: &Stabilization) -> String {
    match *s {
        Stabilization::Baumgarte { alpha, beta } => {
            format!("baumgarte (alpha = {}, beta = {})", h(alpha), h(beta))
        }
        _ => s.name().to_string(),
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
        })),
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

/// About 10 significant digits, for people.
pub fn h(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-4..1e7).contains(&a) {
        let digits = (9 - a.log10().floor() as i32).clamp(0, 15) as usize;
        let s = format!("{x:.digits$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    } else {
        format!("{x:.9e}")
    }
}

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
            "position {}, velocity {} (max over the run); position {}, velocity {} at the end",
            e3(r.run.max_constraint_residual.position),
            e3(r.run.max_constraint_residual.velocity),
            e3(r.run.final_constraint_residual.position),
            e3(r.run.final_constraint_residual.velocity)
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

/// A CSV cell with full precision (shortest round-trip digits).
pub fn csv_number(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The CSV of a run (`--csv PATH`), written by the rule of every file `mechgen` writes
/// ([`super::files`]): a symbolic link is followed, a FIFO or device written directly, a regular
/// file replaced atomically when the run succeeds (an existing file stays untouched on failure);
/// a directory, or the model file being run, is refused (bad input, exit 2). `--csv -` writes to
/// standard output.
pub struct CsvFile {
    out: CsvOut,
}

enum CsvOut {
    File(OutFile),
    Stdout(BufWriter<io::StdoutLock<'static>>),
}

/// The name of standard output in the summary and in messages.
const STDOUT_NAME: &str = "<stdout>";

impl CsvFile {
    /// Opens the destination (or creates the temporary file); a bad destination is bad input
    /// (exit 2). `model_file`: the model file being run, which the CSV must not replace.
    pub fn create(path: &Path, model_file: Option<&Path>) -> Result<Self, CliError> {
        if is_stdout(path) {
            return Ok(Self { out: CsvOut::Stdout(BufWriter::new(io::stdout().lock())) });
        }
        let shown = path.display();
        match OutFile::create(path, model_file) {
            Ok(out) => Ok(Self { out: CsvOut::File(out) }),
            Err(CreateError::Refused(why)) => {
                Err(CliError::usage(format!("--csv '{shown}' {why}")))
            }
            Err(CreateError::Open(e)) => {
                Err(CliError::usage(format!("cannot create the CSV '{shown}': {e}")))
            }
        }
    }

    /// The destination as shown: its path (symbolic links resolved), or `<stdout>`.
    pub fn shown(&self) -> String {
        match &self.out {
            CsvOut::File(f) => f.target().display().to_string(),
            CsvOut::Stdout(_) => STDOUT_NAME.to_string(),
        }
    }

    /// Whether `e`, from [`CsvFile::line`], says that the reader of standard output went away.
    pub fn reader_gone(&self, e: &io::Error) -> bool {
        matches!(self.out, CsvOut::Stdout(_)) && e.kind() == io::ErrorKind::BrokenPipe
    }

    /// Writes one comma-separated line.
    pub fn line<S: AsRef<str>>(&mut self, cells: impl IntoIterator<Item = S>) -> io::Result<()> {
        let w: &mut dyn Write = match &mut self.out {
            CsvOut::File(f) => f.writer()?,
            CsvOut::Stdout(w) => w,
        };
        for (i, c) in cells.into_iter().enumerate() {
            if i > 0 {
                w.write_all(b",")?;
            }
            w.write_all(c.as_ref().as_bytes())?;
        }
        w.write_all(b"\n")
    }

    /// Flushes; a regular file is synced and renamed onto the destination. Dropped without it,
    /// the temporary file is removed. A reader of standard output that went away by now has had
    /// all it wanted: not an error.
    pub fn finish(self) -> io::Result<()> {
        match self.out {
            CsvOut::File(f) => f.finish(),
            CsvOut::Stdout(mut w) => match w.flush() {
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
                other => other,
            },
        }
    }
}

/// Whether `--csv PATH` means standard output (`-`).
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers() {
        for x in [0.1, 1.0 / 3.0, -2.5e-17, 6.02e23, 123456.789, 0.0] {
            assert_eq!(csv_number(x).parse::<f64>().unwrap(), x);
        }
        assert_eq!(csv_number(1e-20), "1e-20");
        assert_eq!(h(2.5), "2.5");
        assert_eq!(h(-1.55), "-1.55");
        assert_eq!(num(f64::NAN), Value::Null);
    }
}
