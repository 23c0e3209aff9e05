//! `mechgen run`: resolves the model (a compiled model or a model file, as one `dyn DynModel`),
//! its mode and parameters, then simulates, writing the CSV as the run goes, and gives the
//! [`RunReport`].

use super::args::RunArgs;
use super::csv::CsvFile;
use super::report::{EventReport, Named, RunReport, StateValues, StopReport};
use mechgen_driver::models::{
    failure_message, model_source, resolve, resolve_mode, resolve_params,
};
use mechgen_driver::text::csv_number;
use mechgen_driver::CliError;
use mechgen_runtime::contact::ForceOptions;
use mechgen_runtime::reaction::ReactionOptions;
use mechgen_runtime::{
    defaults, Control, DynModel, InitOptions, InitialOverrides, ModelInfo, ReactionKind, SimError,
    SimOptions,
};
use std::io;

/// Extra CSV columns of a model with contacts: every reaction component, every condition, every
/// gap, and the fit of each contact's declared reactions (`residual:CONTACT`), `NaN` where the
/// mode does not have them; and the mode's name.
fn force_columns(info: &ModelInfo) -> Vec<String> {
    let mut cols = Vec::new();
    for r in info.reactions {
        match r.kind {
            ReactionKind::Free => cols.extend((0..r.columns).map(|i| format!("{}[{i}]", r.name))),
            ReactionKind::Direction => cols.push(r.name.to_string()),
        }
    }
    cols.extend(
        info.reactions.iter().filter(|r| r.has_condition).map(|r| format!("holds:{}", r.name)),
    );
    cols.extend(info.contacts.iter().filter(|c| c.has_gap).map(|c| format!("gap:{}", c.name)));
    cols.extend(
        contacts_with_reactions(info).map(|c| format!("residual:{}", info.contacts[c].name)),
    );
    cols
}

/// The contacts that declare a reaction.
fn contacts_with_reactions(info: &ModelInfo) -> impl Iterator<Item = usize> + '_ {
    (0..info.contacts.len()).filter(|&c| info.reactions.iter().any(|r| r.contact == c))
}

/// Values for [`force_columns`] at a state, and the rank of `A` there.
fn force_values(
    model: &dyn DynModel,
    mode: usize,
    t: f64,
    q: &[f64],
    u: &[f64],
) -> (Vec<f64>, Option<usize>) {
    let info = model.info();
    let (reaction, forces) = (ReactionOptions::default(), ForceOptions::default());
    let report = model.evaluate_forces(mode, t, q, u, &reaction, &forces).ok();
    let mut out = Vec::new();
    for r in info.reactions {
        let v = report.as_ref().and_then(|f| f.reactions.iter().find(|x| x.name == r.name));
        out.extend((0..r.columns).map(|i| v.map_or(f64::NAN, |v| v.values[i])));
    }
    for r in info.reactions.iter().filter(|r| r.has_condition) {
        let c = report.as_ref().and_then(|f| f.conditions.iter().find(|c| c.reaction == r.name));
        out.push(c.map_or(f64::NAN, |c| c.value));
    }
    for c in info.contacts.iter().filter(|c| c.has_gap) {
        let g = report.as_ref().and_then(|f| f.gaps.iter().find(|g| g.contact == c.name));
        out.push(g.map_or(f64::NAN, |g| g.value));
    }
    for c in contacts_with_reactions(info) {
        let r = report
            .as_ref()
            .and_then(|f| f.contact_residuals.iter().find(|r| r.0 == info.contacts[c].name));
        out.push(r.map_or(f64::NAN, |r| r.1));
    }
    (out, report.map(|r| r.constraint_rank))
}

/// Checks `args` against the compiled models (or reads the model file it names) and runs the
/// simulation.
pub fn run(args: &RunArgs) -> Result<RunReport, CliError> {
    let resolved = resolve(&args.model, args.backend)?;
    let info = resolved.info();
    let mode = resolve_mode(info, args.mode.as_deref())?;
    let params = resolve_params(info, &args.sets)?;
    // Created last: an error above leaves no temporary file.
    let csv = match &args.csv {
        Some(path) => Some(CsvFile::create(path, model_source(&args.model).as_deref())?),
        None => None,
    };
    let runner = Runner { args, mode, params, csv, backend: resolved.backend };
    runner.run(resolved.model)
}

