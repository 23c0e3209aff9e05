//! From the raw model file to a checked symbolic model ([`ModelDef`]): names resolved and
//! validated, expressions parsed into the graph, sizes and dependencies checked. All errors of a
//! file are collected and reported together.
//!
//! This module holds the entry points ([`load_model`], [`load_scene`]) and the driver,
//! `Lowerer::lower`, which reads the sections in a fixed order. What it drives is the state of
//! `lowerer`; what it produces, the types of `ir`. The sections themselves are read by the
//! sibling modules: `declarations` (parameters, coordinates, velocities, definitions, and the
//! rules a name follows), `dynamics` (rates, mass, force), `constraints` (constraints, modes),
//! `contacts` (contacts, reactions), `events`, `invariants`, `initial` and `outputs`; `release`
//! adds the modes reached by releasing contacts. What names stand for and what an expression may
//! use is in `scope`; reading one expression, in `expressions`.

use super::declarations::Velocities;
use super::ir::{ModelDef, Spans};
use super::lowerer::Lowerer;
use super::prune::prune_coordinates;
use super::raw;
use super::release::close_modes;
use super::scene::SceneModes;
use crate::diag::{Diagnostic, FileErrors};

/// Reads, parses and checks the model file at `path`.
pub fn load_model(path: &str, source: &str) -> Result<ModelDef, FileErrors> {
    let errors = |diagnostics| FileErrors {
        path: path.to_string(),
        source: source.to_string(),
        diagnostics,
    };
    let raw = match raw::parse(source) {
        Ok(r) => r,
        Err((message, span)) => {
            let span = span.unwrap_or(0..0);
            let hint = toml_hint(&message);
            let mut d = Diagnostic::new(format!("model file: {message}"), span);
            d.hint = hint;
            return Err(errors(vec![d]));
        }
    };
    let mut l = Lowerer::new(source);
    let model = l.lower(raw, path);
    if let Some(over) = l.graph.over_budget() {
        // Past the budget, nodes are wrongly 0: errors but the budget's own are artefacts.
        l.diags.retain(|d| d.message.contains("too large for the generator"));
        if l.diags.is_empty() {
            l.diags.push(crate::budget::budget_diagnostic(over, "lowering it"));
        }
    }
    if l.diags.is_empty() {
        Ok(model.expect("a model without errors"))
    } else {
        l.diags.sort_by_key(|d| d.span.start);
        Err(errors(l.diags))
    }
}

/// The model file a scene file (`path`, `source`) names, resolved as [`load_scene`] resolves it
/// (relative to the scene file); `None` for a model file, or a scene file that does not parse
/// (whose errors [`load_scene`] reports).
pub fn scene_model_file(path: &str, source: &str) -> Option<std::path::PathBuf> {
    if !raw::is_scene_file(source) {
        return None;
    }
    let scene: raw::RawSceneFile = toml::from_str(source).ok()?;
    let dir = std::path::Path::new(path).parent().unwrap_or(std::path::Path::new("."));
    Some(dir.join(scene.model.get_ref()))
}

