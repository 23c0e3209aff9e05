//! mechgen-codegen: model files to specialized Rust at build time.
//!
//! Use it from `build.rs` like `prost-build`:
//!
//! ```no_run
//! // build.rs: `fn main() { ... }` around this
//! if let Err(e) = mechgen_codegen::compile_models("models") {
//!     eprintln!("{e}");
//!     std::process::exit(1);
//! }
//! ```
//! and in the crate (which depends on `mechgen-runtime`):
//! ```ignore
//! include!(concat!(env!("OUT_DIR"), "/mechgen_models.rs"));
//! ```
//! Every `*.toml` in the folder becomes a module named after its `[model] name`, with a
//! `Params` struct, a `Model` type implementing `mechgen_runtime::Model`, and a static `INFO`;
//! `MODELS` lists them all and `visit_model` hands one, by name, to generic code.
#![forbid(unsafe_code)]

pub mod check;
pub mod derive;
pub mod diag;
pub mod emit;
pub mod expr;
pub mod family;
pub mod interp;
pub mod model;
pub mod reduced;
pub mod source_file;
pub mod tape;

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

use quote::{format_ident, quote};

pub use diag::{Diagnostic, FileErrors};

/// Stack of the thread the generator runs on ([`on_generator_stack`]): differentiation,
/// substitution and emission recurse along chains of operations, up to
/// [`expr::graph::MAX_DEPTH`] deep, with frames of a few hundred bytes.
pub const GENERATOR_STACK_BYTES: usize = 256 << 20;

/// The most matrix entries (of `A`, `b`, `φ`, `∂φ/∂q`, `H`, and of each mode's reduced system
/// `G`, `c`, `M⁻¹F`, `M⁻¹A'`) the generated code of one model may compute. A mode of `m` rows
/// has an `m × m` `G`: 2,000 redundant constraints are 4 million entries, and emitting them
/// would take minutes and gigabytes.
pub const MAX_EMITTED_ENTRIES: usize = 250_000;

/// The most coordinates, and the most quasi-velocities, of one model: `M` and the checks at
/// the initial state are dense `n × n` (3,000 coordinates took 9.6 s and 0.8 GB in
/// `mechgen check`, growing as `n³` and `n²`).
pub const MAX_DIMENSION: usize = 1_000;

const BUDGET_HINT: &str = "the generator's budget keeps it within a few GB and seconds (README, \"Bad input\"); simplify the model or split it";

/// The error of a graph that went beyond its budget while `doing`.
fn budget_diagnostic(over: expr::OverBudget, doing: &str) -> Diagnostic {
    Diagnostic::new(
        format!(
            "the model is too large for the generator: {doing} takes its expression graph to {}",
            over.describe()
        ),
        0..0,
    )
    .with_hint(BUDGET_HINT)
}

