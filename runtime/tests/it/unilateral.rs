//! Unilateral constraints, releases and events, on a particle sliding on the outside of a circle
//! (`common/circle.rs`), with closed-form answers.

use crate::common;

use common::circle::{Circle, DOUBLED, FREE, ON_CIRCLE, TANGENTIAL};
use mechgen_runtime::contact::ForceOptions;
use mechgen_runtime::nalgebra::Vector2;
use mechgen_runtime::{
    evaluate_forces, simulate, Control, EventKind, SimError, SimOptions, Summary,
};

const G: f64 = 9.81;

fn options(mode: usize, t_end: f64, tol: f64) -> SimOptions {
    SimOptions { mode, t_end, rtol: tol, atol: tol, ..SimOptions::default() }
}

/// Angle from the upward vertical.
fn angle(q: &[f64]) -> f64 {
    q[0].atan2(q[1])
}

fn run(p: &Circle, opts: &SimOptions) -> Summary<Circle> {
    simulate(p, opts, |_, _, _, _| Control::Continue).unwrap()
}

/// Smallest root `τ > 0` of `a τ² + b τ + c = 0` (a ≠ 0), computed without cancellation.
fn first_positive_root(a: f64, b: f64, c: f64) -> f64 {
    let disc = (b * b - 4.0 * a * c).sqrt();
    let qq = -0.5 * (b + b.signum() * disc);
    let (r1, r2) = (qq / a, c / qq);
    [r1, r2].into_iter().filter(|&r| r > 0.0).fold(f64::INFINITY, f64::min)
}

