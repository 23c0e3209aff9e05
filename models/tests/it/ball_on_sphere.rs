//! A uniform solid ball rolling without slipping off a fixed sphere (planar motion): it leaves the
//! sphere where the normal force `N = m g cos θ − m v²/(Rs + r)` vanishes, at
//! `cos θ = (10 + 7 v0²/(g (Rs + r)))/17` (derived in `models/ball_on_sphere.toml`).
//!
//! `ball_on_sphere` writes the contact force as a free 3-vector `R` at the contact point, whose z
//! component acts on nothing (a zero column of `H`): the reactions are indeterminate along
//! (0, 0, 1), and today the release is never decided. `ball_on_sphere_split` writes the same force
//! as a normal and a tangential reaction (full rank), and releases.

use crate::common::{evaluate_forces, model, output, set_param, simulate};
use mechgen_runtime::{Control, DynModel, EventKind, SimOptions};

const G: f64 = 9.81;
const RS: f64 = 1.0;
const R: f64 = 0.25;

fn cos_release(v0: f64) -> f64 {
    (10.0 + 7.0 * v0 * v0 / (G * (RS + R))) / 17.0
}

/// Before the release (from v0 = 0.5 at the top, to just before cos θ = cos_release): the normal
/// component of the minimum-norm `R` is the closed form `m g cos θ − m v²/(Rs + r)`, `R_z` is the
/// null direction, the rolling constraint holds and the energy is conserved.
#[test]
fn normal_force_rolling_and_energy_before_the_release() {
    let mut model = model("ball_on_sphere");
    let (m, v0) = (1.0, 0.5);
    set_param(&mut *model, "v0", v0);
    let info = model.info();
    let (ie, ic) = (output(&*model, "energy"), output(&*model, "cos_theta"));
    let c_rel = cos_release(v0);
    let mut out = vec![0.0; info.outputs.len()];
    let mut states = Vec::new();
    let (mut e0, mut de) = (None, 0.0f64);
    let opts = SimOptions {
        t_end: 3.0,
        rtol: 1e-11,
        atol: 1e-12,
        sample: Some(0.002),
        ..Default::default()
    };
    let s = simulate(&*model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        if out[ic] < c_rel + 2e-3 {
            return Control::Stop; // the closed form holds up to the release
        }
        let e = *e0.get_or_insert(out[ie]);
        de = de.max((out[ie] - e).abs());
        states.push((t, q.to_vec(), u.to_vec()));
        Control::Continue
    })
    .unwrap();
    let e0 = e0.unwrap();
    let (mut worst_n, mut worst_roll, mut worst_rz) = (0.0f64, 0.0f64, 0.0f64);
    for (t, q, u) in &states {
        let f = evaluate_forces(&*model, 0, *t, q, u).unwrap();
        assert_eq!((f.columns, f.rank, f.determinate), (3, 2, false), "t = {t}");
        assert_eq!(f.null_space.len(), 1);
        let nz = &f.null_space[0];
        assert!(
            nz[0].abs() < 1e-12 && nz[1].abs() < 1e-12 && (nz[2].abs() - 1.0).abs() < 1e-12,
            "null direction {nz:?}"
        );
        let rv = &f.reactions[0].values;
        assert_eq!((f.reactions[0].name, rv.len()), ("R", 3));
        worst_rz = worst_rz.max(rv[2].abs());
        let rr = q[0].hypot(q[1]);
        let (nx, ny) = (q[0] / rr, q[1] / rr);
        let normal = rv[0] * nx + rv[1] * ny;
        let v2 = u[0] * u[0] + u[1] * u[1];
        let exact = m * G * ny - m * v2 / (RS + R);
        worst_n = worst_n.max((normal - exact).abs() / (m * G));
        // Rolling: v + ω × ρ = 0 with ω × ρ = wz e_z × (−r n) = (r wz ny, −r wz nx).
        worst_roll = worst_roll.max((u[0] + R * u[2] * ny).abs()).max((u[1] - R * u[2] * nx).abs());
        // The condition −ρ·R = r N, evaluated on the minimum-norm R.
        assert!(
            (f.conditions[0].value - R * normal).abs() < 1e-12,
            "condition {} vs r N = {}",
            f.conditions[0].value,
            R * normal
        );
        assert!(f.conditions[0].checkable, "t = {t}: the condition does not depend on R_z");
    }
    let last = states.last().unwrap();
    println!(
        "ball_on_sphere, v0 = {v0}: {} states to t = {:.4} (cos θ = {:.6}, release at {c_rel:.6}): |N − (m g cos θ − m v²/R)| ≤ {worst_n:.1e} m g, \
         |v + ω × ρ| ≤ {worst_roll:.1e}, |R_z| ≤ {worst_rz:.1e}, |ΔE| = {de:.1e} (E0 = {e0:.6}); summary: indeterminate = {}, events {}",
        states.len(),
        last.0,
        last.1[1] / last.1[0].hypot(last.1[1]),
        s.indeterminate,
        s.events.len()
    );
    assert!(
        states.len() > 200 && last.1[1] / last.1[0].hypot(last.1[1]) < c_rel + 4e-3,
        "the run did not get near the release"
    );
    assert!(worst_n < 1e-9, "normal force off by {worst_n:e} m g");
    assert!(worst_roll < 1e-9, "rolling residual {worst_roll:e}");
    assert!(worst_rz < 1e-12, "R_z = {worst_rz:e} (the minimum-norm solution has none)");
    assert!(de < 1e-10 * e0.abs(), "energy drift {de:e}");
    // H is rank-deficient (the summary says so), but the condition does not depend on R_z: it is
    // checked, and the only event the run can have seen before the observer stopped it is the
    // release itself, at the closed form.
    assert!(
        s.indeterminate && s.unchecked_conditions.is_empty(),
        "unchecked: {:?}",
        s.unchecked_conditions
    );
    for e in &s.events {
        let cos = e.q[1] / e.q[0].hypot(e.q[1]);
        assert!(e.kind == EventKind::Release && (cos - c_rel).abs() < 1e-9, "{e:?}");
    }
}

