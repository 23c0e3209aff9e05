//! The run-time step of the reaction kernel: generated code that knows `M` is
//! diagonal or constant forms `G = A M⁻¹ A'` and `c = b − A M⁻¹ F` symbolically (structural zeros
//! of `A` never multiplied, `M⁻¹` never factorized per call) and hands them here, with the mode's
//! row count `R` fixed, for the only step that needs a run-time decision: the rank of `G`.
//!
//! The decision and the numbers are those of [`ReactionSolver`](crate::reaction::ReactionSolver):
//! the same [`ReactionOptions`], the same factorization pivot for pivot ([`FixedCholesky`]), the
//! same basic solution and consistency residual. `λ` comes back to the generated code, which forms
//! `u̇ = M⁻¹F + M⁻¹A'λ` and `A'λ` from the nonzeros of `M⁻¹A'` and `A` it already has.
//!
//! - `context`: [`KernelContext`], what persists between calls;
//! - `solve`: [`solve_kernel`] and [`solve_kernel_expecting`], a mode's rows solved together;
//! - `blocks`: [`solve_kernel_block`] and its kin, a mode solved block by block.
//!
//! Generated code reaches these through `crate::__private`; they are no part of the user API.

mod blocks;
mod context;
mod solve;

pub use blocks::{
    finish_kernel_blocks, solve_kernel_block, solve_kernel_block_expecting, KernelBlocks,
};
pub use context::KernelContext;
pub use solve::{solve_kernel, solve_kernel_expecting};
