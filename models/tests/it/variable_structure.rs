//! Systems of variable structure: physical reactions, unilateral conditions, release
//! events and mode switching, on the seed's sphere and on two problems with known answers.

use crate::common::{evaluate_forces, model, simulate};
use mechgen_models::{disk_on_circle, particle_on_circle, sphere_skew_lines as sphere};
use mechgen_runtime::nalgebra::Vector3;
use mechgen_runtime::{Control, DynModel, EventKind, ModelInfo, RunSummary, SimOptions};

fn run(model: &dyn DynModel, mode: &str, t_end: f64, tol: f64) -> RunSummary {
    let opts = SimOptions {
        mode: model.info().mode_index(mode).unwrap(),
        t_end,
        rtol: tol,
        atol: tol,
        ..Default::default()
    };
    simulate(model, &opts, |_, _, _, _| Control::Continue).unwrap_or_else(|e| panic!("{e}"))
}

fn param(info: &ModelInfo, name: &str) -> usize {
    info.parameters.iter().position(|p| p.name == name).unwrap()
}

/// S1: the forces of the two lines are known only up to `k·C1C2` (the paper, after (3.4)).
#[test]
fn s1_reactions_are_indeterminate_along_c1c2() {
    let model = model("sphere_skew_lines");
    let s1 = sphere::INFO.mode_index("S1").unwrap();
    let mut states = Vec::new();
    let opts = SimOptions {
        mode: s1,
        t_end: 10.0,
        rtol: 1e-11,
        atol: 1e-11,
        sample: Some(0.5),
        ..Default::default()
    };
    let summary = simulate(&*model, &opts, |t, _, q, u| {
        states.push((t, q.to_vec(), u.to_vec()));
        Control::Continue
    })
    .unwrap();
    assert!(summary.events.is_empty(), "no release can be decided in S1: {:?}", summary.events);
    assert!(summary.indeterminate);
    // Both conditions, dot(rho_i, R_i) <= 0, change along k·C1C2: neither can be checked.
    assert_eq!(summary.unchecked_conditions, ["R1", "R2"]);
    let beta = std::f64::consts::PI / 6.0;
    let d1 = Vector3::new(beta.cos(), 0.0, beta.sin());
    for (t, q, u) in &states {
        let f = evaluate_forces(&*model, s1, *t, q, u).unwrap();
        assert_eq!((f.columns, f.rank, f.determinate), (6, 5, false), "t = {t}");
        assert_eq!(f.null_space.len(), 1);
        let n = &f.null_space[0];
        let c = Vector3::new(q[0], q[1], q[2]);
        let c1c2 = (Vector3::new(q[0], 3.0, 0.0) - d1 * d1.dot(&c)).normalize();
        let r1 = Vector3::new(n[0], n[1], n[2]);
        let r2 = Vector3::new(n[3], n[4], n[5]);
        let cos = r1.normalize().dot(&c1c2).abs();
        assert!(cos > 1.0 - 1e-9, "t = {t}: null direction of R1 at |cos| = {cos} to C1C2");
        assert!((r1 + r2).norm() < 1e-9, "R2 = −R1 along the null direction");
        assert!(f.residual_rel < 1e-9, "the declared forces produce A'λ: {}", f.residual_rel);
    }
}

/// The gap of line 1 along `mode` from `(t, q, u)` for `span` seconds, by a plain RK4 loop in the
/// test (independent of the runtime's integrators): its smallest value. The right-hand side
/// (`ModeRhs`, generic over `Model`) takes the model through `Erased`, compiled once whatever the
/// model: its functions by slices, its state of `Dyn` size.
fn min_gap_line1(model: &dyn DynModel, mode: &str, t: f64, q: &[f64], u: &[f64], span: f64) -> f64 {
    use mechgen_runtime::motion::ModeRhs;
    use mechgen_runtime::nalgebra::DVector;
    use mechgen_runtime::reaction::ReactionOptions;
    use mechgen_runtime::Erased;
    let erased = Erased(model.boxed_clone());
    let mut rhs =
        ModeRhs::new(&erased, sphere::INFO.mode_index(mode).unwrap(), ReactionOptions::default());
    let mut x = DVector::<f64>::from_iterator(9, q.iter().chain(u).copied());
    let f = |rhs: &mut ModeRhs<'_, Erased>, t: f64, x: &DVector<f64>| {
        let mut d = DVector::<f64>::zeros(9);
        rhs.eval(t, x, &mut d).unwrap();
        d
    };
    let (n, mut t, mut min) = (4000, t, f64::INFINITY);
    let h = span / n as f64;
    let mut gaps = [0.0; 2];
    for _ in 0..n {
        let k1 = f(&mut rhs, t, &x);
        let k2 = f(&mut rhs, t + h / 2.0, &(&x + &k1 * (h / 2.0)));
        let k3 = f(&mut rhs, t + h / 2.0, &(&x + &k2 * (h / 2.0)));
        let k4 = f(&mut rhs, t + h, &(&x + &k3 * h));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        t += h;
        model.gaps(t, &x.as_slice()[..3], &mut gaps);
        min = min.min(gaps[0]);
    }
    min
}

