//! `mechgen run`: resolves the model, mode and parameters, then simulates through a
//! [`ModelVisitor`] so that the concrete generated model type (stack-sized) is used.

use super::args::{Backend, RunArgs};
use super::output::{csv_number, CsvFile};
use super::{suggest, CliError};
use mechgen::models::{visit_model, MODELS};
use mechgen::runtime::nalgebra::{DefaultAllocator, OVector, U1};
use mechgen::runtime::{
    simulate, Control, Model, ModelAllocator, ModelInfo, ModelVisitor, SimError, SimOptions, StateReport,
};
use std::io;
use std::path::Path;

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

/// Everything a run reports, independent of the model type.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub model: &'static str,
    pub doc: &'static str,
    pub mode: &'static str,
    /// Constraints of the mode, and its rows of `A u̇ = b`.
    pub mode_constraints: Vec<&'static str>,
    pub mode_rows: usize,
    pub method: &'static str,
    pub backend: &'static str,
    pub no_switch: bool,
    pub rtol: f64,
    pub atol: f64,
    pub dt: Option<f64>,
    pub sample: Option<f64>,
    pub t0: f64,
    pub t_end: f64,
    pub params: Named,
    pub steps: usize,
    pub rejected: usize,
    pub rhs_evals: usize,
    pub wall_s: f64,
    pub initial: StateValues,
    pub init_position_iterations: usize,
    pub init_position_residual: f64,
    pub init_velocity_residual_before: f64,
    pub init_velocity_residual: f64,
    pub init_velocity_iterations: usize,
    pub init_velocity_change: f64,
    pub final_state: StateValues,
    pub max_position_residual: f64,
    pub max_velocity_residual: f64,
    pub min_rank: usize,
    pub max_rank: usize,
    pub consistency_residual: f64,
    pub consistency_residual_rel: f64,
    /// The CSV written, and its data rows.
    pub csv: Option<(String, usize)>,
}

/// Checks `args` against the compiled models and runs the simulation.
pub fn run(args: &RunArgs) -> Result<RunReport, CliError> {
    if args.backend == Backend::Interpreted {
        return Err(CliError::usage(
            "the interpreted backend is not available yet; use --backend generated with a compiled model (see 'mechgen list')",
        ));
    }
    let info = resolve_model(&args.model)?;
    let mode = resolve_mode(info, args.mode.as_deref())?;
    let params = resolve_params(info, &args.sets)?;
    let csv = match &args.csv {
        Some(path) => Some(CsvFile::create(path)?),
        None => None,
    };
    let runner = Runner { args, mode, params, csv };
    visit_model(info.name, runner).unwrap_or_else(|| {
        Err(CliError::failure(format!("internal: model '{}' is listed but cannot be dispatched", info.name)))
    })
}

fn model_names() -> String {
    MODELS.iter().map(|m| m.name).collect::<Vec<_>>().join(", ")
}

/// The compiled model called `name`; a `.toml` path or an unknown name is bad input.
pub fn resolve_model(name: &str) -> Result<&'static ModelInfo, CliError> {
    if let Some(info) = MODELS.iter().find(|m| m.name == name) {
        return Ok(info);
    }
    let path = Path::new(name);
    let looks_like_path = name.ends_with(".toml") || name.contains('/') || name.contains(std::path::MAIN_SEPARATOR);
    if looks_like_path {
        if path.is_file() {
            return Err(CliError::usage(format!(
                "'{name}' is a model file: running uncompiled model files needs the interpreted backend, which is not available yet; compiled models: {}",
                model_names()
            )));
        }
        return Err(CliError::usage(format!(
            "no such model file '{name}' (and running model files needs the interpreted backend, not available yet); compiled models: {}",
            model_names()
        )));
    }
    Err(CliError::usage(format!(
        "unknown model '{name}'{}; compiled models: {}",
        suggest(name, MODELS.iter().map(|m| m.name)),
        model_names()
    )))
}

/// The index of mode `name`, or the model's default mode.
pub fn resolve_mode(info: &ModelInfo, name: Option<&str>) -> Result<usize, CliError> {
    let Some(name) = name else {
        return Ok(info.default_mode);
    };
    info.mode_index(name).ok_or_else(|| {
        CliError::usage(format!(
            "model '{}' has no mode '{name}'{}; modes: {}",
            info.name,
            suggest(name, info.modes.iter().map(|m| m.name)),
            info.modes.iter().map(|m| m.name).collect::<Vec<_>>().join(", ")
        ))
    })
}

