//! Model files: the raw TOML form ([`raw`]) and the checked, symbolic form ([`lower`]).
//!
//! [`lower`] drives the checking; the other modules read one part of the file each.

pub mod lower;
pub mod raw;

mod constraints;
mod contacts;
mod declarations;
mod dynamics;
pub mod energy;
mod events;
mod expressions;
mod initial;
mod invariants;
mod outputs;
mod prune;
pub mod quasi_velocities;
mod release;
pub mod scene;
mod scope;

pub use lower::{load_model, load_scene, ModelDef};
