//! Runtime of mechgen: what generated (or interpreted) models plug into.
//!
//! - [`model`]: the [`Model`] trait the generated code implements;
//! - [`reaction`]: the reaction of ideal constraints, formulas (2.5)/(2.6) of the seed paper;
//! - [`integrate`]: Dormand–Prince 5(4) with dense output;
//! - [`init`]: consistent initial values;
//! - [`simulate`]: the motion in one mode, with drift and summary figures.
#![forbid(unsafe_code)]

pub mod init;
pub mod integrate;
pub mod linalg;
pub mod model;
pub mod reaction;
pub mod simulate;

pub use model::{
    ConstraintInfo, ConstraintKind, ContactInfo, Dims, EventInfo, Model, ModelAllocator, ModelInfo, ModelVisitor, ModeInfo, ParamInfo, ReactionInfo,
    ReactionKind,
};
pub use nalgebra;
pub use integrate::{Control, Dopri5, Dopri5Options, IntegrateError, IntegrationStats, Outcome, Step};
pub use linalg::{LinalgError, PivotedCholesky};
pub use reaction::{ReactionError, ReactionMethod, ReactionOptions, ReactionSolver, ReactionStats};
pub use init::{consistent_initial_values, InitError, InitOptions, InitialValues};
pub use simulate::{
    evaluate_reaction, evaluate_reaction_with, join_state, simulate, split_state, ConstraintResidual, ModeRhs, ReactionReport, SimError,
    SimOptions, StateReport, Summary,
};