/// Runs `f` on a thread of its own with [`GENERATOR_STACK_BYTES`] of stack (a panic in `f`
/// is resumed here, so callers see it as their own).
fn on_generator_stack<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|s| {
        let thread = std::thread::Builder::new()
            .name("mechgen-generator".into())
            .stack_size(GENERATOR_STACK_BYTES);
        match thread.spawn_scoped(s, f).expect("a thread for the generator").join() {
            Ok(v) => v,
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}

/// After deriving: the graph within its budget, and the generated code within
/// [`MAX_EMITTED_ENTRIES`].
fn check_budget(
    model: &model::ModelDef,
    derived: &derive::Derived,
    path: &str,
    source: &str,
) -> Result<(), FileErrors> {
    let errors = |d: Diagnostic| FileErrors {
        path: path.to_string(),
        source: source.to_string(),
        diagnostics: vec![d],
    };
    if let Some(over) = model.graph.over_budget() {
        return Err(errors(budget_diagnostic(over, "differentiating it")));
    }
    let entries = derived.emitted_entries(model);
    if entries > MAX_EMITTED_ENTRIES {
        let largest = model
            .modes
            .iter()
            .map(|m| m.constraints.iter().map(|&c| derived.constraints[c].b.len()).sum::<usize>())
            .max()
            .unwrap_or(0);
        return Err(errors(
            Diagnostic::new(format!("the model is too large for the generator: its generated code would compute {entries} matrix entries, beyond the budget of {MAX_EMITTED_ENTRIES}"), 0..0)
                .with_hint(format!("the largest mode has {largest} constraint rows and so a {largest}×{largest} G = A M⁻¹A'; leave out redundant constraints")),
        ));
    }
    Ok(())
}

/// The generated source of one model, with figures about it.
pub struct Generated {
    pub name: String,
    pub source: String,
    /// Nodes in the expression graph (after sharing).
    pub graph_nodes: usize,
    /// Arithmetic operations per call over all emitted functions, after sharing.
    pub ops: usize,
    /// Parameter-only subexpressions hoisted out of the per-call functions.
    pub hoisted: usize,
    pub derive_seconds: f64,
}

/// Loads, derives and checks a model (or scene) file at its initial state: everything before
/// emission, as `build.rs` does it and as running a model file needs it.
pub fn load_checked(
    path: &str,
    source: &str,
) -> Result<(model::ModelDef, derive::Derived), FileErrors> {
    on_generator_stack(|| load_and_decide(path, source).map(|(model, derived, _)| (model, derived)))
}

/// [`load_checked`], with the rank decision of each mode at the initial state.
fn load_and_decide(
    path: &str,
    source: &str,
) -> Result<(model::ModelDef, derive::Derived, Vec<Option<check::RankDecision>>), FileErrors> {
    let mut model = load_here(path, source)?;
    let derived = derive::derive(&mut model);
    check_budget(&model, &derived, path, source)?;
    let checks = check::initial_state(&model, &derived);
    if !checks.diagnostics.is_empty() {
        return Err(FileErrors {
            path: path.to_string(),
            source: source.to_string(),
            diagnostics: checks.diagnostics,
        });
    }
    Ok((model, derived, checks.decisions))
}

/// Parses, checks, derives and emits one model file's text. `path` is used in messages.
pub fn generate(path: &str, source: &str) -> Result<Generated, FileErrors> {
    on_generator_stack(|| generate_here(path, source))
}

fn generate_here(path: &str, source: &str) -> Result<Generated, FileErrors> {
    let start = Instant::now();
    let (model, derived, decisions) = load_and_decide(path, source)?;
    let emitted = emit::emit_model(&model, &derived, &decisions);
    Ok(Generated {
        name: model.name.clone(),
        source: emitted.source,
        graph_nodes: model.graph.len(),
        ops: emitted.ops,
        hoisted: emitted.hoisted,
        derive_seconds: start.elapsed().as_secs_f64(),
    })
}

/// A model file, or a scene file (a model file it names, with a `[scene]` and a new name).
pub fn load(path: &str, source: &str) -> Result<model::ModelDef, FileErrors> {
    on_generator_stack(|| load_here(path, source))
}

fn load_here(path: &str, source: &str) -> Result<model::ModelDef, FileErrors> {
    if model::raw::is_scene_file(source) {
        model::load_scene(path, source)
    } else {
        model::load_model(path, source)
    }
}

/// What `mechgen check` reports about a model file.
pub struct CheckReport {
    pub name: String,
    pub nq: usize,
    pub n: usize,
    pub params: usize,
    pub modes: Vec<check::ModeCheck>,
    /// Structural non-zeros of `M` (of `n²`).
    pub m_nonzeros: usize,
    pub reactions: usize,
    pub contacts: usize,
    /// Per mode with declared reactions: how well they produce the constraint force at the
    /// initial state ([`check::reaction_fits`]).
    pub reaction_fits: Vec<check::ReactionFit>,
    pub graph_nodes: usize,
    /// The longest chain of operations in the graph.
    pub graph_depth: u32,
    /// Operands of all nodes of the graph.
    pub graph_operands: usize,
    /// Operations of every emitted quantity evaluated as trees (no sharing at all).
    pub ops_tree: u128,
    /// ... with every distinct subexpression once (the graph's sharing).
    pub ops_shared: usize,
    /// ... as emitted: per function after CSE, parameter-only parts hoisted.
    pub ops_emitted: usize,
    pub hoisted: usize,
    pub generated_lines: usize,
    /// What the model's `[scene]` left out.
    pub pruned: model::scene::Pruned,
    /// Structural zeros of `M` and of every mode's `A` and `H`: known at build time, never computed.
    pub structural_zeros: usize,
    /// How the reaction kernel applies `M⁻¹` (diagonal or constant `M`); `None`: no kernel, `M`
    /// is factorized at every call by the runtime.
    pub mass_form: Option<reduced::MassForm>,
    /// Energy form: how `W' y = ∂T*/∂u` was solved; `None`: explicit `mass` and `force`.
    pub energy: Option<model::energy::WSolve>,
    /// `[quasi_velocities]`: the structure of `P` (`W = P⁻¹` solved symbolically); `None`:
    /// rates given in `[coordinates]`.
    pub p_form: Option<expr::linsolve::Structure>,
    /// Sizes of the matrices inverted numerically at every call (coupled blocks of `P` or `W'`
    /// larger than Cramer's rule takes).
    pub run_time_inverses: Vec<usize>,
    pub parse_seconds: f64,
    pub derive_seconds: f64,
    pub check_seconds: f64,
    pub emit_seconds: f64,
}

/// Parses, derives, checks at the initial state and emits `source`, and reports on it.
pub fn check_model(path: &str, source: &str) -> Result<CheckReport, FileErrors> {
    on_generator_stack(|| check_model_here(path, source))
}

fn check_model_here(path: &str, source: &str) -> Result<CheckReport, FileErrors> {
    let t0 = Instant::now();
    let mut model = load_here(path, source)?;
    let t1 = Instant::now();
    let derived = derive::derive(&mut model);
    check_budget(&model, &derived, path, source)?;
    let t2 = Instant::now();
    let check::InitialChecks { diagnostics, decisions, reactions: reaction_fits } =
        check::initial_state(&model, &derived);
    if !diagnostics.is_empty() {
        return Err(FileErrors { path: path.to_string(), source: source.to_string(), diagnostics });
    }
    let t3 = Instant::now();
    let emitted = emit::emit_model(&model, &derived, &decisions);
    let t4 = Instant::now();
    let g = &model.graph;
    let rows = derived.mode_rows(&model);
    let mut roots: Vec<expr::NodeId> = model
        .rates
        .iter()
        .chain(model.mass.iter().flatten())
        .chain(&model.force)
        .copied()
        .collect();
    for r in &rows {
        roots.extend(
            r.a.iter()
                .flatten()
                .chain(&r.b)
                .chain(&r.phi)
                .chain(r.phi_q.iter().flatten())
                .chain(r.h.iter().flatten()),
        );
    }
    let modes = model
        .modes
        .iter()
        .zip(&rows)
        .zip(&decisions)
        .map(|((m, r), decision)| check::ModeCheck {
            name: m.name.clone(),
            rows: r.b.len(),
            rank: decision.as_ref().map_or(0, |d| d.rank),
            a_nonzeros: r.a.iter().flatten().filter(|&&x| !g.is_zero(x)).count(),
            implicit: m.implicit,
        })
        .collect();
    Ok(CheckReport {
        name: model.name.clone(),
        nq: model.coordinates.len(),
        n: model.velocities.len(),
        params: model.params.len(),
        modes,
        m_nonzeros: model.mass.iter().flatten().filter(|&&x| !g.is_zero(x)).count(),
        reactions: model.reactions.len(),
        contacts: model.contacts.len(),
        reaction_fits,
        graph_nodes: g.len(),
        graph_depth: g.max_depth(),
        graph_operands: g.operands(),
        ops_tree: check::ops_without_sharing(g, &roots),
        ops_shared: check::ops_with_sharing(g, &roots),
        ops_emitted: emitted.ops,
        hoisted: emitted.hoisted,
        generated_lines: emitted.source.lines().count(),
        pruned: model.pruned.clone(),
        mass_form: derived.mass_form,
        energy: model.energy,
        p_form: model.p_form.as_ref().map(|p| p.structure),
        run_time_inverses: g.inverses().iter().map(|b| b.matrix.len()).collect(),
        structural_zeros: model
            .mass
            .iter()
            .flatten()
            .chain(rows.iter().flat_map(|r| r.a.iter().flatten().chain(r.h.iter().flatten())))
            .filter(|&&x| g.is_zero(x))
            .count(),
        parse_seconds: (t1 - t0).as_secs_f64(),
        derive_seconds: (t2 - t1).as_secs_f64(),
        check_seconds: (t3 - t2).as_secs_f64(),
        emit_seconds: (t4 - t3).as_secs_f64(),
    })
}

/// Why a build failed.
#[derive(Debug)]
pub enum Error {
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// Errors in one or more model files, all of them.
    Models(Vec<FileErrors>),
    /// Two files declare the same model name.
    DuplicateName {
        name: String,
        first: PathBuf,
        second: PathBuf,
    },
    NoOutDir,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Io { path, error } => write!(f, "error: {}: {error}", path.display()),
            Error::Models(files) => {
                for (i, e) in files.iter().enumerate() {
                    if i > 0 {
                        writeln!(f)?;
                    }
                    write!(f, "{e}")?;
                }
                Ok(())
            }
            Error::DuplicateName { name, first, second } => {
                write!(f, "error: model name `{name}` is used by both {} and {}", first.display(), second.display())
            }
            Error::NoOutDir => write!(f, "error: OUT_DIR is not set (call compile_models from a build script, or use Config::out_dir)"),
        }
    }
}

