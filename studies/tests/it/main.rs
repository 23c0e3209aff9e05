//! The integration tests of mechgen-studies, one binary with a module per subject: the
//! hand-written sphere against the generated one, and the accuracy study of the reaction
//! formulas. Run one with a filter: `cargo test -p mechgen-studies --test it hand_written`.

mod common;

mod hand_written;
mod reaction_conditioning;
