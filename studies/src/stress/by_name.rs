//! A model's parameters and outputs by name, as the cases of the suite address them (the models
//! differ in their parameter and output lists, the names are what the cases know). A file of its
//! own so that the cases need not import from the suite's driver (`stress/mod.rs`).

use mechgen_runtime::nalgebra::DefaultAllocator;
use mechgen_runtime::{Model, ModelAllocator};

/// Sets the parameter called `name`.
pub(crate) fn set_param<M: Model>(model: &mut M, name: &str, value: f64)
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let i = model
        .info()
        .parameters
        .iter()
        .position(|p| p.name == name)
        .unwrap_or_else(|| panic!("model {} has no parameter {name}", model.info().name));
    model.set_param(i, value);
}

/// The value of the parameter called `name`.
pub(crate) fn param<M: Model>(model: &M, name: &str) -> f64
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let i = model
        .info()
        .parameters
        .iter()
        .position(|p| p.name == name)
        .unwrap_or_else(|| panic!("model {} has no parameter {name}", model.info().name));
    model.param(i)
}

/// The index of the output called `name`.
pub(crate) fn output_index<M: Model>(model: &M, name: &str) -> usize
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    model
        .info()
        .outputs
        .iter()
        .position(|o| *o == name)
        .unwrap_or_else(|| panic!("model {} has no output {name}", model.info().name))
}
