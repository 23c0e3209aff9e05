//! Helpers shared by the tests of this binary.
#![allow(dead_code)]

/// A small deterministic PRNG (xorshift64*), so that tests need no `rand` and never flake.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Uniform in `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// Every compiled model: the command line's (`mechgen_models::models()`) and those only the tests
/// need (`mechgen_test_models::models()`).
pub fn every_model() -> impl Iterator<Item = &'static mechgen_runtime::CompiledModel> {
    mechgen_models::models().iter().chain(mechgen_test_models::models())
}

// The compiled models through the registry, behind `dyn DynModel`. Why: each concrete model type
// handed to the runtime's generic functions (`simulate`, `evaluate_forces`, …) instantiates the
// whole run machinery (the integrators, the monitor, the contacts) again in this test binary,
// which made it the longest compile of the test build; `mechgen-models` has already compiled it
// once per model behind `dyn DynModel`. A run through `dyn DynModel` is the concrete run, bit for
// bit (`dyn_model.rs` proves it), so the numbers the tests check do not change.

use mechgen_runtime::contact::ForceOptions;
use mechgen_runtime::init::{InitError, InitReport};
use mechgen_runtime::reaction::{ReactionError, ReactionOptions};
use mechgen_runtime::{
    Control, DynModel, ForcesReport, InitOptions, InitialOverrides, ModelInfo, ReactionReport,
    RunSummary, SimError, SimOptions,
};

/// The compiled model called `name` (from either registry), with its file's parameter values.
pub fn model(name: &str) -> Box<dyn DynModel> {
    let entry = every_model()
        .find(|m| m.info.name == name)
        .unwrap_or_else(|| panic!("{name}: no such compiled model"));
    (entry.new)()
}

/// [`model`] with the parameters `values` (by name) set.
pub fn model_with(name: &str, values: &[(&str, f64)]) -> Box<dyn DynModel> {
    let mut m = model(name);
    for &(p, v) in values {
        set_param(&mut *m, p, v);
    }
    m
}

/// The index of parameter `name` in `info.parameters`.
pub fn param_index(info: &ModelInfo, name: &str) -> usize {
    info.parameters
        .iter()
        .position(|p| p.name == name)
        .unwrap_or_else(|| panic!("{}: no parameter {name}", info.name))
}

/// The value of parameter `name`.
pub fn param(model: &dyn DynModel, name: &str) -> f64 {
    model.param(param_index(model.info(), name))
}

/// Sets parameter `name` (as `--set` does: `set_param` by index).
pub fn set_param(model: &mut dyn DynModel, name: &str, value: f64) {
    let i = param_index(model.info(), name);
    model.set_param(i, value)
}

/// The index of output `name` in `info().outputs`.
pub fn output(model: &dyn DynModel, name: &str) -> usize {
    let info = model.info();
    info.outputs
        .iter()
        .position(|o| *o == name)
        .unwrap_or_else(|| panic!("{}: no output {name}", info.name))
}

/// [`mechgen_runtime::simulate`] through `dyn DynModel`: the observer sees `(t, mode, q, u)` with
/// the states as slices, and the summary has its states as vectors (`initial_q` for `init.q`).
pub fn simulate(
    model: &dyn DynModel,
    options: &SimOptions,
    mut observer: impl FnMut(f64, usize, &[f64], &[f64]) -> Control,
) -> Result<RunSummary, SimError> {
    model.simulate(options, InitialOverrides::default(), &mut observer)
}

/// [`mechgen_runtime::evaluate_forces`] (default options) through `dyn DynModel`.
pub fn evaluate_forces(
    model: &dyn DynModel,
    mode: usize,
    t: f64,
    q: &[f64],
    u: &[f64],
) -> Result<ForcesReport, SimError> {
    model.evaluate_forces(mode, t, q, u, &ReactionOptions::default(), &ForceOptions::default())
}

/// [`mechgen_runtime::evaluate_reaction`] (default options) through `dyn DynModel`.
pub fn evaluate_reaction(
    model: &dyn DynModel,
    mode: usize,
    t: f64,
    q: &[f64],
    u: &[f64],
) -> Result<ReactionReport, ReactionError> {
    model.evaluate_reaction(mode, t, q, u, &ReactionOptions::default())
}

/// [`mechgen_runtime::init::consistent_initial_values`] through `dyn DynModel`: `(q, u, report)`.
pub fn consistent_initial_values(
    model: &dyn DynModel,
    mode: usize,
    t: f64,
    options: &InitOptions,
) -> Result<(Vec<f64>, Vec<f64>, InitReport), InitError> {
    model.consistent_initial_values(mode, t, options, InitialOverrides::default())
}

/// A zero vector for each of `(q, u)` of `model`.
pub fn zero_state(model: &dyn DynModel) -> (Vec<f64>, Vec<f64>) {
    let d = model.dims();
    (vec![0.0; d.q.0], vec![0.0; d.u.0])
}