/// `--set` values as (parameter index, value).
pub fn resolve_params(info: &ModelInfo, sets: &[(String, f64)]) -> Result<Vec<(usize, f64)>, CliError> {
    sets.iter()
        .map(|(name, value)| {
            info.parameters.iter().position(|p| p.name == name).map(|i| (i, *value)).ok_or_else(|| {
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
            })
        })
        .collect()
}

/// The parsed and resolved options; visits the concrete model type.
struct Runner<'a> {
    args: &'a RunArgs,
    mode: usize,
    params: Vec<(usize, f64)>,
    csv: Option<CsvFile>,
}

fn named(names: &'static [&'static str], values: &[f64]) -> Named {
    names.iter().copied().zip(values.iter().copied()).collect()
}

fn state_values<M: Model>(model: &M, t: f64, q: &OVector<f64, M::Q>, u: &OVector<f64, M::U>) -> StateValues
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
fn failure_message<M: Model>(model: &M, mode: usize, t0: f64, e: &SimError) -> String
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
            format!("{e}, starting {} (the model file's initial guess)", StateReport::new(model, mode, t0, &q, &u))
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
        let Runner { args, mode, params, mut csv } = self;
        for &(i, v) in &params {
            model.set_param(i, v);
        }
        let info = model.info();
        let options = SimOptions {
            mode,
            t0: 0.0,
            t_end: args.t_end,
            rtol: args.rtol,
            atol: args.atol,
            dt: args.dt,
            sample: args.sample,
            ..SimOptions::default()
        };

        let mut write_error: Option<io::Error> = None;
        if let Some(f) = csv.as_mut() {
            let header: Vec<&str> = std::iter::once("t")
                .chain(info.coordinates.iter().copied())
                .chain(info.velocities.iter().copied())
                .chain(info.outputs.iter().copied())
                .collect();
            if let Err(e) = f.line(header.iter().copied()) {
                write_error = Some(e);
            }
        }
        let mut outputs = vec![0.0; info.outputs.len()];
        let mut rows = 0usize;
        let result = simulate(&model, &options, |t, q, u| {
            if write_error.is_some() {
                return Control::Stop;
            }
            if let Some(f) = csv.as_mut() {
                model.outputs(t, q, u, &mut outputs);
                let cells =
                    std::iter::once(t).chain(q.iter().copied()).chain(u.iter().copied()).chain(outputs.iter().copied());
                if let Err(e) = f.line(cells.map(csv_number)) {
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
        if let Some(e) = write_error {
            let path = csv.as_ref().map_or_else(String::new, |f| f.path().display().to_string());
            return Err(CliError::failure(format!("writing '{path}': {e}")));
        }
        let csv_report = match csv {
            Some(f) => {
                let path = f.path().display().to_string();
                f.finish().map_err(|e| CliError::failure(format!("writing '{path}': {e}")))?;
                Some((path, rows))
            }
            None => None,
        };

        let mode_info = &info.modes[mode];
        Ok(RunReport {
            model: info.name,
            doc: info.doc,
            mode: summary.mode,
            mode_constraints: mode_info.constraints.iter().map(|&c| info.constraints[c].name).collect(),
            mode_rows: mode_info.rows,
            method: args.method,
            backend: "generated",
            no_switch: args.no_switch,
            rtol: args.rtol,
            atol: args.atol,
            dt: args.dt,
            sample: args.sample,
            t0: options.t0,
            t_end: args.t_end,
            params: info.parameters.iter().enumerate().map(|(i, p)| (p.name, model.param(i))).collect(),
            steps: summary.steps,
            rejected: summary.rejected,
            rhs_evals: summary.rhs_evals,
            wall_s: summary.wall_s,
            initial: state_values(&model, options.t0, &summary.init.q, &summary.init.u),
            init_position_iterations: summary.init.position_iterations,
            init_position_residual: summary.init.position_residual,
            init_velocity_residual_before: summary.init.velocity_residual_before,
            init_velocity_residual: summary.init.velocity_residual,
            init_velocity_iterations: summary.init.velocity_iterations,
            init_velocity_change: summary.init.velocity_change,
            final_state: state_values(&model, summary.t, &summary.q, &summary.u),
            max_position_residual: summary.max_constraint_residual.position,
            max_velocity_residual: summary.max_constraint_residual.velocity,
            min_rank: summary.min_rank,
            max_rank: summary.max_rank,
            consistency_residual: summary.max_consistency_residual,
            consistency_residual_rel: summary.max_consistency_residual_rel,
            csv: csv_report,
        })
    }
}
