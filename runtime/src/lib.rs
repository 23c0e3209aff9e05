//! Runtime of mechgen: what generated (or interpreted) models plug into.
//!
//! - [`model`]: the [`Model`] trait the generated code implements;
//! - [`defaults`]: every default setting of a run (tolerances, step limits, step size control);
//! - [`reaction`]: the reaction of ideal constraints, formulas (2.5)/(2.6) of the seed paper;
//! - [`kernel`]: the run-time step of the reaction kernel (`G`, `c` formed at build time): the rank decision;
//! - [`impact`]: the velocity jump of an ideal impact, formula (2.5) at impulse level;
//! - [`forces`]: physical reactions `H x = A'λ` (minimum norm), their unilateral conditions;
//! - [`contact_forces`]: the same as a run uses and checks them: the covered part of `A'λ`, the
//!   fit of each contact's declared reactions, the conditions that can be checked;
//! - [`events`]: locating the first zero crossing of event functions on dense output;
//! - [`integrate`]: RK4, Dormand–Prince 5(4) and 8(5,3), Radau IIA (stiff), behind one
//!   [`Integrator`] interface, with dense output;
//! - [`stabilization`], [`projection`]: constraint drift control (Baumgarte, projection onto the
//!   constraint manifold in the `M` metric);
//! - [`init`]: consistent initial values;
//! - [`batch`]: many runs of one model over cases (parameters, initial values), in parallel;
//! - [`invariants`]: tracking the declared invariants (`[[invariants]]`) along a motion;
//! - [`mod@simulate`]: the motion, switching modes when unilateral constraints release, with drift,
//!   events and summary figures; its parts, private modules whose public items are re-exported:
//!   - `state`: the state vector `x = (q, u)` ([`split_state`], [`join_state`]) and the failures
//!     ([`SimError`], [`StateReport`]);
//!   - `rhs`: the right-hand side of one mode ([`ModeRhs`]) and the consistency check;
//!   - `event_functions`: the conditions, gaps and user events monitored along a segment;
//!   - `reaction_report`: the reaction at one state as plain matrices ([`ReactionReport`],
//!     [`evaluate_reaction`]).
#![forbid(unsafe_code)]

pub mod batch;
pub mod contact;
pub mod defaults;
pub mod events;
pub mod generated;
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

pub use contact::{
    contact_active, evaluate_forces, evaluate_forces_with, ConditionValue, ContactForces,
    ForceError, ForceOptions, ForceSolver, ForceStats, ForcesReport, GapValue, Impact,
    ImpactSolver, ReactionValue,
};
pub use events::{locate_first, Crossing, Direction, EventLocator, LocateError, LocateOptions};
pub use init::{
    consistent_initial_values, consistent_initial_values_with, InitError, InitOptions, InitReport,
    InitialOverrides, InitialValues,
};
pub use integrate::{
    on_step, Control, DenseOutput, Dop853, Dopri5, IntegrateError, IntegrationStats, Integrator,
    IntegratorOptions, Method, OnStep, Outcome, Radau5, Rk4, Step, StepObserver,
};
pub use invariants::{InvariantCheck, InvariantProblem, InvariantReport};
pub use linalg::{LinalgError, PivotedCholesky};
pub use mode_selection::{
    select_mode, select_mode_with, ModeRejection, ModeSelection, AUTO_POSITION_TOL,
};
pub use model::{
    ConstraintInfo, ConstraintKind, ContactInfo, Dims, EventInfo, InvariantInfo, ModeInfo, Model,
    ModelAllocator, ModelInfo, ModelVisitor, ParamInfo, ReactionInfo, ReactionInputs, ReactionKind,
    RowBlock,
};
pub use motion::{join_state, split_state, ModeRhs, SimError, StateReport};
pub use nalgebra;
pub use projection::{ManifoldProjection, ProjectionError, ProjectionOptions, ProjectionStats};
pub use reaction::{
    takes_band, takes_band_shape, BackwardError, MassInput, ReactionError, ReactionMethod,
    ReactionOptions, ReactionSolver, ReactionStats, RowsInput, BAND_MIN_ROWS,
};
pub use simulate::{
    evaluate_reaction, evaluate_reaction_with, simulate, simulate_with, ConstraintResidual,
    EarlyStop, Event, EventKind, ReactionReport, RunFigures, SimOptions, StopReason, Summary,
};
pub use stabilization::{Stabilization, AUTO_PROJECTION_TOL};

/// The reaction kernel's run-time step, at the path generated code names today.
#[doc(hidden)]
pub mod kernel {
    pub use crate::reaction::kernel::{
        finish_kernel_blocks, solve_kernel, solve_kernel_block, solve_kernel_block_expecting,
        solve_kernel_expecting, KernelBlocks, KernelContext,
    };
}