/// The runtime's settings of a run as `args` asks for them, starting in `mode`.
pub fn sim_options(args: &RunArgs, mode: usize) -> SimOptions {
    SimOptions {
        mode,
        t0: 0.0,
        t_end: args.t_end,
        rtol: args.rtol,
        atol: args.atol,
        dt: args.dt,
        method: args.method,
        stabilization: args.stabilization,
        sample: args.sample,
        switch: !args.no_switch,
        capture_velocity: args.capture_velocity,
        growth_limit: args.growth_limit,
        ..SimOptions::default()
    }
}

/// The parsed and resolved options of a run.
struct Runner<'a> {
    args: &'a RunArgs,
    /// `None`: `auto`, selected from the initial state.
    mode: Option<usize>,
    params: Vec<(usize, f64)>,
    csv: Option<CsvFile>,
    /// `generated` (a compiled model) or `interpreted` (a model file's graph, compiled into tapes).
    backend: &'static str,
}

fn named(names: &'static [&'static str], values: &[f64]) -> Named {
    names.iter().copied().zip(values.iter().copied()).collect()
}

fn state_values(model: &dyn DynModel, t: f64, q: &[f64], u: &[f64]) -> StateValues {
    let info = model.info();
    let mut out = vec![0.0; info.outputs.len()];
    model.outputs(t, q, u, &mut out);
    StateValues {
        t,
        q: named(info.coordinates, q),
        u: named(info.velocities, u),
        outputs: named(info.outputs, &out),
    }
}