/// Reads a scene file (`path`, `source`): loads the model file it names, replaces that file's
/// `[scene]` with the scene file's and its name with the scene's. Errors in the scene file are
/// reported against it; errors in the model file against the model file.
pub fn load_scene(path: &str, source: &str) -> Result<ModelDef, FileErrors> {
    let scene_errors = |diagnostics| FileErrors {
        path: path.to_string(),
        source: source.to_string(),
        diagnostics,
    };
    let scene: raw::RawSceneFile = toml::from_str(source).map_err(|e| {
        scene_errors(vec![Diagnostic::new(
            format!("scene file: {}", e.message()),
            e.span().unwrap_or(0..0),
        )
        .with_hint("a scene file has `name`, `model` (the model file) and a [scene] table")])
    })?;
    let model_path =
        scene_model_file(path, source).expect("a scene file that parses names its model");
    let model_source = crate::source_file::read(&model_path, &model_path.display().to_string())
        .map_err(|e| {
            let message = match e {
                crate::source_file::SourceError::Unreadable(why) => {
                    format!("cannot read the model file `{}`: it {why}", model_path.display())
                }
                not_utf8 => not_utf8.message(""),
            };
            scene_errors(vec![Diagnostic::new(message, scene.model.span())])
        })?;
    let model_path = model_path.display().to_string();
    let mut raw_model = raw::parse(&model_source).map_err(|(message, span)| FileErrors {
        path: model_path.clone(),
        source: model_source.clone(),
        diagnostics: vec![Diagnostic::new(format!("model file: {message}"), span.unwrap_or(0..0))],
    })?;
    // The scene's names are checked here, against the model file's, so that their errors point
    // into the scene file.
    let mut diags = Vec::new();
    let modes: Vec<&str> = raw_model.modes.0.iter().map(|(k, _)| k.get_ref().as_str()).collect();
    let outputs: Vec<&str> =
        raw_model.outputs.0.iter().map(|(k, _)| k.get_ref().as_str()).collect();
    let invariants: Vec<&str> =
        raw_model.invariants.iter().map(|i| i.get_ref().name.get_ref().as_str()).collect();
    let sc = scene.scene.get_ref();
    for (wanted, known, what) in [
        (&sc.modes, &modes, "mode"),
        (&sc.outputs, &outputs, "output"),
        (&sc.invariants, &invariants, "invariant"),
    ] {
        for w in wanted.iter().flatten() {
            // A model without [modes] has the one mode `all`.
            let implicit_all = what == "mode" && modes.is_empty() && w.get_ref() == "all";
            if !known.contains(&w.get_ref().as_str()) && !implicit_all {
                diags.push(
                    Diagnostic::new(format!("the model has no {what} `{}`", w.get_ref()), w.span())
                        .with_hint(format!("its {what}s are: {}", known.join(", "))),
                );
            }
        }
    }
    let name = scene.name.get_ref();
    let name_ok = !name.is_empty()
        && name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !name_ok || syn::parse_str::<syn::Ident>(name).is_err() {
        diags.push(
            Diagnostic::new(format!("`{name}` is not a valid module name"), scene.name.span())
                .with_hint("use ASCII letters, digits and `_`, starting with a letter"),
        );
    }
    if !diags.is_empty() {
        return Err(scene_errors(diags));
    }
    raw_model.model.get_mut().name =
        toml::Spanned::new(raw_model.model.get_ref().name.span(), name.clone());
    if !scene.doc.is_empty() {
        raw_model.model.get_mut().doc = scene.doc.clone();
    }
    raw_model.scene = Some(scene.scene);
    let mut l = Lowerer::new(&model_source);
    let model = l.lower(raw_model, &model_path);
    let mut diagnostics = std::mem::take(&mut l.diags);
    drop(l);
    if diagnostics.is_empty() {
        Ok(model.expect("a model without errors"))
    } else {
        diagnostics.sort_by_key(|d| d.span.start);
        Err(FileErrors { path: model_path, source: model_source, diagnostics })
    }
}

fn toml_hint(message: &str) -> Option<String> {
    if message.contains("unknown field") && message.contains("`model`") {
        // An unknown top-level section (the message lists the known ones).
        Some("the sections are [model] [parameters] [coordinates] [velocities] [quasi_velocities] [definitions] [dynamics] [[constraints]] [modes] [[contacts]] [[reactions]] [[events]] [[invariants]] [initial] [outputs] [scene]".into())
    } else if message.contains("missing field") {
        Some("docs/model-format.md lists the required keys".into())
    } else {
        None
    }
}

