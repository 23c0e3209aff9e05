//! A compiled model by name, and its parameters and outputs by name, as the cases of the suite
//! address them (the models differ in their parameter and output lists, the names are what the
//! cases know). A file of its own so that the cases need not import from the suite's driver
//! (`stress/mod.rs`).

use mechgen_driver::models::compiled_model;
use mechgen_driver::CliError;
use mechgen_runtime::DynModel;

/// The compiled model called `name`, as a value (its runs are compiled once, with the models).
pub(crate) fn model(name: &str) -> Result<Box<dyn DynModel>, CliError> {
    Ok((compiled_model(name)?.new)())
}

/// Sets the parameter called `name`.
pub(crate) fn set_param(model: &mut dyn DynModel, name: &str, value: f64) {
    let i = model
        .info()
        .parameters
        .iter()
        .position(|p| p.name == name)
        .unwrap_or_else(|| panic!("model {} has no parameter {name}", model.info().name));
    model.set_param(i, value);
}

/// The value of the parameter called `name`.
pub(crate) fn param(model: &dyn DynModel, name: &str) -> f64 {
    let i = model
        .info()
        .parameters
        .iter()
        .position(|p| p.name == name)
        .unwrap_or_else(|| panic!("model {} has no parameter {name}", model.info().name));
    model.param(i)
}

/// The index of the output called `name`.
pub(crate) fn output_index(model: &dyn DynModel, name: &str) -> usize {
    model
        .info()
        .outputs
        .iter()
        .position(|o| *o == name)
        .unwrap_or_else(|| panic!("model {} has no output {name}", model.info().name))
}
