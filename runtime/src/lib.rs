//! Runtime of mechgen: what generated (or interpreted) models plug into.
//!
//! - [`model`]: the [`Model`] trait the generated code implements;
//! - [`reaction`]: the reaction of ideal constraints, formulas (2.5)/(2.6) of the seed paper;
//! - [`integrate`]: Dormand–Prince 5(4) with dense output;
//! - [`init`]: consistent initial values;
//! - [`simulate`]: the motion in one mode, with drift and summary figures.
#![forbid(unsafe_code)]

pub mod model;

pub use model::{ConstraintInfo, ConstraintKind, Dims, Model, ModelAllocator, ModelInfo, ModelVisitor, ModeInfo, ParamInfo};
pub use nalgebra;
