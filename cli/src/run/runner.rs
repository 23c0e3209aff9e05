//! `mechgen run`: resolves the model, mode and parameters, then simulates through a
//! [`ModelVisitor`] so that the concrete generated model type (stack-sized) is used.
//! [`visit_resolved`] does the resolving for every command that simulates a model
//! (`mechgen work-precision` too).

use super::args::{Backend, RunArgs};
use super::output::{csv_number, CsvFile};
use super::{model_file, suggest, CliError};
use mechgen_models::{visit_model, MODELS, MODEL_FILES};
use mechgen_runtime::nalgebra::{DefaultAllocator, OVector, U1};
use mechgen_runtime::{
    defaults, evaluate_forces, select_mode, simulate, Control, InitOptions, Model, ModelAllocator,
    ModelInfo, ModelVisitor, ReactionKind, RunFigures, SimError, SimOptions, StateReport,
};
use std::io;

/// A named value (coordinate, velocity, parameter or output).
pub type Named = Vec<(&'static str, f64)>;

/// One state with its outputs.
#[derive(Clone, Debug)]
pub struct StateValues {
    pub t: f64,
    pub q: Named,
    pub u: Named,
    pub outputs: Named,
}

/// Everything a run reports, independent of the model type: the runtime's figures of the run
/// ([`RunFigures`]), and what the command adds to them: the model's names, the settings asked for,
/// the states with their names and outputs, the CSV written.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub model: &'static str,
    pub doc: &'static str,
    /// The starting mode was selected by `auto`.
    pub mode_auto: bool,
    /// The names of the quasi-velocities (of an impact's `u` before and after).
    pub velocities: &'static [&'static str],
    /// Constraints of the mode, and its rows of `A u̇ = b`.
    pub mode_constraints: Vec<&'static str>,
    pub mode_rows: usize,
    pub backend: &'static str,
    pub no_switch: bool,
    pub rtol: f64,
    pub atol: f64,
    pub dt: Option<f64>,
    pub sample: Option<f64>,
    pub t0: f64,
    pub t_end: f64,
    pub params: Named,
    pub initial: StateValues,
    pub final_state: StateValues,
    /// The CSV written, and its data rows.
    pub csv: Option<(String, usize)>,
    /// The run's events, with the names of their modes and coordinates.
    pub events: Vec<EventReport>,
    /// The model declares reactions (the reaction fit means something), and conditions.
    pub has_reactions: bool,
    pub has_conditions: bool,
    /// The fit above which a contact's declared reactions fail the run.
    pub reaction_fit_tol: f64,
    /// Where and why the run ended before `t_end` (`None`: it reached `t_end`), as said to the
    /// user.
    pub stopped_early: Option<StopReport>,
    /// The runtime's figures of the run: steps, evaluations, drift, ranks, consistency,
    /// reactions, invariants, initial values.
    pub run: RunFigures,
}

/// The end of a run before `t_end`.
#[derive(Clone, Debug)]
pub struct StopReport {
    pub t: f64,
    pub reason: String,
    /// Asked for (`--no-switch`, a user event with `stop = true`): not a failure.
    pub requested: bool,
}

impl RunReport {
    /// Why the run's answer cannot be trusted, if it cannot: a stop before `t_end` that was not
    /// asked for, a declared invariant that failed. The command prints the report, then exits 1
    /// with this message.
    pub fn failure(&self) -> Option<String> {
        let mut why = Vec::new();
        if let Some(stop) = self.stopped_early.as_ref().filter(|s| !s.requested) {
            why.push(format!(
                "the run stopped at t = {} before t_end = {}: {}",
                super::output::h(stop.t),
                super::output::h(self.t_end),
                stop.reason
            ));
        }
        why.extend(self.run.invariants.iter().filter(|i| !i.ok).map(|i| format!("invariant {i}")));
        (!why.is_empty()).then(|| why.join("; "))
    }
}

/// One event of the run (`events` of docs/cli.md).
#[derive(Clone, Debug)]
pub struct EventReport {
    pub t: f64,
    pub kind: &'static str,
    /// The contact (release, re-contact) or the user event.
    pub name: &'static str,
    /// For a release: the reaction whose condition failed.
    pub reaction: Option<&'static str>,
    pub from_mode: &'static str,
    pub to_mode: &'static str,
    pub q: Named,
    /// For a rank change: the rank of `A` before and after.
    pub ranks: Option<(usize, usize)>,
    /// For an impact or a capture: what it did (velocities in the order of
    /// `ModelInfo::velocities`).
    pub impact: Option<Box<mechgen_runtime::Impact>>,
    /// The impact mode's name (the constraints the impulse imposed).
    pub impact_mode: Option<&'static str>,
}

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
fn force_values<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
) -> (Vec<f64>, Option<usize>)
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let report = evaluate_forces(model, mode, t, q, u).ok();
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
    visit_resolved(&args.model, args.backend, |info, backend| {
        let mode = resolve_mode(info, args.mode.as_deref())?;
        let params = resolve_params(info, &args.sets)?;
        // Created last: an error above leaves no temporary file.
        let csv = match &args.csv {
            Some(path) => Some(CsvFile::create(path, model_source(&args.model).as_deref())?),
            None => None,
        };
        Ok(Runner { args, mode, params, csv, backend })
    })?
}

