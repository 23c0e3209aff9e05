//! Models as values: the object-safe face of any [`Model`](crate::Model), for programs that choose
//! their model at run time (the command line, a sweep, the studies, a registry of compiled
//! models).
//!
//! Why: [`Model`](crate::Model) has associated dimension types, so generic code over it is
//! compiled again for every model *and* every caller (a command × an integrator × a backend),
//! which is what made the command line slow to build. [`DynModel`] is implemented for every
//! model by one blanket impl: each of its calls is dispatched once, through the vtable, and then
//! runs on the concrete model, monomorphised — a simulation through `dyn DynModel` runs the same
//! code as [`simulate`](crate::simulate()) on the concrete type, and the vtable of a model is
//! compiled once, in the crate that makes the `Box<dyn DynModel>` (for the compiled models of a
//! build script, the crate that includes them).
//!
//! - [`Concrete`] (and [`boxed`]): a concrete model as a `DynModel`;
//!
//! - [`DynModel`]: runs, reports at a state, benchmarks, and the model functions by slices;
//! - [`RunSummary`]: a run's [`Summary`](crate::Summary) with its states as plain vectors;
//! - [`CompiledModel`]: one entry of a registry of compiled models (`models()` of the generated
//!   `mechgen_models.rs`): its description, the model file it was built from, its constructor;
//! - [`Erased`]: a `Box<dyn DynModel>` as a [`Model`](crate::Model) with `Dyn` sizes, for generic
//!   code that needs the trait itself (checks of the model functions against a second
//!   formulation); a simulation goes through [`DynModel::simulate`] instead;
//! - [`Work`], [`Benchmark`]: what `mechgen bench` times, with the timed loop monomorphised.

mod benchmark;
mod dyn_model;
mod erased;
mod registry;

pub use benchmark::{Benchmark, Work};
pub use dyn_model::{boxed, Concrete, DynModel, RunSummary, StateObserver};
pub use erased::Erased;
pub use registry::CompiledModel;
