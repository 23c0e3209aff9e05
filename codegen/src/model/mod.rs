//! Model files: the raw TOML form ([`raw`]) and the checked, symbolic form ([`lower`]).

pub mod lower;
pub mod raw;

pub use lower::{load_model, ConstraintDef, ModelDef, ModeDef};
