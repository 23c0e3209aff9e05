//! The model: what generated (or interpreted) code provides and the runtime reads.
//!
//! - [`info`](mod@info): the static description of a model ([`ModelInfo`], its modes with their
//!   row blocks, contacts, reactions, …), known at build time; below everything else;
//! - [`dims`](mod@dims): its sizes as values ([`Dims`]) and the storage bound of generic code
//!   ([`ModelAllocator`]);
//! - `interface`: the [`Model`] trait the generated code implements. The
//!   trait names the reaction kernel's context and the reaction's figures, so it sits above the
//!   reaction solve ([`crate::reaction`]), which itself reads only the description;
//! - `reaction_inputs`: the reaction solve on a model, above the trait:
//!   [`ReactionSolver::for_model`](crate::reaction::ReactionSolver::for_model) and
//!   [`ReactionInputs`] (`M`, `F`, `A`, `b` of one mode in the forms the solve reads).

pub mod dims;
pub mod info;
mod interface;
mod reaction_inputs;

pub use dims::{Dims, ModelAllocator};
pub use info::{
    ConstraintInfo, ConstraintKind, ContactInfo, EventInfo, InvariantInfo, ModeInfo, ModelInfo,
    ParamInfo, ReactionInfo, ReactionKind, RowBlock,
};
pub use interface::Model;
pub use reaction_inputs::ReactionInputs;
