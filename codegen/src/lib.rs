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
//! `models()` lists them all as values (`mechgen_runtime::CompiledModel`), to choose one by name at
//! run time.
#![forbid(unsafe_code)]

mod blocks;
mod budget;
mod check;
mod derive;
mod diag;
mod emit;
mod expr;
pub mod family;
mod generated;
mod interp;
mod kernel;
pub mod limits;
mod model;
mod model_info;
pub mod report;
pub mod source_file;
mod stages;
mod tape;
mod timings;

use std::fmt;
use std::path::{Path, PathBuf};

use quote::{format_ident, quote};

pub use diag::{Diagnostic, FileErrors};
pub use emit::PIECE_OPS;
pub use generated::Generated;
pub use interp::GraphModel;
pub use model::scene_model_file;
pub use model::ModelDef;
pub use report::CheckReport;
pub use stages::{load, Checked, Derived, Verified};
pub use tape::TapeModel;
pub use timings::Timings;

/// One model file's text through the stages up to its checks at the initial state: [`load`],
/// [`Checked::derive`], [`Derived::verify`]. `path` is used in messages.
pub fn load_verified(path: &str, source: &str) -> Result<Verified, FileErrors> {
    load(path, source)?.derive()?.verify()
}

/// One model file's text through every stage, emission included ([`Verified::emit`]).
pub fn generate(path: &str, source: &str) -> Result<Generated, FileErrors> {
    Ok(load_verified(path, source)?.emit())
}

/// What `mechgen check` reports about one model file's text ([`Verified::report`]).
pub fn check_model(path: &str, source: &str) -> Result<CheckReport, FileErrors> {
    Ok(load_verified(path, source)?.report())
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
    /// Operations per piece of a large body (`None`: [`PIECE_OPS`]).
    piece_ops: Option<usize>,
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

    /// Emits function bodies of more than `2 · ops` operations in pieces of about `ops`, each a
    /// method of its own (default [`PIECE_OPS`]): `rustc`'s time grows faster than a
    /// function's size. The pieces compute the same values in the same order; a small `ops`
    /// is for tests of the pieces themselves.
    pub fn piece_ops(&mut self, ops: usize) -> &mut Config {
        self.piece_ops = Some(ops);
        self
    }

    /// Also compiles the model text `source` (one made by a program, such as
    /// [`family::n_link_cart`]), after the folder's files and in the order given. [`compile`]
    /// writes it to `<out dir>/<file_stem>.toml` (only if it changed), the file the registry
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

    /// Compiles every `*.toml` in `dir` (sorted by file name) but `Cargo.toml`, so that a crate
    /// can keep its model files beside its manifest, then the texts given by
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
            .filter(|p| p.file_name().is_some_and(|n| n != "Cargo.toml"))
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
            let piece_ops = self.piece_ops.unwrap_or(PIECE_OPS);
            match load_verified(&path.display().to_string(), source)
                .map(|v| v.emit_with_pieces(piece_ops))
            {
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

/// The 64-bit FNV-1a hash of `bytes`: how the registry (`CompiledModel::file_hash`) records the text a model was built from.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// `mechgen_models.rs`: includes every model module and `models()`, the registry of them.
/// `entries` are `(model name, absolute path of its file, FNV-1a hash of its text)`.
fn registry(entries: &[(&str, String, u64)]) -> String {
    let names: Vec<&str> = entries.iter().map(|e| e.0).collect();
    let paths = entries.iter().map(|e| e.1.as_str());
    let hashes = entries.iter().map(|e| e.2);
    let files = names.iter().map(|n| format!("/{n}.rs"));
    let idents: Vec<_> = names.iter().map(|n| format_ident!("{}", n)).collect();
    let tokens = quote! {
        #(include!(concat!(env!("OUT_DIR"), #files));)*

        /// Every compiled model, in file-name order: its description, the model file it was
        /// built from (absolute path, FNV-1a hash of its text then) and its constructor behind
        /// `dyn mechgen_runtime::DynModel`, so that a program can choose one by name at run time
        /// (`mechgen_runtime::CompiledModel::find`). A function, not a static: a program that
        /// never calls it does not compile its models' `DynModel` code; never inlined, so that
        /// a library crate of models compiles that code once, for every crate that uses it (a
        /// function this small would otherwise be compiled again in each caller's crate, and its
        /// models' runs with it).
        #[allow(dead_code)]
        #[inline(never)]
        pub fn models() -> &'static [::mechgen_runtime::CompiledModel] {
            const MODELS: &[::mechgen_runtime::CompiledModel] = &[#(
                ::mechgen_runtime::CompiledModel {
                    info: &#idents::INFO,
                    file: #paths,
                    file_hash: #hashes,
                    new: || ::mechgen_runtime::dynamic::boxed(#idents::Model::default()),
                }
            ),*];
            MODELS
        }
    };
    let file: syn::File = syn::parse2(tokens).expect("registry is valid Rust syntax");
    format!("// @generated by mechgen-codegen. Do not edit.\n\n{}", prettyplease::unparse(&file))
}