#[test]
fn release_from_the_top_then_parabola_to_the_floor() {
    let (m, r, v0) = (1.3, 1.0, 0.5);
    let p = Circle::from_top(m, G, r, v0);
    let mut reports: Vec<(f64, usize)> = Vec::new();
    let opts = SimOptions { sample: Some(0.01), ..options(ON_CIRCLE, 5.0, 1e-12) };
    let s = simulate(&p, &opts, |t, mode, _, _| {
        reports.push((t, mode));
        Control::Continue
    })
    .unwrap();
    let kinds: Vec<_> = s.events.iter().map(|e| (e.kind, e.name)).collect();
    assert_eq!(
        kinds,
        vec![
            (EventKind::Release, "circle"),
            (EventKind::User, "half_height"),
            (EventKind::Contact, "floor")
        ],
        "{:?}",
        s.events
    );

    // Release where N = m g cos θ − m v²/R = 0 with v² = v0² + 2 g R (1 − cos θ).
    let rel = &s.events[0];
    let cos_expected = (2.0 + v0 * v0 / (G * r)) / 3.0;
    let theta_expected = cos_expected.acos();
    let theta = angle(&rel.q);
    eprintln!(
        "release at t = {:.12}, θ = {theta:.12} (expected {theta_expected:.12}, error {:e}); |q| − R = {:e}",
        rel.t,
        (theta - theta_expected).abs(),
        Vector2::new(rel.q[0], rel.q[1]).norm() - r
    );
    assert!((theta - theta_expected).abs() < 1e-8);
    assert_eq!((rel.from_mode, rel.to_mode, rel.reaction), (ON_CIRCLE, FREE, Some("N")));
    let v2 = rel.u[0] * rel.u[0] + rel.u[1] * rel.u[1];
    assert!((v2 - (v0 * v0 + 2.0 * G * r * (1.0 - cos_expected))).abs() < 1e-9);
    // The reaction really is 0 there (evaluated independently of the event machinery).
    let qr = Vector2::new(rel.q[0], rel.q[1]);
    let ur = Vector2::new(rel.u[0], rel.u[1]);
    let f = evaluate_forces(&p, ON_CIRCLE, rel.t, &qr, &ur).unwrap();
    assert!(f.determinate && f.rank == 1 && f.columns == 1 && f.null_space.is_empty());
    assert_eq!(f.reactions[0].name, "N");
    assert!(
        f.reactions[0].values[0].abs() < 1e-8 * m * G,
        "N at release {}",
        f.reactions[0].values[0]
    );
    assert!(f.residual_rel < 1e-12);

    // Free flight: the parabola from the release state.
    let parabola = |t: f64| {
        let tau = t - rel.t;
        Vector2::new(qr[0] + ur[0] * tau, qr[1] + ur[1] * tau - 0.5 * G * tau * tau)
    };
    let half = &s.events[1];
    let t_half = rel.t + first_positive_root(-0.5 * G, ur[1], qr[1] - 0.5 * r);
    assert_eq!((half.from_mode, half.to_mode), (FREE, FREE));
    let land = &s.events[2];
    let t_land = rel.t + first_positive_root(-0.5 * G, ur[1], qr[1] - p.floor);
    let q_land = parabola(t_land);
    eprintln!(
        "half height at {:.12} (closed form {t_half:.12}, Δ {:e}); floor at {:.12} (closed form {t_land:.12}, Δ {:e}), |Δq| = {:e}",
        half.t,
        half.t - t_half,
        land.t,
        land.t - t_land,
        (Vector2::new(land.q[0], land.q[1]) - q_land).norm()
    );
    assert!((half.t - t_half).abs() < 1e-10);
    assert!((land.t - t_land).abs() < 1e-10);
    assert!((Vector2::new(land.q[0], land.q[1]) - q_land).norm() < 1e-10);
    assert!((s.q - q_land).norm() < 1e-10 && s.t == land.t);
    assert_eq!(
        (s.final_mode, s.final_mode_name, s.stop_event, s.segments),
        (FREE, "free", Some(2), 2)
    );
    assert!(!s.stopped && !s.indeterminate);
    // Drift while on the circle.
    assert!(s.max_constraint_residual.position < 1e-10, "{:?}", s.max_constraint_residual);

    // The observer: the release time once in each mode, the landing once, times never decreasing.
    let at_release: Vec<_> = reports.iter().filter(|(t, _)| *t == rel.t).collect();
    assert_eq!(at_release, vec![&(rel.t, ON_CIRCLE), &(rel.t, FREE)]);
    assert_eq!(reports.iter().filter(|(t, _)| *t == land.t).count(), 1);
    assert_eq!(reports.last(), Some(&(land.t, FREE)));
    assert!(reports.windows(2).all(|w| w[0].0 <= w[1].0));
    assert!(reports.iter().all(|&(t, mode)| (mode == ON_CIRCLE) == (t <= rel.t) || t == rel.t));
    // Samples on the 0.01 grid, plus t0 and the two event times.
    let expected_samples = (land.t / 0.01).floor() as usize + 1 + 2 + 1;
    assert_eq!(reports.len(), expected_samples, "{} reports", reports.len());
}

#[test]
fn release_time_converges_with_the_tolerance() {
    let p = Circle::from_top(1.0, G, 1.0, 0.2);
    let theta_expected = ((2.0 + 0.04 / G) / 3.0f64).acos();
    let mut prev: Option<f64> = None;
    for tol in [1e-8, 5e-9, 1e-10, 5e-11, 1e-12, 5e-13] {
        let opts = SimOptions { switch: false, ..options(ON_CIRCLE, 5.0, tol) };
        let s = run(&p, &opts);
        let rel = &s.events[0];
        assert_eq!(rel.kind, EventKind::Release);
        let err = (angle(&rel.q) - theta_expected).abs();
        let change = prev.map_or(0.0, |t0| (rel.t - t0).abs());
        eprintln!("tol {tol:e}: release t = {:.14}, angle error {err:e}, change from previous tolerance {change:e}, {} steps", rel.t, s.steps);
        if let Some(t0) = prev {
            // Halving the tolerance moves the release by less than the (previous) tolerance.
            if [5e-9, 5e-11, 5e-13].contains(&tol) {
                assert!(
                    (rel.t - t0).abs() < 2.0 * tol,
                    "tol {tol:e}: Δt = {:e}",
                    (rel.t - t0).abs()
                );
            }
        }
        assert!(err < 100.0 * tol.max(1e-12), "tol {tol:e}: angle error {err:e}");
        prev = Some(rel.t);
    }
}