/// S2: the contact with line 1 is lost first, when ρ1·R1 reaches 0 (the paper, Fig. 3). Its
/// friction force is not 0 there, and releasing the whole contact would move the sphere *into*
/// line 1 (in `touch2` the gap's acceleration is −0.66 m/s²: 0.56 mm through the line before it
/// leaves it, the test's own RK4 loop shows). So the rolling contact starts to slide instead
/// (`S2 → S4`, line 1 kept with `touch1` only), and line 1 is released from S4 when μ1 reaches 0,
/// where the gap then opens; the sphere slides on line 2 alone until it leaves it and falls freely.
#[test]
fn s2_loses_line_one_first_and_continues_on_line_two() {
    let model = model("sphere_skew_lines");
    let s = run(&*model, "S2", 6.0, 1e-10);
    let mode = |name: &str| sphere::INFO.mode_index(name).unwrap();
    println!(
        "S2 events: {:?}",
        s.events
            .iter()
            .map(|e| (e.t, e.kind, e.name, sphere::INFO.modes[e.to_mode].name, e.q[0]))
            .collect::<Vec<_>>()
    );
    assert_eq!(s.events.len(), 3, "{:?}", s.events);
    assert!(s.stopped_early.is_none(), "reaches t_end: {:?}", s.stopped_early);
    let (first, second, third) = (&s.events[0], &s.events[1], &s.events[2]);
    assert_eq!((first.kind, first.name, first.reaction), (EventKind::Release, "line1", Some("R1")));
    assert_eq!(
        (first.from_mode, first.to_mode),
        (mode("S2"), mode("S4")),
        "rolling on line 1 turns into sliding"
    );
    // At the release ρ1·R1 = 0 while μ2 < 0 (line 2 still pushes).
    let (q, u) = (&first.q, &first.u);
    let f = evaluate_forces(&*model, mode("S2"), first.t, q, u).unwrap();
    let rho1_r1 = f.conditions.iter().find(|c| c.reaction == "R1").unwrap().value;
    let mu2 = f.reactions.iter().find(|r| r.name == "mu2").unwrap().values[0];
    assert!(rho1_r1.abs() < 1e-7, "ρ1·R1 at the release: {rho1_r1}");
    assert!(mu2 < 0.0, "μ2 = {mu2}");
    // Why not `touch2`: without line 1 the sphere passes through it.
    let through = min_gap_line1(&*model, "touch2", first.t, &first.q, &first.u, 0.1);
    assert!(through < -5e-4, "the gap of line 1 without the contact: min {through}");
    // In S4 both lines push.
    let f4 = evaluate_forces(&*model, mode("S4"), first.t, q, u).unwrap();
    assert!(
        f4.determinate && f4.conditions.iter().all(|c| c.value > 0.0),
        "S4 admissible: {:?}",
        f4.conditions
    );
    // Line 1 released from S4 (μ1 = 0, no friction to lose): its gap opens.
    assert_eq!(
        (second.kind, second.name, second.reaction),
        (EventKind::Release, "line1", Some("mu1"))
    );
    assert_eq!((second.from_mode, second.to_mode), (mode("S4"), mode("touch2")));
    let opens = min_gap_line1(&*model, "touch2", second.t, &second.q, &second.u, 0.1);
    assert!(opens > -1e-9, "after the release from S4 the gap of line 1 opens: min {opens}");
    assert_eq!(
        (third.kind, third.name, third.from_mode, third.to_mode),
        (EventKind::Release, "line2", mode("touch2"), mode("free"))
    );
}

/// S4: the contact with line 1 is lost at a larger X than in S2.
#[test]
fn s4_loses_line_one_at_a_larger_x_than_s2() {
    let model = model("sphere_skew_lines");
    let s2 = run(&*model, "S2", 6.0, 1e-10);
    let s4 = run(&*model, "S4", 6.0, 1e-10);
    let (x2, x4) = (s2.events[0].q[0], s4.events[0].q[0]);
    println!(
        "line 1 lost at X = {x2} (S2, t = {}), X = {x4} (S4, t = {})",
        s2.events[0].t, s4.events[0].t
    );
    assert_eq!((s4.events[0].name, s4.events[0].reaction), ("line1", Some("mu1")));
    assert!(x4 > x2, "S4 {x4} vs S2 {x2}");
}

/// Release times converge with the integration tolerance. The root finder locates the crossing
/// of the dense output to 1e-12 relative; what remains is the integrator's global error, which
/// with `rtol = atol = tol` is a small multiple of `tol`: halving the tolerance changes the release
/// time by 0.3–4.0·tol (measured, S2 and S4, tol = 1e-8 … 1e-11), not always by less than `tol`.
#[test]
fn release_times_converge() {
    let model = model("sphere_skew_lines");
    for mode in ["S2", "S4"] {
        for tol in [1e-8, 1e-9, 1e-10, 1e-11] {
            let t1 = run(&*model, mode, 5.0, tol).events[0].t;
            let t2 = run(&*model, mode, 5.0, tol / 2.0).events[0].t;
            let change = (t1 - t2).abs();
            println!("{mode}: tol {tol:e} → {:e}: release at t = {t2:.13}, change {change:.1e} = {:.2} tol", tol / 2.0, change / tol);
            assert!(change < 5.0 * tol, "{mode}: halving {tol:e} moved the release by {change:e}");
        }
    }
}

