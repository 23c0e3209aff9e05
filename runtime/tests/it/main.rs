//! The integration tests of the runtime, one test binary: a module per subject (they were one
//! binary each), `common` the hand-written models and helpers they share, `methods` the checks
//! every integration method gets, as tables over the methods.

mod band_solve;
mod batch;
mod block_solve;
mod common;
mod dop853;
mod dopri5;
mod forces_events;
mod impact;
mod integrators;
mod invariants;
mod kernel_blocks;
mod methods;
mod pivoted_cholesky;
mod radau5;
mod reaction;
mod rk4;
mod self_checks;
mod simulate;
mod unilateral;