impl std::error::Error for Error {}

/// Options of [`Config::compile`]; [`compile_models`] uses the defaults.
#[derive(Clone, Debug, Default)]
pub struct Config {
    out_dir: Option<PathBuf>,
    /// Model texts made by a program: `(file stem, text)`, compiled after the folder's files.
    sources: Vec<(String, String)>,
}

impl Config {
    pub fn new() -> Config {
        Config::default()
    }

    /// Where to write (default: `$OUT_DIR`).
    pub fn out_dir(&mut self, dir: impl Into<PathBuf>) -> &mut Config {
        self.out_dir = Some(dir.into());
        self
    }

    /// Also compiles the model text `source` (one made by a program, such as
    /// [`family::n_link_cart`]), after the folder's files and in the order given. [`compile`]
    /// writes it to `<out dir>/<file_stem>.toml` (only if it changed), the file `MODEL_FILES`
    /// then records; no `cargo:rerun-if-changed` is printed for it (the build script that made
    /// it decides when to run again).
    ///
    /// [`compile`]: Config::compile
    pub fn model_source(
        &mut self,
        file_stem: impl Into<String>,
        source: impl Into<String>,
    ) -> &mut Config {
        self.sources.push((file_stem.into(), source.into()));
        self
    }

    /// Compiles every `*.toml` in `dir` (sorted by file name), then the texts given by
    /// [`Config::model_source`], and writes one `<name>.rs` per model plus `mechgen_models.rs`,
    /// each only if its content changed. Prints `cargo:rerun-if-changed` for the folder and every
    /// file in it.
    pub fn compile(&self, dir: impl AsRef<Path>) -> Result<Vec<Generated>, Error> {
        let dir = dir.as_ref();
        let out = match &self.out_dir {
            Some(d) => d.clone(),
            None => PathBuf::from(std::env::var_os("OUT_DIR").ok_or(Error::NoOutDir)?),
        };
        println!("cargo:rerun-if-changed={}", dir.display());
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |error| Error::Io { path, error }
        };
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(io(dir))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        let mut inputs: Vec<(PathBuf, String)> = Vec::new();
        for path in files {
            println!("cargo:rerun-if-changed={}", path.display());
            // Bounded like every model file: a FIFO or a device among the models would hang
            // the build or exhaust its memory.
            let name = path.display().to_string();
            let source = source_file::read(&path, &name).map_err(|e| Error::Io {
                path: path.clone(),
                error: std::io::Error::new(std::io::ErrorKind::InvalidData, e.message(&name)),
            })?;
            inputs.push((path, source));
        }
        if !self.sources.is_empty() {
            std::fs::create_dir_all(&out).map_err(io(&out))?;
        }
        for (stem, source) in &self.sources {
            let path = out.join(format!("{stem}.toml"));
            write_if_changed(&path, source).map_err(io(&path))?;
            inputs.push((path, source.clone()));
        }
        let mut generated: Vec<(PathBuf, Generated)> = Vec::new();
        let mut hashes: Vec<u64> = Vec::new();
        let mut errors = Vec::new();
        for (path, source) in &inputs {
            match generate(&path.display().to_string(), source) {
                Ok(g) => {
                    if let Some((first, _)) = generated.iter().find(|(_, o)| o.name == g.name) {
                        return Err(Error::DuplicateName {
                            name: g.name,
                            first: first.clone(),
                            second: path.clone(),
                        });
                    }
                    generated.push((path.clone(), g));
                    hashes.push(fnv1a(source.as_bytes()));
                }
                Err(e) => errors.push(e),
            }
        }
        if !errors.is_empty() {
            return Err(Error::Models(errors));
        }
        std::fs::create_dir_all(&out).map_err(io(&out))?;
        for (_, g) in &generated {
            let path = out.join(format!("{}.rs", g.name));
            write_if_changed(&path, &g.source).map_err(io(&path))?;
        }
        let mut entries = Vec::new();
        for ((path, g), &hash) in generated.iter().zip(&hashes) {
            let absolute = std::path::absolute(path).map_err(io(path))?;
            entries.push((g.name.as_str(), absolute.display().to_string(), hash));
        }
        let registry = registry(&entries);
        let path = out.join("mechgen_models.rs");
        write_if_changed(&path, &registry).map_err(io(&path))?;
        Ok(generated.into_iter().map(|(_, g)| g).collect())
    }
}