impl Runner<'_> {
    /// Simulates `model`, writing the CSV as the run goes.
    fn run(self, mut model: Box<dyn DynModel>) -> Result<RunReport, CliError> {
        let Runner { args, mode, params, mut csv, backend } = self;
        for &(i, v) in &params {
            model.set_param(i, v);
        }
        let info = model.info();
        let mode_auto = mode.is_none();
        let mode = match mode {
            Some(k) => k,
            None => {
                let init = InitOptions::default();
                let overrides = InitialOverrides::default();
                model
                    .select_mode(0.0, &init, overrides, defaults::CONDITION_TOL, defaults::GAP_TOL)
                    .map_err(|e| CliError::usage(format!("--mode auto: {e}")))?
                    .mode
            }
        };
        let options = sim_options(args, mode);
        let with_forces = !info.contacts.is_empty();

        // The first failed write of the CSV: it stops the run.
        let mut write_error: Option<io::Error> = None;
        if let Some(f) = csv.as_mut() {
            let mut header: Vec<String> = std::iter::once("t")
                .chain(info.coordinates.iter().copied())
                .chain(info.velocities.iter().copied())
                .chain(info.outputs.iter().copied())
                .map(str::to_string)
                .collect();
            if with_forces {
                header.extend(force_columns(info));
                header.push("rank".into());
                header.push("mode".into());
            }
            if let Err(e) = f.line(header.iter().map(String::as_str)) {
                write_error = Some(e);
            }
        }
        let mut outputs = vec![0.0; info.outputs.len()];
        let mut rows = 0usize;
        let model = &*model;
        let mut observer = |t: f64, mode_now: usize, q: &[f64], u: &[f64]| {
            if write_error.is_some() {
                return Control::Stop;
            }
            if let Some(f) = csv.as_mut() {
                model.outputs(t, q, u, &mut outputs);
                let (forces, rank) = if with_forces {
                    force_values(model, mode_now, t, q, u)
                } else {
                    (Vec::new(), None)
                };
                let mode_cells = with_forces
                    .then(|| {
                        [
                            rank.map_or_else(|| "NaN".to_string(), |r| r.to_string()),
                            info.modes[mode_now].name.to_string(),
                        ]
                    })
                    .into_iter()
                    .flatten();
                let cells = std::iter::once(t)
                    .chain(q.iter().copied())
                    .chain(u.iter().copied())
                    .chain(outputs.iter().copied())
                    .chain(forces)
                    .map(csv_number)
                    .chain(mode_cells);
                if let Err(e) = f.line(cells) {
                    write_error = Some(e);
                    return Control::Stop;
                }
                rows += 1;
            }
            Control::Continue
        };
        let result = model.simulate_reporting(&options, InitialOverrides::default(), &mut observer);

        // A run that failed after it started is reported as far as it went, with the failure as
        // the reason it stopped (and exits 1 after the report); one that never started is only
        // an error.
        let (summary, failure) = match result {
            Ok(s) => (s, None),
            Err(f) => {
                // Dropping the CSV removes its temporary file: a failed run leaves none.
                csv = None;
                let e = f.error;
                match f.partial {
                    Some(partial) => {
                        let message = failure_message(model, mode, options.t0, &e);
                        (*partial, Some((e.class(), message)))
                    }
                    None => {
                        return Err(match e {
                            SimError::InvalidInput(_) => CliError::usage(e.to_string()),
                            _ => CliError::failure(failure_message(model, mode, options.t0, &e)),
                        })
                    }
                }
            }
        };
        // `--csv -` read by a reader that went away (`| head`): the run stopped, quietly.
        let reader_gone = matches!((&write_error, &csv), (Some(e), Some(f)) if f.reader_gone(e));
        if let Some(e) = write_error.filter(|_| !reader_gone) {
            let path = csv.as_ref().map_or_else(String::new, CsvFile::shown);
            return Err(CliError::failure(format!("writing '{path}': {e}")));
        }
        let csv_report = match csv {
            Some(f) => {
                let path = f.shown();
                match f.finish() {
                    Err(e) if !reader_gone => {
                        return Err(CliError::failure(format!("writing '{path}': {e}")))
                    }
                    _ => Some((path, rows)),
                }
            }
            None => None,
        };

        let mode_info = &info.modes[mode];
        Ok(RunReport {
            mode_auto,
            velocities: info.velocities,
            model: info.name,
            doc: info.doc,
            mode_constraints: mode_info
                .constraints
                .iter()
                .map(|&c| info.constraints[c].name)
                .collect(),
            mode_rows: mode_info.rows,
            backend,
            no_switch: args.no_switch,
            rtol: args.rtol,
            atol: args.atol,
            dt: args.dt,
            sample: args.sample,
            t0: options.t0,
            t_end: args.t_end,
            params: info
                .parameters
                .iter()
                .enumerate()
                .map(|(i, p)| (p.name, model.param(i)))
                .collect(),
            initial: state_values(model, options.t0, &summary.initial_q, &summary.initial_u),
            final_state: state_values(model, summary.t, &summary.q, &summary.u),
            csv: csv_report,
            events: summary
                .events
                .iter()
                .map(|e| EventReport {
                    t: e.t,
                    kind: e.kind.as_str(),
                    name: e.name,
                    reaction: e.reaction,
                    from_mode: info.modes[e.from_mode].name,
                    to_mode: info.modes[e.to_mode].name,
                    q: named(info.coordinates, &e.q),
                    ranks: e.ranks,
                    impact_mode: e.impact.as_ref().map(|i| info.modes[i.impact_mode].name),
                    impact: e.impact.clone(),
                })
                .collect(),
            has_reactions: !info.reactions.is_empty(),
            has_conditions: info.reactions.iter().any(|r| r.has_condition),
            reaction_fit_tol: options.forces.fit_tol_rel,
            stopped_early: summary.stopped_early.map(|s| StopReport {
                t: s.t,
                reason: match &failure {
                    Some((_, message)) => message.clone(),
                    None if reader_gone => {
                        "the reader of the CSV on standard output went away".into()
                    }
                    None => s.reason.to_string(),
                },
                requested: s.reason.requested(),
                failure: failure.as_ref().map(|(class, _)| *class),
            }),
            run: summary.figures,
        })
    }
}
