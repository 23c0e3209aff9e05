//! What persists between the calls of a kernel solve ([`KernelContext`]): the options, the
//! remembered rank decisions of the mode and of its blocks, and `λ` of the last solve.

use crate::reaction::options::ReactionOptions;
use crate::reaction::rank::{PivotMemory, REMEMBERED_ROWS};
use crate::reaction::{error::ReactionError, stats::ReactionStats};

/// What persists between calls of a kernel solve: the options and the previous rank decision
/// ([`PivotMemory`], which [`ReactionMethod::Auto`](crate::reaction::ReactionMethod::Auto) tries
/// first).
#[derive(Clone, Copy, Debug)]
pub struct KernelContext {
    pub options: ReactionOptions,
    pub memory: PivotMemory,
    /// Per block of a mode solved block by block
    /// ([`solve_kernel_block`](super::solve_kernel_block)), its last rank decision. A mode with a
    /// kernel has at most [`REMEMBERED_ROWS`] rows, so as many blocks.
    pub block_memory: [PivotMemory; REMEMBERED_ROWS],
    /// Solves in which a pivot below `rank_tol_rel` was kept (see `ReactionSolver::near_singular`).
    pub near_singular: usize,
    /// `λ` of the last successful solve, its first `lambda_rows` entries (`None`: no solve yet,
    /// the last one failed, or it had more than [`REMEMBERED_ROWS`] rows). The run reads it at an
    /// accepted state to split `A'λ` between the contacts without solving again.
    lambda: [f64; REMEMBERED_ROWS],
    lambda_rows: Option<usize>,
}

impl KernelContext {
    pub fn new(options: ReactionOptions) -> Self {
        Self {
            options,
            memory: PivotMemory::new(),
            block_memory: [PivotMemory::new(); REMEMBERED_ROWS],
            near_singular: 0,
            lambda: [0.0; REMEMBERED_ROWS],
            lambda_rows: None,
        }
    }

    /// `λ` of the last successful solve (see the field).
    pub fn lambda(&self) -> Option<&[f64]> {
        self.lambda_rows.map(|r| &self.lambda[..r])
    }

    /// Records `λ` of all `R` rows of a solve, or (`None`) a failed one, as the last one.
    pub(crate) fn remember_lambda(&mut self, lambda: Option<&[f64]>) {
        self.lambda_rows = None;
        if let Some(lambda) = lambda.filter(|l| l.len() <= REMEMBERED_ROWS) {
            self.lambda[..lambda.len()].copy_from_slice(lambda);
            self.lambda_rows = Some(lambda.len());
        }
    }

    /// Records the outcome of a solve as the last one.
    pub(crate) fn remember<const R: usize>(
        &mut self,
        out: Result<([f64; R], ReactionStats), ReactionError>,
    ) -> Result<([f64; R], ReactionStats), ReactionError> {
        self.remember_lambda(out.as_ref().ok().map(|(lambda, _)| &lambda[..]));
        out
    }
}
