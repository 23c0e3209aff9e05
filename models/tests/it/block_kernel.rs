//! A reaction kernel solved block by block: `side_by_side_pendulums` (a double pendulum, a
//! simple pendulum and a pendulum held by two copies of its rod, independent, rods declared
//! interleaved) has one mode of five rows in three blocks, one of them of rank 1. The kernel
//! keeps a rank decision per block, and each pendulum moves as it does alone: the double
//! pendulum as `double_pendulum_cartesian` (the same parameters), the other two with their exact
//! periods.

use crate::common::{consistent_initial_values, model, param, simulate};
use crate::large_models::{crossings, period};
use mechgen_models::side_by_side_pendulums;
use mechgen_runtime::__private::KernelContext;
use mechgen_runtime::reaction::ReactionOptions;
use mechgen_runtime::{Control, InitOptions, SimOptions};

#[test]
fn the_kernel_keeps_a_decision_per_block() {
    let info = &side_by_side_pendulums::INFO;
    let mode = &info.modes[0];
    assert!(mode.kernel && info.mass_diagonal);
    let rows: Vec<&[usize]> = mode.blocks.iter().map(|b| b.rows).collect();
    assert_eq!(rows, [&[0usize, 3][..], &[1, 4], &[2]], "redundant, double, simple");

    let model = model("side_by_side_pendulums");
    let (q, u, _) = consistent_initial_values(&*model, 0, 0.0, &InitOptions::default()).unwrap();
    let n = model.dims().u.0;
    let (mut udot, mut reaction) = (vec![0.0; n], vec![0.0; n]);
    let mut ctx = KernelContext::new(ReactionOptions::default());
    for _ in 0..2 {
        let stats = model
            .kernel_accel(0, 0.0, &q, &u, &mut ctx, &mut udot, &mut reaction)
            .expect("a kernel")
            .expect("solved");
        assert_eq!((stats.rows, stats.rank, stats.pivoted), (5, 4, true));
    }
    // The redundant pair keeps one row (rank 1), the double pendulum both, in their own order;
    // the simple pendulum is a division, with nothing to remember.
    assert_eq!(ctx.block_memory[0].decision().map(|(_, r)| r), Some(1));
    assert_eq!(ctx.block_memory[1].decision(), Some((vec![0, 1], 2)));
    assert_eq!(ctx.block_memory[2].decision(), None);
    assert_eq!(ctx.memory.decision(), None, "the mode is not decided as a whole");
    // λ of all five rows is kept for the run; the redundant pair's left-out row has λ = 0.
    let lambda = ctx.lambda().expect("the last λ").to_vec();
    assert_eq!(lambda.len(), 5);
    assert!(lambda[0] == 0.0 || lambda[3] == 0.0, "{lambda:?}");
}

#[test]
fn each_pendulum_moves_as_it_does_alone() {
    let options = |t_end| SimOptions {
        t_end,
        rtol: 1e-11,
        atol: 1e-12,
        sample: Some(1e-3),
        ..Default::default()
    };
    let t_end = 2.5;
    let model = model("side_by_side_pendulums");
    // (t, x1, y1, x2, y2) of the double pendulum, (t, x, vx) of the simple and the redundant one.
    let mut double = Vec::new();
    let (mut simple, mut redundant) = (Vec::new(), Vec::new());
    let summary = simulate(&*model, &options(t_end), |t, _, q, u| {
        double.push([t, q[0], q[1], q[2], q[3]]);
        simple.push((t, q[4], u[4]));
        redundant.push((t, q[6], u[6]));
        Control::Continue
    })
    .unwrap();
    assert!(!summary.stopped && (summary.t - t_end).abs() < 1e-12);
    assert!(
        summary.max_constraint_residual.position < 1e-8,
        "{:?}",
        summary.max_constraint_residual
    );

    let alone = crate::common::model("double_pendulum_cartesian");
    let mut reference = Vec::new();
    simulate(&*alone, &options(t_end), |t, _, q, _| {
        reference.push([t, q[0], q[1], q[2], q[3]]);
        Control::Continue
    })
    .unwrap();
    assert_eq!(double.len(), reference.len());
    let mut largest = 0.0f64;
    for (a, b) in double.iter().zip(&reference) {
        assert_eq!(a[0], b[0]);
        for k in 1..5 {
            largest = largest.max((a[k] - b[k]).abs());
        }
    }
    assert!(largest < 1e-9, "the double pendulum departs from itself alone by {largest:e}");

    let p = |name: &str| param(&*model, name);
    let g = p("g");
    for (what, samples, l, theta0) in
        [("simple", &simple, p("ls"), p("ths_0")), ("redundant", &redundant, p("lr"), p("thr_0"))]
    {
        let c = crossings(samples);
        assert!(c.len() >= 2, "{what}: two crossings of x = 0: {c:?}");
        let (measured, exact) = (2.0 * (c[1] - c[0]), period(l, g, theta0));
        let rel = (measured - exact).abs() / exact;
        assert!(rel < 1e-8, "{what}: period {measured} against {exact} (relative {rel:e})");
    }
    println!("side_by_side_pendulums: the double pendulum within {largest:.1e} of itself alone");
}