#[test]
fn no_switch_stops_at_the_release() {
    let p = Circle::from_top(1.0, G, 1.0, 0.3);
    let mut last_mode = usize::MAX;
    let opts = SimOptions { switch: false, ..options(ON_CIRCLE, 5.0, 1e-11) };
    let s = simulate(&p, &opts, |_, mode, _, _| {
        last_mode = mode;
        Control::Continue
    })
    .unwrap();
    assert_eq!(s.events.len(), 1, "{:?}", s.events);
    let e = &s.events[0];
    assert_eq!(
        (e.kind, e.name, e.from_mode, e.to_mode),
        (EventKind::Release, "circle", ON_CIRCLE, FREE)
    );
    assert_eq!(
        (s.final_mode, s.stop_event, s.segments, last_mode),
        (ON_CIRCLE, Some(0), 1, ON_CIRCLE)
    );
    assert_eq!(s.t, e.t);
    assert!((angle(&e.q) - ((2.0 + 0.09 / G) / 3.0f64).acos()).abs() < 1e-8);
}

#[test]
fn spring_brings_the_particle_back_to_the_circle() {
    // With a spring k to the centre, N = 3 m g cos θ − 2 m g + k R − m v0²/R on the circle and the
    // free flight is harmonic about (0, −m g/k); the particle comes back to the circle.
    let (m, g, r, k, v0) = (1.0, 1.0, 1.0, 1.0, 0.3);
    let p = Circle { k, floor: -100.0, ..Circle::from_top(m, g, r, v0) };
    let s = run(&p, &options(ON_CIRCLE, 20.0, 1e-12));
    let kinds: Vec<_> = s.events.iter().map(|e| (e.kind, e.name)).collect();
    eprintln!("spring: events {kinds:?}");
    assert_eq!(
        kinds.iter().find(|k| k.0 == EventKind::Release),
        Some(&(EventKind::Release, "circle")),
        "{kinds:?}"
    );
    assert!(kinds.contains(&(EventKind::Impact, "circle")), "{kinds:?}");
    let rel = s.events.iter().find(|e| e.kind == EventKind::Release).unwrap();
    let cos_expected = (2.0 + v0 * v0 / (g * r) - k * r / (m * g)) / 3.0;
    assert!(
        (angle(&rel.q) - cos_expected.acos()).abs() < 1e-8,
        "{} vs {}",
        angle(&rel.q),
        cos_expected.acos()
    );
    // Closed-form flight from the release state, and its first return to |q| = R by bisection.
    let w = (k / m).sqrt();
    let yc = -m * g / k;
    let pos = |tau: f64| {
        Vector2::new(
            rel.q[0] * (w * tau).cos() + rel.u[0] / w * (w * tau).sin(),
            yc + (rel.q[1] - yc) * (w * tau).cos() + rel.u[1] / w * (w * tau).sin(),
        )
    };
    let gap = |tau: f64| pos(tau).norm() - r;
    // Bracket: the first sign change on a fine grid after the flight has left the circle.
    let mut lo = 0.01;
    assert!(gap(lo) > 0.0);
    while gap(lo + 1e-3) > 0.0 {
        lo += 1e-3;
    }
    let mut hi = lo + 1e-3;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if gap(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t_back = rel.t + 0.5 * (lo + hi);
    let back = s.events.iter().find(|e| e.kind == EventKind::Impact).unwrap();
    let q_back = pos(t_back - rel.t);
    eprintln!(
        "spring: release θ = {:.10}, back on the circle at t = {:.12} (closed form {t_back:.12}, Δ {:e}), at ({:.6}, {:.6})",
        angle(&rel.q),
        back.t,
        back.t - t_back,
        back.q[0],
        back.q[1]
    );
    assert!((back.t - t_back).abs() < 1e-9);
    assert!((Vector2::new(back.q[0], back.q[1]) - q_back).norm() < 1e-9);
    assert_eq!((back.name, back.from_mode, back.to_mode), ("circle", FREE, ON_CIRCLE));
    // A plastic impact on a frictionless circle: the radial velocity vanishes, the tangential one
    // is kept, and the impulse is radial.
    let imp = back.impact.as_ref().unwrap();
    let n = Vector2::new(back.q[0], back.q[1]).normalize();
    let (before, after) =
        (Vector2::from_column_slice(&imp.u_before), Vector2::from_column_slice(&imp.u_after));
    assert!(n.dot(&before) < -0.1 && n.dot(&after).abs() < 1e-12, "{before} {after}");
    assert!((n.perp(&after) - n.perp(&before)).abs() < 1e-12);
    assert!(n.perp(&Vector2::from_column_slice(&imp.impulse)).abs() < 1e-12);
    assert!(s.stopped_early.is_none() && s.t == 20.0, "{:?}", s.stopped_early);
}

#[test]
fn indeterminate_reactions_never_release() {
    let p = Circle { floor: -10.0, ..Circle::from_top(1.0, G, 1.0, 1.0) };
    // Run until well past the angle where N changes sign: the particle stays on the (bilateral)
    // circle, pulled by it.
    let theta_release = ((2.0 + 1.0 / G) / 3.0f64).acos();
    let s = simulate(&p, &options(DOUBLED, 1.5, 1e-10), |_, _, q, _| {
        if angle(q.as_slice()) > theta_release + 0.3 {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .unwrap();
    assert!(s.indeterminate && s.stopped);
    // Both halves of the doubled normal force change along null(H) = (1, −1): neither condition
    // can be checked.
    assert_eq!(s.unchecked_conditions, ["N", "N_twin"]);
    assert!(s.events.iter().all(|e| e.kind != EventKind::Release), "{:?}", s.events);
    assert_eq!((s.final_mode, s.segments), (DOUBLED, 1));
    assert!(angle(s.q.as_slice()) > theta_release + 0.3);
    let f = evaluate_forces(&p, DOUBLED, s.t, &s.q, &s.u).unwrap();
    assert_eq!((f.columns, f.rank, f.determinate), (2, 1, false));
    assert_eq!(f.null_space.len(), 1);
    let n = &f.null_space[0];
    let hn = &f.basis * mechgen_runtime::nalgebra::DVector::from_column_slice(n);
    assert!(hn.norm() < 1e-14 && (n[0] * n[0] + n[1] * n[1] - 1.0).abs() < 1e-14, "{n:?}");
    // Minimum norm: split equally between N and N_twin (x ⊥ (1, −1)); their sum is the full N.
    let (a, b) = (f.x[0], f.x[1]);
    assert!((a - b).abs() < 1e-12 * a.abs().max(1.0) && (a * n[0] + b * n[1]).abs() < 1e-12);
    let single = evaluate_forces(&p, ON_CIRCLE, s.t, &s.q, &s.u).unwrap();
    assert!((a + b - single.x[0]).abs() < 1e-12 * single.x[0].abs());
    assert!(single.x[0] < 0.0, "N = {} should pull at the end", single.x[0]);
    assert_eq!(f.conditions.len(), 2);
    assert_eq!((f.conditions[0].reaction, f.conditions[1].reaction), ("N", "N_twin"));
}

#[test]
fn declared_force_that_cannot_produce_the_reaction_has_a_large_residual() {
    let p = Circle::from_top(1.0, G, 1.0, 0.3);
    let th: f64 = 0.4;
    let q = Vector2::new(th.sin(), th.cos());
    let u = Vector2::new(th.cos(), -th.sin()) * 1.5;
    let f = evaluate_forces(&p, TANGENTIAL, 0.0, &q, &u).unwrap();
    eprintln!(
        "tangential reaction for a radial A'λ: residual {:e} (relative {:e}), T = {:?}",
        f.residual, f.residual_rel, f.x
    );
    assert!(f.determinate && f.x[0].abs() < 1e-12);
    assert!((f.residual_rel - 1.0).abs() < 1e-12);
    // The free mode: no reactions, zero columns.
    let f = evaluate_forces(&p, FREE, 0.0, &q, &u).unwrap();
    assert_eq!((f.columns, f.rank, f.determinate, f.x.len(), f.residual), (0, 0, true, 0, 0.0));
    assert!(f.gaps.iter().all(|g| !g.active) && f.gaps.len() == 2);
}

/// The same declaration in a run: the tangential force cannot produce the circle's (radial)
/// constraint force, and the run fails at its start with the contact named, instead of going on
/// with a reaction that is 0.
#[test]
fn declared_force_that_cannot_produce_the_reaction_fails_the_run() {
    let p = Circle::from_top(1.0, G, 1.0, 0.3);
    let e = simulate(&p, &options(TANGENTIAL, 1.0, 1e-10), |_, _, _, _| Control::Continue)
        .map(|_| ())
        .unwrap_err();
    let SimError::ReactionFit { contact, residual, tol, ref at } = e else { panic!("{e}") };
    assert_eq!((contact, at.t), ("circle", 0.0), "{e}");
    assert!((residual - 1.0).abs() < 1e-12 && tol == ForceOptions::default().fit_tol_rel, "{e}");
    assert!(e.to_string().contains("check `at`"), "{e}");
    // The right declaration on the same state fits to round-off.
    let s = run(&p, &options(ON_CIRCLE, 0.3, 1e-10));
    let &[(name, fit)] = s.reaction_residuals.as_slice() else {
        panic!("{:?}", s.reaction_residuals)
    };
    assert!(
        name == "circle" && fit < 1e-14 && s.max_reaction_residual < 1e-14,
        "{:?}",
        s.reaction_residuals
    );
}

#[test]
fn a_condition_failing_at_the_start_releases_at_once() {
    // On the circle past the release angle, at the speed of a particle released from rest at the
    // top: N = m g cos θ − m v²/R < 0 at t0.
    let (r, th) = (1.0, 1.2f64);
    let v = (2.0 * G * r * (1.0 - th.cos())).sqrt();
    let p = Circle {
        x0: r * th.sin(),
        y0: r * th.cos(),
        vx0: v * th.cos(),
        vy0: -v * th.sin(),
        floor: -5.0,
        ..Circle::from_top(1.0, G, r, 0.0)
    };
    let mut reports: Vec<(f64, usize)> = Vec::new();
    let s = simulate(&p, &options(ON_CIRCLE, 0.2, 1e-10), |t, mode, _, _| {
        reports.push((t, mode));
        Control::Continue
    })
    .unwrap();
    let e = &s.events[0];
    assert_eq!((e.kind, e.t, e.from_mode, e.to_mode), (EventKind::Release, 0.0, ON_CIRCLE, FREE));
    assert_eq!((s.final_mode, s.segments, s.t), (FREE, 2, 0.2));
    // Never reported in the mode it could not start in; every step of the free flight reported.
    assert_eq!(reports[0], (0.0, FREE));
    assert_eq!(reports.len(), s.steps + 1);
    // The parabola from t0.
    let q = Vector2::new(p.x0 + p.vx0 * 0.2, p.y0 + p.vy0 * 0.2 - 0.5 * G * 0.04);
    assert!((s.q - q).norm() < 1e-12);
    // With switch = false: one event at t0, and the run ends there.
    let s = run(&p, &SimOptions { switch: false, ..options(ON_CIRCLE, 0.2, 1e-10) });
    assert_eq!((s.events.len(), s.t, s.final_mode, s.stop_event), (1, 0.0, ON_CIRCLE, Some(0)));
}

#[test]
fn without_sampling_the_event_replaces_the_end_of_its_step() {
    let p = Circle { floor: -0.2, ..Circle::from_top(1.0, G, 1.0, 0.5) };
    let mut reports: Vec<(f64, usize)> = Vec::new();
    let s = simulate(&p, &options(ON_CIRCLE, 5.0, 1e-10), |t, mode, _, _| {
        reports.push((t, mode));
        Control::Continue
    })
    .unwrap();
    let rel = s.events.iter().find(|e| e.kind == EventKind::Release).unwrap();
    let land = s.events.last().unwrap();
    assert_eq!((land.kind, land.name), (EventKind::Contact, "floor"));
    assert!(reports.windows(2).all(|w| w[0].0 <= w[1].0));
    assert_eq!(reports.iter().filter(|r| r.0 == rel.t).count(), 2);
    assert_eq!(reports.last(), Some(&(land.t, FREE)));
    // t0 of each segment plus one report per accepted step.
    assert_eq!(reports.len(), s.steps + s.segments);
}
