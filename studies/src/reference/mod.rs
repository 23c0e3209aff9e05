//! Hand-written reference models: the fastest right-hand sides we can write by hand for the same
//! mathematics as a model file, the proxy for the limit that generated code is measured against
//! (`mechgen bench`, `studies/benches/rhs.rs`, BENCHMARKS.md).
//!
//! - [`sphere_s2`]: the seed's sphere on two skew lines (`models/sphere_skew_lines.toml`), mode S2.

pub mod sphere_s2;

pub use sphere_s2::{SphereS2, S2_DECISION};
