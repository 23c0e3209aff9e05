//! Impacts, capture and the starting mode: contacts that close, by the seed's formula
//! at impulse level, against closed forms (the bouncing ball, Housner's rocking block), an
//! independent integration of the pivoted block, redundant impacts and the elastic limit; and the
//! two backends on every impact.

use crate::common::{model, set_param, simulate};
use mechgen_codegen::TapeModel;
use mechgen_models::models;
use mechgen_runtime::{
    defaults, Control, DynModel, Event, EventKind, InitOptions, InitialOverrides, Model, ModelInfo,
    RunSummary, SimOptions, Summary,
};

fn options(info: &ModelInfo, mode: &str, t_end: f64, rtol: f64, atol: f64) -> SimOptions {
    SimOptions { mode: info.mode_index(mode).unwrap(), t_end, rtol, atol, ..Default::default() }
}

fn run(model: &dyn DynModel, mode: &str, t_end: f64, rtol: f64, atol: f64) -> RunSummary {
    let opts = options(model.info(), mode, t_end, rtol, atol);
    simulate(model, &opts, |_, _, _, _| Control::Continue)
        .unwrap_or_else(|e| panic!("{}: {e}", model.info().name))
}

/// The interpreter's model runs as itself, a concrete `Model`: it has no registry entry behind
/// `dyn DynModel`, and it is one type whatever its model file, so its run machinery is compiled
/// once in this binary.
fn run_tape(model: &TapeModel, mode: &str, t_end: f64, rtol: f64, atol: f64) -> Summary<TapeModel> {
    let opts = options(model.info(), mode, t_end, rtol, atol);
    mechgen_runtime::simulate(model, &opts, |_, _, _, _| Control::Continue)
        .unwrap_or_else(|e| panic!("{}: {e}", model.info().name))
}

fn interpreted(name: &str, source: &str) -> TapeModel {
    mechgen_codegen::load_verified(name, source).unwrap_or_else(|e| panic!("{e}")).interpret()
}

/// The text of a compiled model's file.
fn model_source(name: &str) -> String {
    let path = mechgen_runtime::CompiledModel::find(models(), name).unwrap().file;
    std::fs::read_to_string(path).unwrap()
}

fn impacts(events: &[Event]) -> Vec<&Event> {
    events.iter().filter(|e| matches!(e.kind, EventKind::Impact | EventKind::Capture)).collect()
}

fn change(e: &Event, name: &str) -> (f64, f64) {
    let imp = e.impact.as_ref().unwrap();
    let c = imp.changes.iter().find(|c| c.0 == name).unwrap();
    (c.1, c.2)
}

