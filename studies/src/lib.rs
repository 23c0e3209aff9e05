//! mechgen-studies: the studies that the `mechgen` command runs besides its CLI proper, and what
//! they are made of.
//!
//! - [`paper`]: `mechgen paper`, the seed paper's example (Figures 1–4 and its key numbers);
//! - [`stress`]: `mechgen stress`, the stiff and extreme cases suite and its report;
//! - [`work_precision`]: `mechgen work-precision`, error against cost of the integrators;
//! - [`bench`]: `mechgen bench`, generated code against the interpreter and the hand-written
//!   [`reference`] model (the sphere on two skew lines in S2, also measured by `benches/rhs.rs`);
//! - [`report`]: the figures ([`report::plot`]) and the accuracy study of the reaction formulas
//!   ([`report::conditioning`], in double-double: [`report::double_double`]).
//!
//! They reach the compiled models (`mechgen-models`) and model files as values, `dyn
//! DynModel`, through mechgen-driver, which also has the error with its exit code and the rule for
//! every file written; the command line (`mechgen-cli`) parses their options and prints what they
//! return.
#![forbid(unsafe_code)]

pub mod bench;
pub mod paper;
pub mod reference;
pub mod release_map;
pub mod report;
pub mod rocking;
pub mod stress;
pub mod work_precision;
