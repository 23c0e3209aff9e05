//! What the last stage hands back ([`crate::Verified::emit`]): the generated source of one model
//! with figures about it, which [`crate::CheckReport`] is also computed from.

use crate::timings::Timings;

/// The generated source of one model, with figures about it.
pub struct Generated {
    pub name: String,
    pub source: String,
    /// Nodes in the expression graph (after sharing).
    pub graph_nodes: usize,
    /// Arithmetic operations per call over all emitted functions, after sharing.
    pub ops: usize,
    /// Parameter-only subexpressions hoisted out of the per-call functions.
    pub hoisted: usize,
    /// Every stage's time, emission included.
    pub timings: Timings,
}
