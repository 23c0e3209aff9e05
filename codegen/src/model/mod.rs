//! Model files: the raw TOML form ([`raw`]), lowered ([`load_model`], [`load_scene`]) into the
//! checked, symbolic form ([`ir`]).
//!
//! `lower` drives the checking over the state in `lowerer`; the other modules read one part of
//! the file each.

pub mod energy;
pub mod ir;
pub mod raw;

mod constraints;
mod contacts;
mod declarations;
mod dynamics;
mod events;
mod expressions;
mod initial;
mod invariants;
mod lower;
mod lowerer;
mod outputs;
mod prune;
mod quasi_velocities;
mod release;
mod scene;
mod scope;

pub use ir::ModelDef;
pub use lower::{load_model, load_scene, scene_model_file};