/// Resolves `model` and visits the concrete model type with the visitor that `make` builds from
/// the model's info and the backend's name (`generated` or `interpreted`).
///
/// `model` is a compiled model's name (its generated code; with [`Backend::Interpreted`] the file
/// it was built from, if unchanged since the build) or the path of a `.toml` model file, which is
/// parsed, derived and checked like at build time and evaluated by the interpreted backend. An
/// unknown name, a bad file and whatever `make` refuses are bad input.
pub fn visit_resolved<V, F>(model: &str, backend: Backend, make: F) -> Result<V::Output, CliError>
where
    V: ModelVisitor,
    F: FnOnce(&'static ModelInfo, &'static str) -> Result<V, CliError>,
{
    if is_model_file(model) {
        if model != model_file::STDIN && std::path::Path::new(model).symlink_metadata().is_err() {
            return Err(CliError::usage(format!(
                "no such model file '{model}'; compiled models: {}",
                model_names()
            )));
        }
        return visit_file(model, make);
    }
    let info = resolve_model(model)?;
    if backend == Backend::Interpreted {
        return visit_file(&compiled_model_file(info.name)?, make);
    }
    let visitor = make(info, "generated")?;
    visit_model(info.name, visitor).ok_or_else(|| {
        CliError::failure(format!(
            "internal: model '{}' is listed but cannot be dispatched",
            info.name
        ))
    })
}

/// A path (rather than a compiled model's name; [`model_file::is_path`]). A bare compiled
/// model's name stays the model even when a file of that name is in the working directory.
///
/// [`model_file::is_path`]: super::model_file::is_path
fn is_model_file(name: &str) -> bool {
    let bare_name = !name.ends_with(".toml")
        && !name.contains('/')
        && !name.contains(std::path::MAIN_SEPARATOR);
    model_file::is_path(name) && !(bare_name && MODELS.iter().any(|m| m.name == name))
}

/// The model file behind `model`: the path itself, or the file a compiled model was built from.
pub(crate) fn model_source(model: &str) -> Option<std::path::PathBuf> {
    if model == model_file::STDIN {
        return None; // no file to protect
    }
    if is_model_file(model) {
        return Some(model.into());
    }
    MODEL_FILES.iter().find(|f| f.0 == model).map(|f| std::path::PathBuf::from(f.1))
}

/// The file a compiled model was built from (`--backend interpreted` on a model's name), if it is
/// still there with the same text.
fn compiled_model_file(name: &str) -> Result<String, CliError> {
    let Some(&(_, path, hash)) = MODEL_FILES.iter().find(|f| f.0 == name) else {
        return Err(CliError::usage(format!(
            "internal: model '{name}' has no recorded model file"
        )));
    };
    let text = std::fs::read(path).map_err(|e| {
        CliError::usage(format!(
            "the interpreted backend runs model '{name}' from its file '{path}', which cannot be read ({e}); rebuild or run the file path"
        ))
    })?;
    if fnv1a(&text) != hash {
        return Err(CliError::usage(format!(
            "model file '{path}' of model '{name}' changed since the build; rebuild or run the file path (mechgen run {path} --backend interpreted)"
        )));
    }
    Ok(path.to_string())
}

/// FNV-1a, as the generator records it in `MODEL_FILES`.
#[cfg(feature = "check")]
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    mechgen_codegen::fnv1a(bytes)
}

#[cfg(not(feature = "check"))]
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// A model file, parsed, derived and checked like at build time, then handed to the visitor as
/// the interpreted backend (its graph compiled into tapes at run time: no rebuild).
#[cfg(feature = "check")]
fn visit_file<V, F>(path: &str, make: F) -> Result<V::Output, CliError>
where
    V: ModelVisitor,
    F: FnOnce(&'static ModelInfo, &'static str) -> Result<V, CliError>,
{
    let source = model_file::read(path)?;
    let model = mechgen_codegen::load_verified(model_file::display_name(path), &source)
        .map_err(|e| CliError::diagnostics(e.to_string()))?
        .interpret();
    let visitor = make(model.info(), "interpreted")?;
    Ok(visitor.visit(model))
}

#[cfg(not(feature = "check"))]
fn visit_file<V, F>(path: &str, _make: F) -> Result<V::Output, CliError>
where
    V: ModelVisitor,
    F: FnOnce(&'static ModelInfo, &'static str) -> Result<V, CliError>,
{
    Err(CliError::usage(format!(
        "'{path}' is a model file: running model files needs the `check` feature of mechgen"
    )))
}

