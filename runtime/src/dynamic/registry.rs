//! [`CompiledModel`]: one entry of a registry of compiled models, as a build script's
//! `mechgen_models.rs` lists them (`models()`), so that a program can pick one by name at run time.

use super::dyn_model::DynModel;
use crate::model::ModelInfo;

/// A model compiled into the program: its description, the model file it was built from, and
/// its constructor.
#[derive(Clone, Copy)]
pub struct CompiledModel {
    pub info: &'static ModelInfo,
    /// The absolute path of the model file at build time (a program can read it again, to run
    /// it interpreted or to tell whether it changed since the build).
    pub file: &'static str,
    /// The FNV-1a hash of the file's text at build time.
    pub file_hash: u64,
    /// The model with the model file's parameter values, behind `dyn DynModel`.
    pub new: fn() -> Box<dyn DynModel>,
}

impl CompiledModel {
    /// The entry called `name` in `models`.
    pub fn find<'a>(models: &'a [CompiledModel], name: &str) -> Option<&'a CompiledModel> {
        models.iter().find(|m| m.info.name == name)
    }
}

impl std::fmt::Debug for CompiledModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CompiledModel")
            .field("name", &self.info.name)
            .field("file", &self.file)
            .field("file_hash", &self.file_hash)
            .finish()
    }
}