impl Lowerer<'_> {
    /// Reads the sections in order; each can use what the ones before it declared. Errors are
    /// sorted by position afterwards, but those at the same position keep this order.
    fn lower(&mut self, raw: raw::RawFile, path: &str) -> Option<ModelDef> {
        let model = raw.model.into_inner();
        let name = model.name.get_ref().clone();
        self.valid_identifier(&name, model.name.span());

        let params = self.parameters(&raw.parameters);
        // Coordinates and velocities are declared before any expression is read, so that rates,
        // definitions and everything after can use all of them.
        let coordinates = self.coordinates(&raw.coordinates);
        let velocities = self.velocities(Velocities {
            coordinates: &raw.coordinates,
            velocities: &raw.velocities,
            quasi_velocities: &raw.quasi_velocities,
        });
        if coordinates.len().max(velocities.len()) > crate::limits::MAX_DIMENSION {
            // Dense n × n matrices (M, its checks) would take minutes and gigabytes: stop here.
            let what = if coordinates.len() > crate::limits::MAX_DIMENSION {
                format!("{} coordinates", coordinates.len())
            } else {
                format!("{} quasi-velocities", velocities.len())
            };
            self.error(
                format!(
                    "the model is too large for the generator: {what}, beyond the budget of {}",
                    crate::limits::MAX_DIMENSION
                ),
                raw.coordinates.span(),
                Some(crate::budget::BUDGET_HINT),
            );
            return None;
        }
        let n = velocities.len();
        self.definitions(&raw.definitions);
        let (rates, p_form) = match &raw.quasi_velocities {
            Some(_) if raw.velocities.is_some() => (self.rates(raw.coordinates.get_ref(), n), None),
            Some(qv) => match self.quasi_velocity_rates(qv, coordinates.len()) {
                Some((rates, p)) => (rates, Some(p)),
                None => (Vec::new(), None),
            },
            None => (self.rates(raw.coordinates.get_ref(), n), None),
        };

        // Without rates (an error in [quasi_velocities], reported) the energy form is not derived.
        let rates_known = rates.len() == coordinates.len();
        let p_matrix = p_form.as_ref().map(|p| p.p.as_slice());
        let (mass, force, (mass_span, force_span), w_solve) =
            self.dynamics(&raw.dynamics, &rates, n, rates_known, p_matrix);

        let (constraints, constraint_spans) = self.constraints(&raw.constraints);
        let (mut modes, mut default_mode) =
            self.modes(&raw.modes, model.default_mode.as_ref(), &constraints);
        let default_auto = model.default_mode.as_ref().is_some_and(|d| d.get_ref() == "auto")
            && !modes.iter().any(|m| m.name == "auto");
        let mut mode_spans = if raw.modes.0.is_empty() {
            vec![model.name.span()]
        } else {
            raw.modes.0.iter().map(|(k, _)| k.span()).collect()
        };
        let mut contacts = self.contacts(&raw.contacts, &constraints);
        let mut reactions = self.reactions(&raw.reactions, &constraints, &contacts);
        let events = self.events(&raw.events);
        let mut invariants = self.invariants(&raw.invariants);
        // The scene selects modes before the closure, so that only reachable modes are generated.
        let scene = raw.scene.as_ref().map(|s| s.get_ref());
        let mut pruned = self.scene_modes(
            scene,
            SceneModes {
                modes: &mut modes,
                mode_spans: &mut mode_spans,
                default_mode: &mut default_mode,
                contacts: &mut contacts,
                reactions: &mut reactions,
            },
        );
        if let Err(count) = close_modes(&mut modes, &constraints, &contacts, &reactions) {
            let span = raw.contacts.first().map_or(model.name.span(), |c| c.span());
            self.error(
                format!(
                    "the releases and closures of the declared modes reach more than {} modes ({count} so far)",
                    crate::limits::MAX_MODES
                ),
                span,
                Some("each mode is generated code: split the model, or group contacts that open and close together"),
            );
        }

        let initial = self.initial(raw.initial.as_ref(), &coordinates, &velocities);
        let mut outputs = self.outputs(&raw.outputs, &coordinates, &velocities);
        pruned.outputs = self.scene_outputs(scene, &mut outputs);
        pruned.invariants = self.scene_invariants(scene, &mut invariants);

        if !self.diags.is_empty() {
            return None;
        }
        let spans = Spans {
            name: model.name.span(),
            mass: mass_span,
            force: force_span,
            initial: raw.initial.as_ref().map_or(raw.coordinates.span(), |i| i.span()),
            initial_q: coordinates
                .iter()
                .map(|c| {
                    raw.initial
                        .as_ref()
                        .and_then(|i| i.get_ref().q.0.iter().find(|(k, _)| k.get_ref() == c))
                        .map(|(_, v)| v.span())
                })
                .collect(),
            modes: mode_spans,
            constraints: constraint_spans,
            // Every reaction was read (an error in one stops the model above), so these are in
            // `reactions` order; a scene without reactions has none of either.
            reactions: if reactions.is_empty() {
                Vec::new()
            } else {
                raw.reactions
                    .iter()
                    .map(|r| {
                        r.get_ref().direction.as_ref().map_or(r.get_ref().at.span(), |d| d.span())
                    })
                    .collect()
            },
        };
        let mut def = ModelDef {
            name,
            doc: model.doc,
            path: path.to_string(),
            graph: std::mem::take(&mut self.graph),
            params,
            coordinates,
            velocities,
            rates,
            mass: mass?,
            force: force?,
            constraints,
            modes,
            default_mode,
            default_auto,
            contacts,
            reactions,
            events,
            invariants,
            initial_q: initial.q,
            fixed: initial.fixed,
            initial_u: initial.u,
            outputs,
            spans,
            pruned,
            energy: w_solve,
            p_form,
        };
        // A scene integrates only the coordinates that what it keeps depends on.
        if scene.is_some() {
            prune_coordinates(&mut def);
        }
        Some(def)
    }
}
