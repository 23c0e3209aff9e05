//! A model named on the command line, as one value: a compiled model found by name in the
//! registry of `mechgen-models` ([`compiled`]), or a model file, parsed, derived and checked as
//! at build time and run by the interpreter; either way a `Box<dyn DynModel>` ([`resolve`]),
//! whose every call runs monomorphised on the concrete model. Also what every command that runs
//! a model resolves against it: the mode ([`resolve_mode`]), the parameters
//! ([`resolve_params`]), the model file behind it ([`model_source`]), and how a failed run is
//! worded ([`failure_message`]).

use crate::error::CliError;
use crate::model_file;
use crate::suggest::suggest;
use mechgen_runtime::{CompiledModel, DynModel, ModelInfo, SimError};
use std::path::PathBuf;

/// Every compiled model of this build (`mechgen_models::models()`), in file-name order.
pub fn compiled() -> &'static [CompiledModel] {
    mechgen_models::models()
}

/// Where a model is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// The compiled model (the default for a compiled model's name).
    Generated,
    /// The model's file, evaluated at run time (refused if it changed since the build); the
    /// only backend of a model file.
    Interpreted,
}

impl Backend {
    /// `generated` or `interpreted`, as reports name it.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Generated => "generated",
            Backend::Interpreted => "interpreted",
        }
    }
}

/// A model resolved from its name on the command line.
pub struct Resolved {
    /// The model with its file's parameter values.
    pub model: Box<dyn DynModel>,
    /// What evaluates it: `generated` (a compiled model) or `interpreted` (a model file's graph
    /// compiled into tapes at run time).
    pub backend: &'static str,
}

impl Resolved {
    /// The model's description.
    pub fn info(&self) -> &'static ModelInfo {
        self.model.info()
    }
}

/// The model `model` names, on `backend`.
///
/// `model` is a compiled model's name (its generated code; with [`Backend::Interpreted`] the file
/// it was built from, if unchanged since the build) or the path of a `.toml` model file (or `-`,
/// standard input), which is parsed, derived and checked like at build time and evaluated by the
/// interpreted backend. An unknown name and a bad file are bad input.
pub fn resolve(model: &str, backend: Backend) -> Result<Resolved, CliError> {
    if is_model_file(model) {
        if model != model_file::STDIN && std::path::Path::new(model).symlink_metadata().is_err() {
            return Err(CliError::usage(format!(
                "no such model file '{model}'; compiled models: {}",
                model_names()
            )));
        }
        return interpret(model);
    }
    let entry = compiled_model(model)?;
    match backend {
        Backend::Interpreted => interpret(&compiled_model_file(entry)?),
        Backend::Generated => Ok(Resolved { model: (entry.new)(), backend: "generated" }),
    }
}

/// A path (rather than a compiled model's name; [`model_file::is_path`]). A bare compiled
/// model's name stays the model even when a file of that name is in the working directory.
fn is_model_file(name: &str) -> bool {
    let bare_name = !name.ends_with(".toml")
        && !name.contains('/')
        && !name.contains(std::path::MAIN_SEPARATOR);
    model_file::is_path(name) && !(bare_name && CompiledModel::find(compiled(), name).is_some())
}

/// The model file behind `model`: the path itself, or the file a compiled model was built from.
pub fn model_source(model: &str) -> Option<PathBuf> {
    if model == model_file::STDIN {
        return None; // no file to protect
    }
    if is_model_file(model) {
        return Some(model.into());
    }
    CompiledModel::find(compiled(), model).map(|m| PathBuf::from(m.file))
}

/// The file a compiled model was built from (`--backend interpreted` on a model's name), if it is
/// still there with the same text.
fn compiled_model_file(entry: &CompiledModel) -> Result<String, CliError> {
    let (name, path) = (entry.info.name, entry.file);
    let text = std::fs::read(path).map_err(|e| {
        CliError::usage(format!(
            "the interpreted backend runs model '{name}' from its file '{path}', which cannot be read ({e}); rebuild or run the file path"
        ))
    })?;
    if fnv1a(&text) != entry.file_hash {
        return Err(CliError::usage(format!(
            "model file '{path}' of model '{name}' changed since the build; rebuild or run the file path (mechgen run {path} --backend interpreted)"
        )));
    }
    Ok(path.to_string())
}

/// FNV-1a, as the generator records it in the registry (`CompiledModel::file_hash`).
#[cfg(feature = "check")]
pub fn fnv1a(bytes: &[u8]) -> u64 {
    mechgen_codegen::fnv1a(bytes)
}

/// FNV-1a, as the generator records it in the registry (`CompiledModel::file_hash`).
#[cfg(not(feature = "check"))]
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// A model file, parsed, derived and checked like at build time, as the interpreted backend (its
/// graph compiled into tapes at run time: no rebuild).
#[cfg(feature = "check")]
fn interpret(path: &str) -> Result<Resolved, CliError> {
    let source = model_file::read(path)?;
    let model = interpret_source(model_file::display_name(path), &source)?;
    Ok(Resolved { model, backend: "interpreted" })
}

/// The model text `source` (named `name` in diagnostics), parsed, derived and checked like at
/// build time, as the interpreted backend. (The one place where the interpreter becomes a
/// `dyn DynModel`, so that its simulation is compiled once.)
#[cfg(feature = "check")]
pub fn interpret_source(name: &str, source: &str) -> Result<Box<dyn DynModel>, CliError> {
    let model = mechgen_codegen::load_verified(name, source)
        .map_err(|e| CliError::diagnostics(e.to_string()))?
        .interpret();
    Ok(mechgen_runtime::dynamic::boxed(model))
}

#[cfg(not(feature = "check"))]
fn interpret(path: &str) -> Result<Resolved, CliError> {
    Err(CliError::usage(format!(
        "'{path}' is a model file: running model files needs the `check` feature of mechgen"
    )))
}

fn model_names() -> String {
    compiled().iter().map(|m| m.info.name).collect::<Vec<_>>().join(", ")
}

/// The compiled model called `name`; a `.toml` path or an unknown name is bad input.
pub fn compiled_model(name: &str) -> Result<&'static CompiledModel, CliError> {
    if let Some(entry) = CompiledModel::find(compiled(), name) {
        return Ok(entry);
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
        suggest(name, compiled().iter().map(|m| m.info.name)),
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

/// `error: ...` text of a simulation failure; initialization errors get the time, mode and
/// (guessed) initial state that [`SimError`]'s own Display has for the other variants.
pub fn failure_message(model: &dyn DynModel, mode: usize, t0: f64, e: &SimError) -> String {
    match e {
        SimError::Init(_) => {
            let d = model.dims();
            let mut q = vec![0.0; d.q.0];
            let mut u = vec![0.0; d.u.0];
            model.initial_coordinates(&mut q);
            model.initial_velocities(t0, &q, &mut u);
            format!(
                "{e}, starting {} (the model file's initial guess)",
                model.state_report(mode, t0, &q, &u)
            )
        }
        _ => e.to_string(),
    }
}
