//! The pendulum in Cartesian coordinates through the whole runtime: consistent initial values,
//! reaction formula, Dormand–Prince, drift tracking, sampling, errors.

use crate::common;

use common::pendulum::{Pendulum, CONSTRAINED, FREE, REDUNDANT};
use mechgen_runtime::init::{consistent_initial_values, InitError};
use mechgen_runtime::integrate::{on_step, Dopri5, Integrator, IntegratorOptions};
use mechgen_runtime::motion::ModeRhs;
use mechgen_runtime::nalgebra::{Vector2, Vector4, U4};
use mechgen_runtime::reaction::{ReactionError, ReactionMethod, ReactionOptions};
use mechgen_runtime::{
    evaluate_reaction, simulate, Control, InitOptions, Model, SimError, SimOptions,
};

const G: f64 = 9.81;

fn options(mode: usize, t_end: f64, tol: f64) -> SimOptions {
    SimOptions { mode, t_end, rtol: tol, atol: tol, ..SimOptions::default() }
}

/// Complete elliptic integral of the first kind, `K(k) = π / (2 AGM(1, √(1 − k²)))`.
fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - k * k).sqrt());
    for _ in 0..40 {
        let (an, bn) = (0.5 * (a + b), (a * b).sqrt());
        a = an;
        b = bn;
        if (a - b).abs() <= 1e-16 * a {
            break;
        }
    }
    std::f64::consts::PI / (2.0 * a)
}

#[test]
fn energy_and_constraints_from_horizontal() {
    let p = Pendulum::horizontal(1.0, G, 1.0);
    let e0 = 0.0;
    let mut worst: f64 = 0.0;
    let mut calls = 0;
    let summary = simulate(&p, &options(CONSTRAINED, 10.0, 1e-11), |_t, _mode, q, u| {
        worst = worst.max((p.energy(q, u) - e0).abs() / (p.m * p.g * p.l));
        calls += 1;
        Control::Continue
    })
    .unwrap();
    eprintln!(
        "pendulum 10 s at 1e-11: energy error {worst:e} (relative to m g l), position residual {:e}, velocity residual {:e}, \
         steps {}, rejected {}, rhs {}, consistency {:e}, wall {:.2e} s",
        summary.max_constraint_residual.position,
        summary.max_constraint_residual.velocity,
        summary.steps,
        summary.rejected,
        summary.rhs_evals,
        summary.max_consistency_residual_rel,
        summary.wall_s
    );
    assert!(worst < 1e-9, "energy error {worst:e}");
    assert!(summary.max_constraint_residual.position < 1e-8);
    assert!(summary.max_constraint_residual.velocity < 1e-8);
    assert_eq!(calls, summary.steps + 1); // t0 and every accepted step
    assert_eq!(summary.t, 10.0);
    assert_eq!((summary.min_rank, summary.max_rank), (1, 1));
    assert_eq!(summary.mode, "constrained");
    assert_eq!(summary.init.report.position_iterations, 0);
    assert_eq!(summary.init.report.velocity_change, 0.0);
}

#[test]
fn tension_matches_the_closed_form() {
    let p = Pendulum { m: 1.5, ..Pendulum::horizontal(1.5, G, 1.0) };
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    let opts = SimOptions { sample: Some(0.37), ..options(CONSTRAINED, 5.0, 1e-11) };
    simulate(&p, &opts, |t, _mode, q, u| {
        let rep = evaluate_reaction(&p, CONSTRAINED, t, q, u).unwrap();
        let r = q.norm();
        let cos_theta = -q[1] / r; // θ from the downward vertical
        let tension = p.m * u.norm_squared() / r + p.m * p.g * cos_theta;
        let expected = -tension * q / r; // on the bob, towards the pivot
        let got = Vector2::new(rep.reaction[0], rep.reaction[1]);
        worst = worst.max((got - expected).norm() / (p.m * p.g));
        assert_eq!((rep.rows, rep.rank), (1, 1));
        checked += 1;
        Control::Continue
    })
    .unwrap();
    eprintln!("tension: {checked} samples, worst |A'λ − closed form| / (m g) = {worst:e}");
    assert!(worst < 1e-8);
    assert_eq!(checked, 1 + 13 + 1); // t0, 0.37·k < 5, t_end
}