/// Dropped from rest at `h`: impacts at `t₁ = √(2h/g)`, `t_{k+1} = t_k + 2 eᵏ v₁ / g`, each
/// reversing the vertical velocity times `e` (so keeping `e²` of its kinetic energy) and leaving
/// the horizontal one; the bounces accumulate at `t_∞ = t₁ + 2 e v₁ / (g (1 − e))`, where the run
/// captures the ball (a rebound too small to resolve), and it rests on the floor to `t_end`.
#[test]
fn a_bouncing_ball_lands_at_the_closed_form_times_and_comes_to_rest() {
    let s = run(&*model("bouncing_ball"), "flight", 6.0, 1e-10, 1e-12);
    let (g, h, e, vx) = (9.81f64, 1.0f64, 0.8f64, 0.5);
    let t1 = (2.0 * h / g).sqrt();
    let v1 = g * t1;
    let t_inf = t1 + 2.0 * e * v1 / (g * (1.0 - e));
    let all = impacts(&s.events);
    let (bounces, last) = all.split_at(all.len() - 1);
    assert!(bounces.len() > 20, "{} bounces", bounces.len());
    let (mut tk, mut vk, mut worst_t) = (t1, v1, 0.0f64);
    for (k, ev) in bounces.iter().enumerate() {
        let imp = ev.impact.as_ref().unwrap();
        assert_eq!(
            (ev.kind, ev.name, imp.bounced.as_slice()),
            (EventKind::Impact, "floor", &["floor"][..])
        );
        worst_t = worst_t.max((ev.t - tk).abs());
        assert!((ev.t - tk).abs() < 1e-8, "impact {k}: t = {} vs {tk}", ev.t);
        assert!(
            (imp.u_before[1] + vk).abs() < 1e-7 * v1,
            "impact {k}: {} vs {}",
            imp.u_before[1],
            -vk
        );
        assert_eq!(imp.u_after[0], imp.u_before[0]);
        assert!((imp.u_after[0] - vx).abs() < 1e-12);
        assert!((imp.u_after[1] + e * imp.u_before[1]).abs() <= 1e-12 * vk, "impact {k}: {imp:?}");
        // The energy loses (1 − e²) of the vertical kinetic energy; the gap is 0 to the event
        // tolerance, so the potential energy does not change.
        let (before, after) = change(ev, "energy");
        let lost = 0.5 * (1.0 - e * e) * imp.u_before[1].powi(2);
        assert!((before - after - lost).abs() < 1e-10 * before, "impact {k}: {before} -> {after}");
        assert!(imp.normal_impulses[0].1 > 0.0 && !imp.indeterminate);
        tk += 2.0 * e * vk / g;
        vk *= e;
    }
    // Captured just before t_∞, after the bounces counted.
    let cap = last[0];
    let imp = cap.impact.as_ref().unwrap();
    assert_eq!((cap.kind, cap.name), (EventKind::Capture, "floor"));
    assert_eq!(imp.captured, vec![("floor", bounces.len())]);
    assert!(cap.t < t_inf && t_inf - cap.t < 1e-3, "capture at {}, t_inf = {t_inf}", cap.t);
    assert_eq!(imp.u_after[1], 0.0);
    // At rest on the floor to t_end, the horizontal motion untouched.
    assert!(s.stopped_early.is_none() && s.t == 6.0);
    assert_eq!(s.final_mode_name, "resting");
    assert!(s.u[1].abs() < 1e-12 && s.q[1].abs() < 1e-8 && (s.u[0] - vx).abs() < 1e-12);
    // The declared energy holds between the impacts, measured from its value after each.
    assert!(s.invariants.len() == 1 && s.invariants[0].ok, "{:?}", s.invariants);
    eprintln!(
        "ball: {} bounces, impact times within {worst_t:.1e} of the closed form, captured at {} ({:.2e} before t_inf)",
        bounces.len(),
        cap.t,
        t_inf - cap.t
    );
}

/// With `e = 1` no energy is lost at an impact, and over the run only the integration error.
#[test]
fn elastic_impacts_conserve_energy() {
    let source = model_source("bouncing_ball");
    let elastic = source.replace("restitution = 0.8", "restitution = 1.0");
    assert_ne!(source, elastic);
    let model = interpreted("bouncing_ball_elastic.toml", &elastic);
    let s = run_tape(&model, "flight", 5.0, 1e-10, 1e-12);
    let all = impacts(&s.events);
    assert_eq!(all.len(), 6, "{all:?}");
    let t1 = (2.0f64 / 9.81).sqrt();
    for (k, ev) in all.iter().enumerate() {
        assert_eq!(ev.kind, EventKind::Impact);
        assert!((ev.t - (2 * k + 1) as f64 * t1).abs() < 1e-8, "impact {k} at {}", ev.t);
        let (before, after) = change(ev, "energy");
        assert!((before - after).abs() < 1e-13 * before, "impact {k}: {before} -> {after}");
    }
    let e0 = 0.5 * 0.25 + 9.81;
    let mut out = [0.0];
    model.outputs(s.t, &s.q, &s.u, &mut out);
    assert!((out[0] - e0).abs() < 1e-8 * e0, "energy {} vs {e0}", out[0]);
}

/// A ball between two walls, without gravity: elastic impacts at `(k + ½) W / v`, the speed and
/// the energy unchanged.
#[test]
fn a_ball_between_two_walls_keeps_its_speed() {
    let source = r#"
[model]
name = "walls"
doc = "A ball between two walls."
default_mode = "free"
[parameters]
W = 2.0
v0 = 3.0
[coordinates]
x = "vx"
[velocities]
u = ["vx"]
[dynamics]
mass = "diag(1.0)"
force = ["0.0"]
[[constraints]]
name = "left"
position = "x"
[[constraints]]
name = "right"
position = "W - x"
[modes]
free = []
[[contacts]]
name = "left"
constraints = ["left"]
gap = "x"
restitution = 1.0
[[contacts]]
name = "right"
constraints = ["right"]
gap = "W - x"
restitution = 1.0
[initial]
fixed = ["x"]
q = { x = "W / 2.0" }
u = { vx = "v0" }
[outputs]
energy = "vx.powi(2) / 2.0"
"#;
    let model = interpreted("walls.toml", source);
    let s = run_tape(&model, "free", 10.0, 1e-10, 1e-12);
    let all = impacts(&s.events);
    assert_eq!(all.len(), 15, "{:?}", all.iter().map(|e| e.t).collect::<Vec<_>>());
    for (k, ev) in all.iter().enumerate() {
        let expected = (k as f64 + 0.5) * 2.0 / 3.0;
        assert!((ev.t - expected).abs() < 1e-9, "impact {k} at {} vs {expected}", ev.t);
        assert_eq!(ev.name, if k % 2 == 0 { "right" } else { "left" });
        let imp = ev.impact.as_ref().unwrap();
        assert!((imp.u_after[0] + imp.u_before[0]).abs() < 1e-12 && imp.u_before[0].abs() > 2.999);
    }
    assert!((s.u[0].abs() - 3.0).abs() < 1e-12 && s.t == 10.0);
}