/// A particle sliding without friction on the outside of a circle leaves it at
/// `cos θ = (2 + v0²/(g R))/3` (2/3 when released from rest at the top).
#[test]
fn particle_leaves_the_circle_at_cos_two_thirds() {
    for v0 in [1e-3, 0.5] {
        let mut model = model("particle_on_circle");
        model.set_param(param(&particle_on_circle::INFO, "v0"), v0);
        let s = run(&*model, "sliding", 10.0, 1e-12);
        let e = &s.events[0];
        assert_eq!((e.kind, e.name), (EventKind::Release, "circle"));
        let cos = e.q[1] / e.q[0].hypot(e.q[1]);
        let exact = (2.0 + v0 * v0 / 9.81) / 3.0;
        println!(
            "particle, v0 = {v0}: leaves at cos θ = {cos:.12} (exact {exact:.12}), t = {}",
            e.t
        );
        assert!((cos - exact).abs() < 1e-8, "v0 = {v0}: cos θ = {cos}, exact {exact}");
        assert_eq!(model.info().modes[s.final_mode].name, "free");
    }
}

/// A uniform disk rolling without slipping on the outside of a circle leaves it at
/// `cos θ = (4 + 3 v0²/(g (Rc + r)))/7` (4/7 from rest at the top).
#[test]
fn disk_leaves_the_circle_at_cos_four_sevenths() {
    for v0 in [1e-3, 0.5] {
        let mut model = model("disk_on_circle");
        model.set_param(param(&disk_on_circle::INFO, "v0"), v0);
        let s = run(&*model, "rolling", 10.0, 1e-12);
        let e = &s.events[0];
        assert_eq!((e.kind, e.name), (EventKind::Release, "circle"));
        let cos = e.q[1] / e.q[0].hypot(e.q[1]);
        let exact = (4.0 + 3.0 * v0 * v0 / (9.81 * 1.2)) / 7.0;
        println!("disk, v0 = {v0}: leaves at cos θ = {cos:.12} (exact {exact:.12}), t = {}", e.t);
        assert!((cos - exact).abs() < 1e-8, "v0 = {v0}: cos θ = {cos}, exact {exact}");
    }
}

/// The seed's sphere over a sweep of `g` in S2 and S4, at the default tolerances and at tight
/// ones: no contact event (before the per-step checks, about a third of the S2 runs at default tolerances
/// "re-contacted" line 1 within 1e-4 s of its release, drift taken for a closure, and ended there
/// with success), every run reaches `t_end`, the same sequence of events as at tight tolerances,
/// and the event times within the integration error of them.
#[test]
fn releases_over_a_sweep_of_g_reach_t_end_with_the_tight_tolerance_events() {
    let g_index = param(&sphere::INFO, "g");
    let mut worst: f64 = 0.0;
    for mode in ["S2", "S4"] {
        for k in 0..=200 {
            let g = 5.0 + 0.05 * k as f64;
            let mut model = model("sphere_skew_lines");
            model.set_param(g_index, g);
            let mode_index = sphere::INFO.mode_index(mode).unwrap();
            let runs = [(1e-8, 1e-10), (1e-11, 1e-13)].map(|(rtol, atol)| {
                let opts =
                    SimOptions { mode: mode_index, t_end: 10.0, rtol, atol, ..Default::default() };
                simulate(&*model, &opts, |_, _, _, _| Control::Continue)
                    .unwrap_or_else(|e| panic!("{mode}, g = {g}, rtol {rtol:e}: {e}"))
            });
            for (s, what) in runs.iter().zip(["default", "tight"]) {
                assert!(
                    s.stopped_early.is_none() && s.t == 10.0,
                    "{mode}, g = {g}, {what}: stopped {:?}",
                    s.stopped_early
                );
                assert!(
                    s.events.iter().all(|e| e.kind != EventKind::Contact),
                    "{mode}, g = {g}, {what}: {:?}",
                    s.events
                );
                assert!(
                    s.invariants.iter().all(|i| i.ok),
                    "{mode}, g = {g}, {what}: {:?}",
                    s.invariants
                );
            }
            let (a, b) = (&runs[0].events, &runs[1].events);
            let seq = |e: &[mechgen_runtime::Event]| {
                e.iter().map(|e| (e.kind, e.name, e.from_mode, e.to_mode)).collect::<Vec<_>>()
            };
            assert_eq!(
                seq(a),
                seq(b),
                "{mode}, g = {g}: the events at default and at tight tolerances"
            );
            for (ea, eb) in a.iter().zip(b) {
                worst = worst.max((ea.t - eb.t).abs());
            }
        }
    }
    println!("largest difference of an event time, default against tight tolerances: {worst:e}");
    // rtol = 1e-8: the release times move with the global error (release_times_converge).
    assert!(worst < 1e-6, "{worst:e}");
}
