//! The integration tests of mechgen-models: the compiled models (generated code) through the
//! runtime, against closed forms, hand derivations, the interpreter and the expression graph; one
//! binary (one link) with a module per subject. Run one subject with a filter:
//! `cargo test -p mechgen-models --test it sphere`. `tests/no_alloc.rs` is a binary of its own:
//! its allocation counter is process-wide, so no other test may run beside it.

mod common;

mod ball_on_sphere;
mod batch;
mod block_kernel;
mod derivatives;
mod dyn_model;
mod emitted_vs_graph;
mod energy_form;
mod hostile_text;
mod impacts;
mod interpreted_vs_generated;
mod invariants;
mod large_models;
mod macro_model;
mod nlink;
mod parallelogram_redundant;
mod pendulum_and_knife_edge;
mod pieces;
mod reaction_kernel;
mod rheonomic;
mod rolling_disk;
mod runtime_inverse;
mod scene_pruning;
mod sliding_pendulum;
mod sphere;
mod stabilization;
mod stress_models;
mod variable_structure;
