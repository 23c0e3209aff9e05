//! The contacts: the physical reactions of the declared contacts, their unilateral conditions, and
//! what happens when a contact releases or closes (docs/design/variable-structure.md).
//!
//! - `forces`: the physical reactions `H x = A'λ`, minimum norm ([`ForceSolver`]), which
//!   conditions can be checked, and [`contact_active`];
//! - `contact_forces`: the same as a run uses and checks them ([`ContactForces`]): the covered
//!   part of `A'λ`, the fit of each contact's declared reactions;
//! - `report`: the reactions, conditions and gaps at one state ([`evaluate_forces`],
//!   [`ForcesReport`]);
//! - `impact`: the velocity jump of an ideal impact, formula (2.5) at impulse level
//!   ([`ImpactSolver`]);
//! - `release`: whether a release may continue in the mode without the contact, and if not in
//!   which mode;
//! - `closure`: which contacts take part in an impact when a gap closes, the jump and the mode
//!   after ([`Impact`]);
//! - `settings`: the few settings of a run that release and closure read.
//!
//! The contacts sit above the base of a run ([`crate::motion`]: its state, right-hand side and
//! errors) and below the simulation, which calls them at its events.

pub(crate) mod closure;
mod contact_forces;
mod forces;
mod impact;
pub(crate) mod release;
mod report;
mod settings;

pub use closure::{Impact, IMPULSE_TOL_REL, MAX_IMPACT_CONTACTS};
pub use contact_forces::ContactForces;
pub(crate) use contact_forces::ReactionRecord;
pub(crate) use forces::at_least;
pub use forces::{
    contact_active, ForceError, ForceOptions, ForceSolver, ForceStats, CHECKABLE_TOL_REL,
};
pub use impact::ImpactSolver;
pub use release::GAP_ACCEL_TOL;
pub use report::{
    evaluate_forces, evaluate_forces_with, ConditionValue, ForcesReport, GapValue, ReactionValue,
};
pub(crate) use settings::ContactSettings;
