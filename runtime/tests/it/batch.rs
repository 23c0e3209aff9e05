//! A batch of runs (`mechgen_runtime::batch`): results in case order whatever the threads, each
//! equal to the run alone, parameters reset between the cases of a worker, prescribed initial
//! values held (or refused), a failing case a result.

use crate::common::pendulum::{Pendulum, CONSTRAINED};
use mechgen_runtime::batch::{run_batch, BatchOptions, Case, CaseOutcome, StartMode};
use mechgen_runtime::init::InitError;
use mechgen_runtime::{simulate_with, Concrete, Control, DynModel, Model, SimError, SimOptions};

fn options(jobs: usize) -> BatchOptions {
    let sim = SimOptions { mode: CONSTRAINED, t_end: 2.0, ..SimOptions::default() };
    BatchOptions { sim, start: StartMode::Given, jobs }
}

/// Cases that vary `g` and `m` (parameters 1 and 0), some leaving both at the model's values.
fn cases() -> Vec<Case> {
    (0..24)
        .map(|i| {
            let mut c = Case::default();
            if i % 3 != 0 {
                c.params.push((1, 9.0 + i as f64 * 0.1));
            }
            if i % 2 == 0 {
                c.params.push((0, 0.5 + i as f64 * 0.05));
            }
            c
        })
        .collect()
}

/// `(t, q, u)` at the end of a case, or its error.
type End = Result<(f64, Vec<f64>, Vec<f64>), String>;

fn end(outcome: CaseOutcome) -> End {
    match outcome {
        CaseOutcome::Ran { summary, .. } => Ok((summary.t, summary.q.clone(), summary.u.clone())),
        CaseOutcome::Failed(e) => Err(e.to_string()),
        CaseOutcome::Panicked(m) => Err(format!("panic: {m}")),
    }
}

#[test]
fn results_come_in_case_order_and_equal_the_runs_alone() {
    let model = Pendulum::horizontal(1.0, 9.81, 1.0);
    let batch = Concrete(model.clone());
    let cases = cases();
    let one =
        run_batch(&batch, &cases, &options(1), |_, run| (run.index, end(run.outcome))).unwrap();
    let three =
        run_batch(&batch, &cases, &options(3), |_, run| (run.index, end(run.outcome))).unwrap();
    assert_eq!(one, three, "the number of threads changed the results");
    for (i, (index, result)) in one.iter().enumerate() {
        assert_eq!(*index, i);
        // The same case alone, on a fresh model: bit for bit the same end.
        let mut alone = model.clone();
        for &(k, v) in &cases[i].params {
            alone.set_param(k, v);
        }
        let s = simulate_with(&alone, &options(1).sim, cases[i].overrides(), |_, _, _, _| {
            Control::Continue
        })
        .unwrap();
        let expected = (s.t, s.q.as_slice().to_vec(), s.u.as_slice().to_vec());
        assert_eq!(result.as_ref().unwrap(), &expected, "case {i}");
    }
    // A case that sets nothing runs with the model's parameters, although its worker ran cases
    // that set them before (one worker: in order). Case 3 sets nothing; case 4 sets both, then
    // case 5 sets g only, so its m is the model's 1; case 6 sets m only.
    let params = run_batch(&batch, &cases, &options(1), |m, _| (m.param(1), m.param(0))).unwrap();
    assert_eq!(params[3], (9.81, 1.0));
    assert_eq!(params[4], (9.0 + 4.0 * 0.1, 0.5 + 4.0 * 0.05));
    assert_eq!(params[5], (9.0 + 5.0 * 0.1, 1.0));
    assert_eq!(params[6], (9.81, 0.5 + 6.0 * 0.05));
}

#[test]
fn prescribed_initial_values_are_held_or_refused() {
    // The rod of length 1 from x = 0.8: y = -0.6 from the guess below the pivot; released with
    // the tangential velocity (0.6, 0.8)·s, which the constraint allows, it keeps its energy.
    let model = Pendulum { y0: -0.5, ..Pendulum::horizontal(1.0, 9.81, 1.0) };
    let held =
        Case { q: vec![(0, 0.8)], u: vec![(0, 0.6 * 1.5), (1, 0.8 * 1.5)], ..Case::default() };
    // A radial velocity: the projection would remove it.
    let radial = Case { q: vec![(0, 0.8)], u: vec![(0, 0.8)], ..Case::default() };
    // The worker's copy of the model, behind the vtable: its parameters m (0) and g (1).
    let energy = |m: &dyn DynModel, q: &[f64], u: &[f64]| {
        0.5 * m.param(0) * (u[0] * u[0] + u[1] * u[1]) + m.param(0) * m.param(1) * q[1]
    };
    let batch = Concrete(model);
    let results = run_batch(&batch, &[held, radial], &options(2), |m, run| match run.outcome {
        CaseOutcome::Ran { summary, .. } => {
            let (q0, u0) = (&summary.initial_q, &summary.initial_u);
            Ok((q0[0], q0[1], u0[0], u0[1], energy(m, q0, u0), energy(m, &summary.q, &summary.u)))
        }
        CaseOutcome::Failed(e) => Err(e),
        CaseOutcome::Panicked(m) => panic!("{m}"),
    })
    .unwrap();
    let (x, y, vx, vy, e0, e1) = *results[0].as_ref().unwrap();
    assert_eq!(x, 0.8, "a prescribed coordinate is held");
    assert!((y + 0.6).abs() < 1e-10, "y = {y}");
    assert!((vx - 0.9).abs() < 1e-9 && (vy - 1.2).abs() < 1e-9, "({vx}, {vy})");
    assert!((e0 - (0.5 * 2.25 - 9.81 * 0.6)).abs() < 1e-9, "{e0}");
    assert!((e1 - e0).abs() < 1e-6 * e0.abs(), "energy {e0} -> {e1}");
    match &results[1] {
        Err(SimError::Init(InitError::VelocityNotKept { index: 0, asked, got })) => {
            assert_eq!(*asked, 0.8);
            assert!(got.abs() < 0.5, "the projection removes most of it: {got}");
        }
        other => panic!("a radial velocity must be refused, got {other:?}"),
    }
}
