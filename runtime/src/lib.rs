//! Runtime of mechgen: what generated (or interpreted) models plug into.
//!
//! A model implements [`Model`] (generated code, or an interpreter); [`simulate()`] moves it from
//! consistent initial values to the end of the run, through the modes its contacts select, and
//! returns a [`Summary`]. The root of the crate exports that user API; the stages of a run are
//! public modules for the advanced pieces ([`reaction::ReactionSolver`],
//! [`integrate::Dopri5`], [`linalg::PivotedCholesky`], …).
//!
//! # Layout
//!
//! The modules are the stages of a run, bottom to top. A module imports only from the ones
//! below it, and within a folder the files import each other by file, never through the
//! folder's `mod.rs` (which declares, documents and re-exports them), so that no files form a
//! circle (docs/design/layout.md).
//!
//! 1. The base: [`defaults`] (every default setting of a run), [`linalg`] (the factorizations
//!    the reaction needs), the static description of a model ([`model::info`]: [`ModelInfo`],
//!    its modes and their row blocks; [`model::dims`]) and the buffer access of generated
//!    bodies (private, through `__private`).
//! 2. [`reaction`]: the reaction of ideal constraints, `A'λ = A'(A M⁻¹A')⁺(b − A M⁻¹F)`: its
//!    options, figures and errors, the rank decision, the residuals, the dense, block and band
//!    solves ([`reaction::ReactionSolver`]), and the run-time step of the kernel formed at build
//!    time. It reads the description of a model, not the trait.
//! 3. [`model`]: the [`Model`] trait (it names the kernel's context and the reaction's
//!    figures), and the reaction solve on a model ([`reaction::ReactionSolver::for_model`],
//!    [`model::ReactionInputs`]).
//! 4. What a motion is made of, each on a model or on `ẋ = f(t, x)` alone: [`integrate`]
//!    (RK4, Dormand–Prince 5(4) and 8(5,3), Radau IIA, behind one
//!    [`integrate::Integrator`] interface, with dense output), [`events`] (the first
//!    zero crossing of event functions on dense output), [`init`] (consistent initial values),
//!    [`projection`] and [`stabilization`] (drift control: projection onto the constraint
//!    manifold, Baumgarte), [`invariants`] (the declared invariants along a motion).
//! 5. [`motion`]: the base of a run: the state `x = (q, u)`, the right-hand side of one mode,
//!    and the failures with the state where they happened ([`SimError`], [`StateReport`]).
//! 6. [`contact`]: the physical reactions of the contacts and their conditions, the contact
//!    forces a run checks, the impact law, what a release and a closure lead to.
//! 7. [`mode_selection`]: the starting mode the initial state selects ([`select_mode`]).
//! 8. [`mod@simulate`]: the orchestrator: the loop over segments, one per mode visited, the
//!    integration of a segment and the checks after every accepted step.
//! 9. [`dynamic`]: models as values ([`DynModel`]): the object-safe face of any model, whose
//!    every call runs on the concrete model, for programs that choose their model at run time
//!    (a registry of compiled models, [`CompiledModel`]).
//! 10. [`batch`]: many runs of one model over cases, in parallel.
#![forbid(unsafe_code)]

pub mod batch;
mod buffer_access;
pub mod contact;
pub mod defaults;
pub mod dynamic;
pub mod events;
pub mod init;
pub mod integrate;
pub mod invariants;
pub mod linalg;
pub mod mode_selection;
pub mod model;
pub mod motion;
pub mod projection;
pub mod reaction;
pub mod simulate;
pub mod stabilization;

/// The linear algebra crate the runtime's vectors and matrices are from (`OVector`, `Const`,
/// `Dyn`, …), so that models and callers use the same version.
pub use nalgebra;

// The model: the trait and its static description.
pub use model::{
    ConstraintInfo, ConstraintKind, ContactInfo, Dims, EventInfo, InvariantInfo, ModeInfo, Model,
    ModelAllocator, ModelInfo, ParamInfo, ReactionInfo, ReactionKind, RowBlock,
};

// A run: its settings, its results and its failures.
pub use integrate::{Control, Method};
pub use motion::{SimError, StateReport};
pub use simulate::{
    simulate, simulate_reporting, simulate_with, EarlyStop, Event, EventKind, RunFailure,
    RunFigures, SimOptions, StopReason, Summary,
};
pub use stabilization::Stabilization;

// Its start: consistent initial values and the starting mode.
pub use init::{InitOptions, InitialOverrides};
pub use mode_selection::{select_mode, select_mode_with, ModeSelection};

// Reports at one state, and along a run.
pub use contact::{
    evaluate_forces, evaluate_forces_with, ConditionValue, ForcesReport, GapValue, ReactionValue,
};
pub use invariants::{InvariantProblem, InvariantReport};
pub use simulate::{evaluate_reaction, evaluate_reaction_with, ReactionReport};

// Models as values, for a program that chooses its model at run time.
pub use dynamic::{CompiledModel, Concrete, DynModel, Erased, RunSummary};

/// What generated code calls besides the user API: the run-time step of the reaction kernel it
/// forms, the access to its buffers and the inverse of a small matrix. No part of the user API
/// (hidden, and free to change with the generator), after serde's `__private`.
#[doc(hidden)]
pub mod __private {
    pub use crate::buffer_access::{entries, entries_mut, identity_slots, Entries};
    pub use crate::linalg::inverse::inverse;
    pub use crate::reaction::kernel::{
        finish_kernel_blocks, solve_kernel, solve_kernel_block, solve_kernel_block_expecting,
        solve_kernel_expecting, KernelBlocks, KernelContext,
    };
}