/// Compiles the model files in `dir` into `$OUT_DIR` (see the crate documentation).
pub fn compile_models(dir: impl AsRef<Path>) -> Result<Vec<Generated>, Error> {
    Config::new().compile(dir)
}

/// Writes `content` to `path` unless it already holds exactly that, so that an unchanged model
/// does not make cargo rebuild what includes it. Writes to a temporary file and renames it, so
/// an interrupted build never leaves a truncated file.
pub fn write_if_changed(path: &Path, content: &str) -> std::io::Result<()> {
    if std::fs::read_to_string(path).is_ok_and(|old| old == content) {
        return Ok(());
    }
    let tmp = path.with_extension("rs.tmp");
    std::fs::write(&tmp, content)?;
    std::fs::rename(&tmp, path)
}

/// The 64-bit FNV-1a hash of `bytes`: how `MODEL_FILES` records the text a model was built from.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// `mechgen_models.rs`: includes every model module, `MODELS`, `MODEL_FILES` and `visit_model`.
/// `entries` are `(model name, absolute path of its file, FNV-1a hash of its text)`.
fn registry(entries: &[(&str, String, u64)]) -> String {
    let names: Vec<&str> = entries.iter().map(|e| e.0).collect();
    let paths = entries.iter().map(|e| e.1.as_str());
    let hashes = entries.iter().map(|e| e.2);
    let files = names.iter().map(|n| format!("/{n}.rs"));
    let idents: Vec<_> = names.iter().map(|n| format_ident!("{}", n)).collect();
    let tokens = quote! {
        #(include!(concat!(env!("OUT_DIR"), #files));)*

        /// Every compiled model, in file-name order.
        pub static MODELS: &[&::mechgen_runtime::ModelInfo] = &[#(&#idents::INFO),*];

        /// `(name, absolute path of the model file at build time, FNV-1a hash of its text)` of
        /// every compiled model, in the order of `MODELS`: lets a program find and re-read the file
        /// (e.g. to run it interpreted) and tell whether it changed since the build.
        pub static MODEL_FILES: &[(&str, &str, u64)] = &[#((#names, #paths, #hashes)),*];

        /// Hands the compiled model called `name`, with default parameters, to `visitor`.
        pub fn visit_model<V: ::mechgen_runtime::ModelVisitor>(name: &str, visitor: V) -> Option<V::Output> {
            match name {
                #(#names => Some(visitor.visit(#idents::Model::default())),)*
                _ => None,
            }
        }
    };
    let file: syn::File = syn::parse2(tokens).expect("registry is valid Rust syntax");
    format!("// @generated by mechgen-codegen. Do not edit.\n\n{}", prettyplease::unparse(&file))
}
