//! The batch API on a compiled model: the example of docs/sweeps.md#from-rust, checked against
//! the runs alone.

use crate::common::{set_param, simulate};
use mechgen_models::sphere_skew_lines::{Model, Params, INFO};
use mechgen_runtime::batch::{run_batch, BatchOptions, Case, CaseOutcome, StartMode};
use mechgen_runtime::{Concrete, Control, SimOptions};

#[test]
fn first_release_times_over_the_spin() -> Result<(), Box<dyn std::error::Error>> {
    // The example of docs/sweeps.md, as it is written there: with the concrete model in
    // `Concrete`, which compiles its `DynModel` code again in this binary (the point is that the
    // documented example runs as written; the runs alone below go through the registry).
    let model = Model::new(Params::default());
    let omega0 = INFO.parameters.iter().position(|p| p.name == "omega0").unwrap();
    let cases: Vec<Case> = (0..100)
        .map(|i| Case { params: vec![(omega0, -2.0 + 0.01 * i as f64)], ..Case::default() })
        .collect();
    let sim = SimOptions { mode: INFO.default_mode, t_end: 10.0, ..SimOptions::default() };
    let options = BatchOptions { sim, start: StartMode::Given, jobs: 0 };
    // The first release time of each case, in case order (None: a failed run or no release).
    let first_release: Vec<Option<f64>> =
        run_batch(&Concrete(model), &cases, &options, |_model, run| match run.outcome {
            CaseOutcome::Ran { summary, .. } => summary.events.first().map(|e| e.t),
            _ => None,
        })?;

    // Every tenth case alone, with its spin set by `--set`'s path (`set_param` by name).
    for i in (0..100).step_by(10) {
        let mut alone = crate::common::model("sphere_skew_lines");
        set_param(&mut *alone, "omega0", -2.0 + 0.01 * i as f64);
        let s = simulate(&*alone, &sim, |_, _, _, _| Control::Continue)?;
        assert_eq!(first_release[i], s.events.first().map(|e| e.t), "case {i}");
    }
    assert!(first_release.iter().all(Option::is_some), "every spin releases before t = 10");
    Ok(())
}