/// A rod dropped flat onto three collinear supports: the three rows have rank 2, the impulses
/// are indeterminate, `Δu` is not: the rod stops dead (plastic) and rests on all three to
/// `t_end`; with `e = 1` it bounces back with its speed.
#[test]
fn a_rod_landing_flat_on_three_supports_stops_dead() {
    let plastic = rod_model(0.0);
    let s = run_tape(&plastic, "falling", 2.0, 1e-10, 1e-12);
    let all = impacts(&s.events);
    assert_eq!(all.len(), 1, "{all:?}");
    let imp = all[0].impact.as_ref().unwrap();
    let t1 = (2.0f64 * 0.5 / 9.81).sqrt();
    assert!((all[0].t - t1).abs() < 1e-9);
    assert_eq!(imp.contacts, vec!["left", "middle", "right"]);
    assert!(imp.indeterminate && (imp.rank, imp.rows) == (2, 3), "{imp:?}");
    assert!(imp.u_after.iter().all(|v| v.abs() < 1e-12), "{:?}", imp.u_after);
    // The minimum-norm split pushes at every support, and adds up to the momentum m v.
    let total: f64 = imp.normal_impulses.iter().map(|p| p.1).sum();
    assert!(imp.normal_impulses.iter().all(|p| p.1 > 0.0), "{:?}", imp.normal_impulses);
    assert!((total - 9.81 * t1).abs() < 1e-9, "{total}");
    assert!(s.stopped_early.is_none() && s.t == 2.0);
    assert_eq!(s.init.report.velocity_change, 0.0);
    assert_eq!(plastic.info().modes[s.final_mode].constraints.len(), 3);
    assert!(s.u.iter().all(|v| v.abs() < 1e-10) && s.max_rank == 2);

    let elastic = rod_model(1.0);
    let s = run_tape(&elastic, "falling", 1.0, 1e-10, 1e-12);
    let all = impacts(&s.events);
    assert_eq!(all.len(), 2, "{all:?}");
    let imp = all[0].impact.as_ref().unwrap();
    assert!(imp.indeterminate && imp.bounced.len() == 3);
    assert!((imp.u_after[1] + imp.u_before[1]).abs() < 1e-12 && imp.u_after[2].abs() < 1e-12);
    let (before, after) = change(all[0], "energy");
    assert!((before - after).abs() < 1e-13 * before);
}

fn rod_model(e: f64) -> TapeModel {
    let mut source = String::from(
        r#"
[model]
name = "rod"
doc = "A rod dropped flat onto three collinear supports."
default_mode = "falling"
[parameters]
m = 1.0
g = 9.81
L = 1.0
h = 0.5
[coordinates]
x = "vx"
y = "vy"
theta = "w"
[velocities]
u = ["vx", "vy", "w"]
[definitions]
I = "m * L.powi(2) / 3.0"
[dynamics]
mass = "diag(m, m, I)"
force = ["0.0", "-m * g", "0.0"]
[modes]
falling = []
[initial]
fixed = ["x", "y", "theta"]
q = { x = 0.0, y = "h", theta = 0.0 }
u = { vx = 0.0, vy = 0.0, w = 0.0 }
[outputs]
energy = "m * (vx.powi(2) + vy.powi(2)) / 2.0 + I * w.powi(2) / 2.0 + m * g * y"
"#,
    );
    // The rod's height above the support at abscissa s.
    for (name, s) in [("left", "-0.5 * L"), ("middle", "0.0"), ("right", "0.5 * L")] {
        let height = format!("y + ({s} - x) * theta.tan()");
        source.push_str(&format!(
            "[[constraints]]\nname = \"{name}\"\nposition = \"{height}\"\n\
             [[contacts]]\nname = \"{name}\"\nconstraints = [\"{name}\"]\ngap = \"{height}\"\nrestitution = {e:?}\n"
        ));
    }
    interpreted("rod.toml", &source)
}