/// Runs `model` (a ball with parameter `v0`) from the top with tight tolerances and returns the
/// cos θ of its first release, or `None` with what the run gave.
fn release_cos(mut model: Box<dyn DynModel>, v0: f64) -> (Option<f64>, String) {
    let info = model.info();
    set_param(&mut *model, "v0", v0);
    let opts = SimOptions { t_end: 4.0, rtol: 1e-12, atol: 1e-12, ..Default::default() };
    let s = simulate(&*model, &opts, |_, _, _, _| Control::Continue)
        .unwrap_or_else(|e| panic!("{}: {e}", info.name));
    let q = s.q.as_slice();
    let what = format!(
        "{}, v0 = {v0}: {} events, indeterminate = {}, final mode {}, final t = {}, final cos θ = {:.6}, |C| − (Rs + r) = {:.1e}",
        info.name,
        s.events.len(),
        s.indeterminate,
        s.final_mode_name,
        s.t,
        q[1] / q[0].hypot(q[1]),
        q[0].hypot(q[1]) - (RS + R)
    );
    let cos = s.events.iter().find(|e| e.kind == EventKind::Release).map(|e| {
        assert_eq!(e.name, "sphere");
        e.q[1] / e.q[0].hypot(e.q[1])
    });
    (cos, what)
}

/// The ball written with the free 3-vector reaction leaves the sphere at the closed form: `H` has
/// rank 2 of 3 (the `z` column is zero), but the condition `dot(rho, R) <= 0` does not depend on
/// `R_z`, so it is checked. (Before conditions were checked on the determined part of `H`, no
/// release was decided for any v0, and the bilateral constraint held the ball on the sphere to
/// t = 4.)
#[test]
fn ball_leaves_the_sphere_at_the_closed_form() {
    // Every v0 first, then the verdict, so that a failing run still reports all three.
    let mut failures = Vec::new();
    for v0 in [0.01, 0.5, 1.0] {
        let exact = cos_release(v0);
        let (cos, what) = release_cos(model("ball_on_sphere"), v0);
        println!("{what}; release at cos θ = {cos:?}, exact {exact:.12}");
        match cos {
            None => failures.push(format!("v0 = {v0}: no release decided ({what})")),
            Some(c) if (c - exact).abs() >= 1e-9 => {
                failures.push(format!("v0 = {v0}: cos θ = {c}, exact {exact}"))
            }
            Some(_) => {}
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The control: normal and tangential reactions (H of full rank) release at the closed form,
/// 10/17 from rest.
#[test]
fn split_ball_leaves_the_sphere_at_the_closed_form() {
    for v0 in [0.01, 0.5, 1.0] {
        let exact = cos_release(v0);
        let (cos, what) = release_cos(model("ball_on_sphere_split"), v0);
        let cos = cos.unwrap_or_else(|| panic!("no release decided: {what}"));
        println!("{what}; release at cos θ = {cos:.12}, exact {exact:.12}, error {:.1e} (10/17 = {:.12})", (cos - exact).abs(), 10.0 / 17.0);
        assert!((cos - exact).abs() < 1e-9, "v0 = {v0}: cos θ = {cos}, exact {exact}");
    }
}

/// The split ball's normal force along the motion is the closed form too, and its H is determinate.
#[test]
fn split_ball_normal_force() {
    let mut model = model("ball_on_sphere_split");
    set_param(&mut *model, "v0", 0.5);
    let c_rel = cos_release(0.5);
    let mut states = Vec::new();
    let opts = SimOptions {
        t_end: 3.0,
        rtol: 1e-11,
        atol: 1e-12,
        sample: Some(0.02),
        switch: false,
        ..Default::default()
    };
    simulate(&*model, &opts, |t, mode, q, u| {
        if mode == 0 && q[1] / q[0].hypot(q[1]) > c_rel {
            states.push((t, q.to_vec(), u.to_vec()));
        }
        Control::Continue
    })
    .unwrap();
    let mut worst = 0.0f64;
    for (t, q, u) in &states {
        let f = evaluate_forces(&*model, 0, *t, q, u).unwrap();
        assert_eq!((f.columns, f.rank, f.determinate), (2, 2, true), "t = {t}");
        let ny = q[1] / q[0].hypot(q[1]);
        let exact = G * ny - (u[0] * u[0] + u[1] * u[1]) / (RS + R);
        worst = worst.max((f.reactions[0].values[0] - exact).abs() / G);
    }
    println!("ball_on_sphere_split: {} states, |N − closed form| ≤ {worst:.1e} m g", states.len());
    assert!(states.len() > 20 && worst < 1e-9, "{} states, {worst:e}", states.len());
}
