//! The generator's budget ([`crate::limits`]) at work: the error a model beyond it gets, and the
//! thread with the stack that the generator's recursion along chains of operations needs.

use crate::diag::Diagnostic;
use crate::expr::OverBudget;
use crate::limits;

/// The hint of every error about a model beyond the budget.
pub(crate) const BUDGET_HINT: &str = "the generator's budget keeps it within a few GB and seconds (docs/model-format.md#limits); simplify the model or split it";

/// The error of a graph that went beyond its budget while `doing`.
pub(crate) fn budget_diagnostic(over: OverBudget, doing: &str) -> Diagnostic {
    Diagnostic::new(
        format!(
            "the model is too large for the generator: {doing} takes its expression graph to {}",
            over.describe()
        ),
        0..0,
    )
    .with_hint(BUDGET_HINT)
}

/// Runs `f` on a thread of its own with [`limits::GENERATOR_STACK_BYTES`] of stack (a panic in `f`
/// is resumed here, so callers see it as their own).
pub(crate) fn on_generator_stack<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|s| {
        let thread = std::thread::Builder::new()
            .name("mechgen-generator".into())
            .stack_size(limits::GENERATOR_STACK_BYTES);
        match thread.spawn_scoped(s, f).expect("a thread for the generator").join() {
            Ok(v) => v,
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}