/// Housner's block: pivoting on a corner it is a pendulum; each plastic impact multiplies the
/// angular velocity by `1 − (3/2) sin²α`, `α = atan(b/h)`; the impact times agree with an
/// independent integration of the pivoted motion; the rocking decays and the block is captured
/// at rest on both corners, a redundant mode (4 rows, rank 3), to `t_end`.
#[test]
fn housner_block_rocks_with_the_closed_form_ratio_and_comes_to_rest_on_both_corners() {
    let s = run(&*model("rocking_block"), "on_A", 6.0, 1e-10, 1e-12);
    let (b, h, theta0) = (0.2f64, 0.6f64, 0.15f64);
    let alpha = (b / h).atan();
    let ratio = 1.0 - 1.5 * alpha.sin().powi(2);
    let reference = pivoted_impact_times(b, h, theta0, ratio, 12);
    let all = impacts(&s.events);
    let (rocks, last) = all.split_at(all.len() - 1);
    assert!(rocks.len() > 12, "{} impacts", rocks.len());
    let mut worst_ratio = 0.0f64;
    for (k, ev) in rocks.iter().enumerate() {
        let imp = ev.impact.as_ref().unwrap();
        assert_eq!(ev.kind, EventKind::Impact);
        assert_eq!(ev.name, if k % 2 == 0 { "B" } else { "A" });
        // The landing corner takes part, the other lifts.
        assert_eq!(
            (imp.contacts.as_slice(), imp.lifted.as_slice()),
            (&[ev.name][..], &[if k % 2 == 0 { "A" } else { "B" }][..])
        );
        let r = imp.u_after[2] / imp.u_before[2];
        worst_ratio = worst_ratio.max((r - ratio).abs());
        assert!((r - ratio).abs() < 1e-9, "impact {k}: ratio {r} vs {ratio}");
        // Plastic and sticking: the new pivot is at rest after.
        assert!(imp.gap_rates.iter().find(|g| g.0 == ev.name).unwrap().2.abs() < 1e-12);
        if let Some(&t) = reference.get(k) {
            assert!((ev.t - t).abs() < 1e-7, "impact {k}: t = {} vs {t}", ev.t);
        }
    }
    let cap = last[0];
    let imp = cap.impact.as_ref().unwrap();
    assert_eq!(cap.kind, EventKind::Capture);
    assert_eq!(imp.contacts, vec!["A", "B"]);
    assert!(imp.indeterminate && (imp.rank, imp.rows) == (3, 4), "{imp:?}");
    assert_eq!(s.final_mode_name, "resting");
    assert!(s.stopped_early.is_none() && s.t == 6.0);
    assert!(s.u.iter().all(|v| v.abs() < 1e-9), "{:?}", s.u);
    eprintln!(
        "housner: {} impacts, ratio within {worst_ratio:.1e} of {ratio}, captured at t = {}",
        rocks.len(),
        cap.t
    );
}

/// The impact times of the block pivoting alternately on its corners, by RK4 with a fixed step on
/// `I_O θ̈ = ∓ m g (b cos θ ∓ h sin θ)` (pivot A for θ > 0, B for θ < 0), the crossing of θ = 0
/// located by bisection on the length of the last step, and `θ̇ ← ratio θ̇` at each crossing.
fn pivoted_impact_times(b: f64, h: f64, theta0: f64, ratio: f64, count: usize) -> Vec<f64> {
    let g = 9.81;
    let i_o = 4.0 * (b * b + h * h) / 3.0; // about a corner, per unit mass
    let accel = |th: f64, on_a: bool| {
        if on_a {
            -g * (b * th.cos() - h * th.sin()) / i_o
        } else {
            g * (b * th.cos() + h * th.sin()) / i_o
        }
    };
    let step = |(th, w): (f64, f64), dt: f64, on_a: bool| {
        let f = |(th, w): (f64, f64)| (w, accel(th, on_a));
        let k1 = f((th, w));
        let k2 = f((th + 0.5 * dt * k1.0, w + 0.5 * dt * k1.1));
        let k3 = f((th + 0.5 * dt * k2.0, w + 0.5 * dt * k2.1));
        let k4 = f((th + dt * k3.0, w + dt * k3.1));
        (
            th + dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
            w + dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
        )
    };
    let dt = 2e-5;
    let (mut t, mut x, mut on_a) = (0.0, (theta0, 0.0), true);
    let mut times = Vec::new();
    while times.len() < count {
        let next = step(x, dt, on_a);
        // Leaving the side of the pivot: θ changes sign (after having moved off 0).
        if (on_a && next.0 < 0.0) || (!on_a && next.0 > 0.0) {
            let (mut lo, mut hi) = (0.0, dt);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                let th = step(x, mid, on_a).0;
                if (on_a && th > 0.0) || (!on_a && th < 0.0) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let tau = 0.5 * (lo + hi);
            let at = step(x, tau, on_a);
            t += tau;
            times.push(t);
            x = (0.0, ratio * at.1);
            on_a = !on_a;
            // One step off 0 on the new side.
            x = step(x, dt, on_a);
            t += dt;
            continue;
        }
        x = next;
        t += dt;
    }
    times
}