#[test]
fn period_matches_the_elliptic_integral() {
    let p = Pendulum::horizontal(1.0, G, 1.0);
    let theta0 = std::f64::consts::FRAC_PI_2;
    let exact = 4.0 * (p.l / p.g).sqrt() * elliptic_k((theta0 / 2.0).sin());

    let mut rhs = ModeRhs::new(&p, CONSTRAINED, ReactionOptions::default());
    let mut dopri = Dopri5::new(U4, IntegratorOptions::with_tolerances(1e-12, 1e-12));
    let x0 = Vector4::new(1.0, 0.0, 0.0, 0.0);
    let mut crossings = Vec::new();
    let mut y = Vector4::zeros();
    dopri
        .integrate(
            0.0,
            &x0,
            10.0,
            |t, x, xd| rhs.eval(t, x, xd),
            on_step(|s| {
                // A zero of x inside the step: bisection on the dense output.
                s.interpolate(s.t_old, &mut y);
                let x_old = y[0];
                if x_old.signum() != s.x_new[0].signum() && s.x_new[0] != 0.0 {
                    let (mut lo, mut hi) = (s.t_old, s.t_new);
                    for _ in 0..100 {
                        let mid = 0.5 * (lo + hi);
                        s.interpolate(mid, &mut y);
                        if y[0].signum() == x_old.signum() {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    crossings.push(0.5 * (lo + hi));
                }
                Control::Continue
            }),
        )
        .unwrap();
    // Crossings at T/4 + k T/2.
    assert!(crossings.len() >= 8, "{crossings:?}");
    let n = crossings.len();
    let period = 2.0 * (crossings[n - 1] - crossings[0]) / (n - 1) as f64;
    let quarter_err = (crossings[0] - exact / 4.0).abs() / exact;
    let err = (period - exact).abs() / exact;
    eprintln!("period {period} vs exact {exact}: relative error {err:e}; first crossing error {quarter_err:e} (of T); {n} crossings");
    assert!(err < 1e-8);
    assert!(quarter_err < 1e-8);
}

#[test]
fn consistent_initial_values_project_position_and_velocity() {
    // x fixed at l sin 60°, y guessed; velocity with a radial component.
    let l = 1.0;
    let th = 60f64.to_radians();
    let p = Pendulum { m: 2.0, g: G, l, x0: l * th.sin(), y0: -0.3, vx0: 1.0, vy0: 0.5 };
    let iv = consistent_initial_values(&p, CONSTRAINED, 0.0, &InitOptions::default()).unwrap();
    let q_exact = Vector2::new(l * th.sin(), -l * th.cos());
    assert_eq!(iv.q[0], p.x0, "a fixed coordinate must not move");
    assert!((iv.q - q_exact).norm() < 1e-10, "q = {}", iv.q);
    assert!(iv.report.position_iterations > 0 && iv.report.position_residual <= 1e-10);
    let radial = q_exact / l;
    let u0 = Vector2::new(p.vx0, p.vy0);
    assert!(iv.u.dot(&radial).abs() < 1e-12, "radial velocity {}", iv.u.dot(&radial));
    // M = m I: the M-projection is the orthogonal one; the tangential part is kept.
    let tangential = u0 - radial * u0.dot(&radial);
    assert!((iv.u - tangential).norm() < 1e-12);
    let expected_change = p.m.sqrt() * u0.dot(&radial).abs();
    assert!(
        (iv.report.velocity_change - expected_change).abs() < 1e-12,
        "{} vs {expected_change}",
        iv.report.velocity_change
    );
    assert!(iv.report.velocity_residual_before > 0.1 && iv.report.velocity_residual < 1e-10);
    eprintln!(
        "init: {} Newton iterations, |φ| = {:e}, velocity change (M-norm) {:.6} in {} projection(s)",
        iv.report.position_iterations, iv.report.position_residual, iv.report.velocity_change, iv.report.velocity_iterations
    );
    // The same through simulate, and in the redundant mode (rank-deficient J J' and G).
    let s =
        simulate(&p, &options(CONSTRAINED, 0.1, 1e-10), |_, _, _, _| Control::Continue).unwrap();
    assert!((s.init.report.velocity_change - expected_change).abs() < 1e-12);
    let iv2 = consistent_initial_values(&p, REDUNDANT, 0.0, &InitOptions::default()).unwrap();
    assert!((iv2.q - iv.q).norm() < 1e-10 && (iv2.u - iv.u).norm() < 1e-12);
    assert_eq!(iv2.report.position_rank, 1);
}

#[test]
fn impossible_fixed_coordinate_is_a_clear_error() {
    let p = Pendulum { x0: 1.5, y0: 0.2, ..Pendulum::horizontal(1.0, G, 1.0) };
    match consistent_initial_values(&p, CONSTRAINED, 0.0, &InitOptions::default()) {
        Err(e @ InitError::PositionNotConverged { residual, iterations }) => {
            eprintln!("{e}");
            assert!(residual > 1.0 && iterations > 0);
        }
        other => panic!("expected PositionNotConverged, got {other:?}"),
    }
    match simulate(&p, &options(CONSTRAINED, 1.0, 1e-8), |_, _, _, _| Control::Continue) {
        Err(SimError::Init(InitError::PositionNotConverged { .. })) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn free_mode_is_a_parabola() {
    let p = Pendulum { m: 1.0, g: G, l: 1.0, x0: 0.2, y0: 0.4, vx0: 1.0, vy0: 2.0 };
    let s = simulate(&p, &options(FREE, 2.0, 1e-10), |_, _, _, _| Control::Continue).unwrap();
    let t = 2.0;
    let q = Vector2::new(0.2 + t, 0.4 + 2.0 * t - 0.5 * G * t * t);
    let u = Vector2::new(1.0, 2.0 - G * t);
    assert!((s.q - q).norm() < 1e-12 && (s.u - u).norm() < 1e-12, "{} {}", s.q, s.u);
    assert_eq!((s.min_rank, s.max_rank), (0, 0));
    assert_eq!(s.max_constraint_residual.position, 0.0);
}

#[test]
fn redundant_mode_follows_the_same_motion() {
    let p = Pendulum::horizontal(1.0, G, 1.0);
    let a =
        simulate(&p, &options(CONSTRAINED, 3.0, 1e-11), |_, _, _, _| Control::Continue).unwrap();
    let b = simulate(&p, &options(REDUNDANT, 3.0, 1e-11), |_, _, _, _| Control::Continue).unwrap();
    let d = (a.q - b.q).norm() + (a.u - b.u).norm();
    eprintln!(
        "redundant vs single constraint after 3 s: |Δx| = {d:e}, consistency residual {:e}",
        b.max_consistency_residual_rel
    );
    assert!(d < 1e-8);
    assert_eq!((b.min_rank, b.max_rank), (1, 1));
    assert!(b.max_consistency_residual_rel < 1e-10);
}

#[test]
fn sampling_calls_observer_at_t0_samples_and_t_end() {
    let p = Pendulum::horizontal(1.0, G, 1.0);
    let mut times = Vec::new();
    let opts = SimOptions { sample: Some(0.25), ..options(CONSTRAINED, 1.0, 1e-9) };
    let s = simulate(&p, &opts, |t, _, _, _| {
        times.push(t);
        Control::Continue
    })
    .unwrap();
    assert_eq!(times, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
    assert!(s.steps > 4);
    // Stopping from the observer.
    let mut n = 0;
    let s = simulate(&p, &opts, |_, _, _, _| {
        n += 1;
        if n == 3 {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .unwrap();
    assert!(s.stopped && s.t < 1.0 && n == 3);
}

#[test]
fn failures_name_the_time_mode_and_state() {
    let p = Pendulum::horizontal(1.0, G, 1.0);
    let opts = SimOptions {
        reaction: ReactionOptions { method: ReactionMethod::FullRank, ..Default::default() },
        ..options(REDUNDANT, 1.0, 1e-8)
    };
    let err = simulate(&p, &opts, |_, _, _, _| Control::Continue).unwrap_err();
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(matches!(
        err,
        SimError::Reaction { error: ReactionError::RankDeficient { rank: 1, rows: 2 }, .. }
    ));
    for part in ["t = 0", "mode 'redundant'", "x = 1", "y = 0", "vx = 0", "vy = 0", "rank 1 of 2"] {
        assert!(msg.contains(part), "{part:?} missing in {msg:?}");
    }
    let too_few = SimOptions { max_steps: 5, ..options(CONSTRAINED, 10.0, 1e-10) };
    let err = simulate(&p, &too_few, |_, _, _, _| Control::Continue).unwrap_err();
    assert!(matches!(err, SimError::TooManySteps { steps: 5, .. }), "{err}");
    assert!(err.to_string().contains("mode 'constrained'"));
    let bad_mode = SimOptions { mode: 7, ..options(CONSTRAINED, 1.0, 1e-8) };
    assert!(matches!(
        simulate(&p, &bad_mode, |_, _, _, _| Control::Continue),
        Err(SimError::InvalidInput(_))
    ));
    let _ = p.info();
}
