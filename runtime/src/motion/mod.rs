//! The base of a run, below the contacts and the simulation: the state `x = (q, u)` (`state`),
//! the right-hand side `ẋ = f(t, x)` of one mode with `u̇` from the reaction formula and the
//! check that redundant constraints stay consistent (`rhs`), and the failures of a run with the
//! state where they happened (`error`: [`SimError`], [`StateReport`]).
//!
//! The right-hand side is here, not in [`crate::simulate`](mod@crate::simulate), because the
//! contacts need it too: a release integrates two short steps of the mode it leads to
//! (`crate::contact`).

mod error;
mod rhs;
mod state;

pub use error::{SimError, StateReport};
pub(crate) use rhs::ConsistencyCheck;
pub use rhs::{ModeRhs, CONSISTENCY_DRIFT_FACTOR};
pub use state::{join_state, split_state};
