//! The generator's front door: a model file goes through typed stages, each owning what it
//! computed, so that no caller repeats a step or skips one.
//!
//! ```text
//! load(path, text) ──► Checked ──derive()──► Derived ──verify()──► Verified ──emit()──► Generated
//!   parse, check         the model      A, b, φ, H, the      initial-state      └─interpret()──► TapeModel
//!   the declarations     as declared    per-mode rows        checks, ranks        └─report()──► CheckReport
//! ```
//!
//! Every stage runs on the generator's own thread ([`crate::limits::GENERATOR_STACK_BYTES`] of
//! stack) and adds its wall time to [`Timings`]; every error is the file's located
//! diagnostics ([`FileErrors`]).

use std::time::Instant;

use crate::budget::on_generator_stack;
use crate::check::{self, RankDecision, ReactionFit};
use crate::derive::{self, Derivatives, ModeRows};
use crate::diag::{Diagnostic, FileErrors};
use crate::emit;
use crate::generated::Generated;
use crate::interp::GraphModel;
use crate::limits::MAX_EMITTED_ENTRIES;
use crate::model::{self, ModelDef};
use crate::report::{self, CheckReport};
use crate::tape::TapeModel;
use crate::timings::Timings;

/// The file a model came from: its name in messages and its text (diagnostics quote it).
#[derive(Clone, Debug)]
struct File {
    path: String,
    source: String,
}

impl File {
    fn errors(&self, diagnostics: Vec<Diagnostic>) -> FileErrors {
        FileErrors { path: self.path.clone(), source: self.source.clone(), diagnostics }
    }
}

/// A model (or scene) file parsed and checked: the model as declared, in the expression graph.
pub struct Checked {
    file: File,
    model: ModelDef,
    timings: Timings,
}

/// Parses and checks one model file's text (a model file, or a scene file naming one); `path`
/// is used in messages and to find a scene's model file.
pub fn load(path: &str, source: &str) -> Result<Checked, FileErrors> {
    on_generator_stack(|| {
        let start = Instant::now();
        let model = if model::raw::is_scene_file(source) {
            model::load_scene(path, source)?
        } else {
            model::load_model(path, source)?
        };
        let timings = Timings { parse: start.elapsed().as_secs_f64(), ..Timings::default() };
        Ok(Checked {
            file: File { path: path.to_string(), source: source.to_string() },
            model,
            timings,
        })
    })
}

impl Checked {
    /// The model's name (`[model] name`, or the scene's).
    pub fn name(&self) -> &str {
        &self.model.name
    }

    /// The checked model, as the generator's stages see it.
    pub fn model(&self) -> &ModelDef {
        &self.model
    }

    pub fn timings(&self) -> Timings {
        self.timings
    }

    /// Differentiates the model (`A`, `b`, `φ`, `∂φ/∂q`, `H`, the reaction kernels) and
    /// collects each mode's rows; refuses a model beyond the generator's budget.
    pub fn derive(self) -> Result<Derived, FileErrors> {
        on_generator_stack(move || {
            let Checked { file, mut model, mut timings } = self;
            let start = Instant::now();
            let derivatives = derive::derive(&mut model);
            check_budget(&model, &derivatives).map_err(|d| file.errors(vec![d]))?;
            let rows = derivatives.mode_rows(&model);
            timings.derive = start.elapsed().as_secs_f64();
            Ok(Derived { file, model, derivatives, rows, timings })
        })
    }
}

/// A model with its derivatives and, per mode, its rows of `A u̇ = b`, `φ`, `H` and conditions.
pub struct Derived {
    file: File,
    model: ModelDef,
    derivatives: Derivatives,
    rows: Vec<ModeRows>,
    timings: Timings,
}

impl Derived {
    pub fn name(&self) -> &str {
        &self.model.name
    }

    pub fn model(&self) -> &ModelDef {
        &self.model
    }

    pub fn timings(&self) -> Timings {
        self.timings
    }