fn model_names() -> String {
    MODELS.iter().map(|m| m.name).collect::<Vec<_>>().join(", ")
}

/// The compiled model called `name`; a `.toml` path or an unknown name is bad input.
pub fn resolve_model(name: &str) -> Result<&'static ModelInfo, CliError> {
    if let Some(info) = MODELS.iter().find(|m| m.name == name) {
        return Ok(info);
    }
    let looks_like_path =
        name.ends_with(".toml") || name.contains('/') || name.contains(std::path::MAIN_SEPARATOR);
    if looks_like_path {
        return Err(CliError::usage(format!(
            "no such model file '{name}'; compiled models: {}",
            model_names()
        )));
    }
    Err(CliError::usage(format!(
        "unknown model '{name}'{}; compiled models: {}",
        suggest(name, MODELS.iter().map(|m| m.name)),
        model_names()
    )))
}

/// The index of mode `name`, or the model's default mode; `None` for `auto` (`--mode auto`, or
/// `default_mode = "auto"` without `--mode`), which the run selects from the initial state.
pub fn resolve_mode(info: &ModelInfo, name: Option<&str>) -> Result<Option<usize>, CliError> {
    let Some(name) = name else {
        return Ok((!info.default_mode_auto).then_some(info.default_mode));
    };
    if name == "auto" && info.mode_index(name).is_none() {
        return Ok(None);
    }
    info.mode_index(name).map(Some).ok_or_else(|| {
        CliError::usage(format!(
            "model '{}' has no mode '{name}'{}; modes: {}, or auto",
            info.name,
            suggest(name, info.modes.iter().map(|m| m.name)),
            info.modes.iter().map(|m| m.name).collect::<Vec<_>>().join(", ")
        ))
    })
}

/// `--set` values as (parameter index, value).
pub fn resolve_params(
    info: &ModelInfo,
    sets: &[(String, f64)],
) -> Result<Vec<(usize, f64)>, CliError> {
    sets.iter()
        .map(|(name, value)| {
            info.parameters.iter().position(|p| p.name == name).map(|i| (i, *value)).ok_or_else(
                || {
                    CliError::usage(format!(
                        "model '{}' has no parameter '{name}'{}; parameters: {}",
                        info.name,
                        suggest(name, info.parameters.iter().map(|p| p.name)),
                        info.parameters
                            .iter()
                            .map(|p| format!("{} = {}", p.name, p.default))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                },
            )
        })
        .collect()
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
        ..SimOptions::default()
    }
}

/// The parsed and resolved options; visits the concrete model type.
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

fn state_values<M: Model>(
    model: &M,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
) -> StateValues
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let mut out = vec![0.0; info.outputs.len()];
    model.outputs(t, q, u, &mut out);
    StateValues {
        t,
        q: named(info.coordinates, q.as_slice()),
        u: named(info.velocities, u.as_slice()),
        outputs: named(info.outputs, &out),
    }
}

/// `error: ...` text of a simulation failure; initialization errors get the time, mode and
/// (guessed) initial state that [`SimError`]'s own Display has for the other variants.
pub fn failure_message<M: Model>(model: &M, mode: usize, t0: f64, e: &SimError) -> String
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    match e {
        SimError::Init(_) => {
            let d = model.dims();
            let mut q = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
            let mut u = OVector::<f64, M::U>::zeros_generic(d.u, U1);
            model.initial_coordinates(&mut q);
            model.initial_velocities(t0, &q, &mut u);
            format!(
                "{e}, starting {} (the model file's initial guess)",
                StateReport::new(model, mode, t0, &q, &u)
            )
        }
        _ => e.to_string(),
    }
}

impl ModelVisitor for Runner<'_> {
    type Output = Result<RunReport, CliError>;

    fn visit<M: Model>(self, mut model: M) -> Self::Output
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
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
                select_mode(&model, 0.0, &init, defaults::CONDITION_TOL, defaults::GAP_TOL)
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
        let result = simulate(&model, &options, |t, mode_now, q, u| {
            if write_error.is_some() {
                return Control::Stop;
            }
            if let Some(f) = csv.as_mut() {
                model.outputs(t, q, u, &mut outputs);
                let (forces, rank) = if with_forces {
                    force_values(&model, mode_now, t, q, u)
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
        });

        let summary = match result {
            Ok(s) => s,
            Err(e) => {
                // Dropping the CSV removes its temporary file.
                drop(csv);
                return Err(match e {
                    SimError::InvalidInput(_) => CliError::usage(e.to_string()),
                    _ => CliError::failure(failure_message(&model, mode, options.t0, &e)),
                });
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
            initial: state_values(&model, options.t0, &summary.init.q, &summary.init.u),
            final_state: state_values(&model, summary.t, &summary.q, &summary.u),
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
                reason: if reader_gone {
                    "the reader of the CSV on standard output went away".into()
                } else {
                    s.reason.to_string()
                },
                requested: s.reason.requested(),
            }),
            run: summary.figures,
        })
    }
}