/// Both backends through every impact of the ball and the block: the same events, and `u⁺` to
/// 1e-12 beyond what the states before the impact already differ by. The trajectories drift apart
/// by the round-off of their integrations (the generated code shares subexpressions, so the two
/// evaluate in a different order): about 1e-11 after twenty impacts of the block. The impact law
/// adds nothing to that.
#[test]
fn interpreted_and_generated_backends_agree_on_every_impact() {
    let diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .fold(0.0f64, |w, (p, q)| w.max((p - q).abs() / (1.0 + p.abs().max(q.abs()))))
    };
    let check = |name: &str, a: &[Event], b: &[Event]| {
        assert_eq!(a.len(), b.len(), "{name}: events");
        let (mut worst, mut first) = (0.0f64, f64::NAN);
        for (x, y) in a.iter().zip(b) {
            assert_eq!((x.kind, x.name, x.to_mode), (y.kind, y.name, y.to_mode), "{name}");
            assert!((x.t - y.t).abs() <= 1e-9 * (1.0 + x.t), "{name}: t {} vs {}", x.t, y.t);
            if let (Some(i), Some(j)) = (&x.impact, &y.impact) {
                let before = diff(&x.q, &y.q).max(diff(&i.u_before, &j.u_before));
                let after = diff(&i.u_after, &j.u_after);
                assert!(
                    after <= 1e-12 + 10.0 * before,
                    "{name} at t = {}: u after differs by {after:e}, the state before by {before:e}",
                    x.t
                );
                if first.is_nan() {
                    first = after;
                }
                worst = worst.max(after);
            }
        }
        assert!(first <= 1e-12, "{name}: the first impact's u after differs by {first:e}");
        eprintln!(
            "{name}: {} events; u after: first impact within {first:.1e}, all within {worst:.1e}",
            a.len()
        );
    };
    let tape = interpreted("bouncing_ball.toml", &model_source("bouncing_ball"));
    let (a, b) = (
        run(&*model("bouncing_ball"), "flight", 5.0, 1e-8, 1e-10),
        run_tape(&tape, "flight", 5.0, 1e-8, 1e-10),
    );
    check("bouncing_ball", &a.events, &b.events);
    let tape = interpreted("rocking_block.toml", &model_source("rocking_block"));
    let (a, b) = (
        run(&*model("rocking_block"), "on_A", 5.0, 1e-8, 1e-10),
        run_tape(&tape, "on_A", 5.0, 1e-8, 1e-10),
    );
    check("rocking_block", &a.events, &b.events);
}

/// `auto` starts in the most constrained declared mode the initial state satisfies: the block
/// tilted on one corner, or flat on both; the ball in the air, or resting on the floor.
#[test]
fn auto_selects_the_starting_mode_from_the_initial_state() {
    let mut b = model("rocking_block");
    assert_eq!(auto(&*b), "on_A");
    set_param(&mut *b, "theta0", 0.0);
    assert_eq!(auto(&*b), "resting");
    let mut ball = model("bouncing_ball");
    assert_eq!(auto(&*ball), "flight");
    set_param(&mut *ball, "h", 0.0);
    assert_eq!(auto(&*ball), "resting");
}

fn auto(model: &dyn DynModel) -> &'static str {
    let sel = model
        .select_mode(
            0.0,
            &InitOptions::default(),
            InitialOverrides::default(),
            defaults::CONDITION_TOL,
            defaults::GAP_TOL,
        )
        .unwrap_or_else(|e| panic!("{e}"));
    model.info().modes[sel.mode].name
}