    /// The model evaluated by walking its graph (slow; for checking what is emitted). It has not
    /// been checked at its initial state: [`Derived::verify`] does that.
    pub fn graph_model(&self) -> GraphModel<'_> {
        GraphModel::new(&self.model, &self.rows)
    }

    /// Checks the model at its initial state with the runtime's algorithms (consistent initial
    /// values, the mass matrix, the rank of every mode, declared reactions and invariants), and
    /// decides each mode's rank there.
    pub fn verify(self) -> Result<Verified, FileErrors> {
        on_generator_stack(move || {
            let mut derived = self;
            let start = Instant::now();
            let check::InitialChecks { diagnostics, decisions, reactions } =
                check::initial_state(&derived.model, &derived.derivatives, &derived.rows);
            if !diagnostics.is_empty() {
                return Err(derived.file.errors(diagnostics));
            }
            derived.timings.check = start.elapsed().as_secs_f64();
            Ok(Verified { derived, decisions, reaction_fits: reactions })
        })
    }
}

/// A model that passed its checks at the initial state, with each mode's rank there: ready to
/// be emitted or interpreted.
pub struct Verified {
    derived: Derived,
    /// Per mode, its rank decision at the initial state (`None`: a mode reached by releases or closures, or one the initial state does not satisfy).
    decisions: Vec<Option<RankDecision>>,
    /// Per mode with declared reactions: how well they produce the constraint force there.
    reaction_fits: Vec<ReactionFit>,
}

impl Verified {
    pub fn name(&self) -> &str {
        self.derived.name()
    }

    pub fn model(&self) -> &ModelDef {
        &self.derived.model
    }

    pub fn timings(&self) -> Timings {
        self.derived.timings
    }

    /// Emits the Rust module of the model (`pub mod <name> { ... }`).
    pub fn emit(&self) -> Generated {
        self.emit_with_pieces(emit::PIECE_OPS)
    }

    /// [`emit`](Self::emit), with bodies of more than `2 · piece_ops` operations emitted in
    /// pieces of about `piece_ops` ([`Config::piece_ops`](crate::Config::piece_ops)).
    pub fn emit_with_pieces(&self, piece_ops: usize) -> Generated {
        on_generator_stack(|| {
            let start = Instant::now();
            let d = &self.derived;
            let emitted = emit::emit_model(&d.model, &d.rows, &self.decisions, piece_ops.max(1));
            let mut timings = d.timings;
            timings.emit = start.elapsed().as_secs_f64();
            Generated {
                name: d.model.name.clone(),
                source: emitted.source,
                graph_nodes: d.model.graph.len(),
                ops: emitted.ops,
                hoisted: emitted.hoisted,
                timings,
            }
        })
    }

    /// The interpreted backend: every quantity compiled into tapes, run with `Dyn` sizes.
    pub fn interpret(&self) -> TapeModel {
        on_generator_stack(|| TapeModel::new(&self.derived.model, &self.derived.rows))
    }

    /// The model evaluated by walking its graph ([`Derived::graph_model`]).
    pub fn graph_model(&self) -> GraphModel<'_> {
        self.derived.graph_model()
    }

    /// What `mechgen check` reports: sizes, ranks, sparsity, operation counts (it emits the
    /// model to count them) and the time of every stage.
    pub fn report(&self) -> CheckReport {
        let generated = self.emit();
        let d = &self.derived;
        report::report(
            &d.model,
            &d.derivatives,
            &d.rows,
            &self.decisions,
            &self.reaction_fits,
            &generated,
        )
    }
}

/// After deriving: the graph within its budget, and the generated code within
/// [`MAX_EMITTED_ENTRIES`].
fn check_budget(model: &ModelDef, derivatives: &Derivatives) -> Result<(), Diagnostic> {
    if let Some(over) = model.graph.over_budget() {
        return Err(crate::budget::budget_diagnostic(over, "differentiating it"));
    }
    let entries = derivatives.emitted_entries(model);
    if entries > MAX_EMITTED_ENTRIES {
        let largest = model
            .modes
            .iter()
            .map(|m| {
                m.constraints.iter().map(|&c| derivatives.constraints[c].b.len()).sum::<usize>()
            })
            .max()
            .unwrap_or(0);
        return Err(Diagnostic::new(format!("the model is too large for the generator: its generated code would compute {entries} matrix entries, beyond the budget of {MAX_EMITTED_ENTRIES}"), 0..0)
            .with_hint(format!("the largest mode has {largest} constraint rows; every row of A, b and ∂φ/∂q is computed over the coordinates and velocities it depends on: leave out redundant constraints, or write rows that involve fewer of them")));
    }
    Ok(())
}
