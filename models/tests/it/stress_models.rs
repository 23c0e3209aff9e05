//! The models of the stress suite, each checked on its own before the suite relies on it:
//!
//! - `stiff_spring_pendulum` (a stiff test case): `M` and `F` against a hand-written computation,
//!   energy conservation and the rod constraint along a run at `k = 1e4`, the rigid limit
//!   (`k → ∞`: the rigid double pendulum, approached like 1/k);
//! - `double_pendulum_cartesian`: the same motion as `double_pendulum` (angles), energy
//!   conservation, and the invariances the stress report relies on when it sweeps masses and
//!   lengths over 1e-6 … 1e6 (scaling the masses changes nothing; scaling the lengths by `s` and
//!   time by `√s` leaves the angles unchanged);
//! - `four_bar`: a parallelogram linkage driven through its collinear configurations, where the
//!   loop-closure Jacobian drops from rank 2 to rank 1. The runtime does not carry it through on
//!   its branch: with the equilibrated reaction solver (the current one) it passes but switches to
//!   another branch at the first passage; the solver before equilibration stopped there
//!   ("inconsistent constraints", rank 1 of 2); without the rank threshold it switches branch too. Recorded by tests below; the checks it
//!   should pass are in an ignored test.

use crate::common::{consistent_initial_values, model, simulate, Rng};
use mechgen_models::{double_pendulum_cartesian, four_bar, stiff_spring_pendulum};
use mechgen_runtime::nalgebra::{Matrix4, Vector3, Vector4};
use mechgen_runtime::reaction::{ReactionError, ReactionOptions};
use mechgen_runtime::{
    Control, DynModel, InitOptions, ModelInfo, RunSummary, SimError, SimOptions,
};
use std::f64::consts::PI;

fn param(info: &ModelInfo, name: &str) -> usize {
    info.parameters
        .iter()
        .position(|p| p.name == name)
        .unwrap_or_else(|| panic!("{}: no parameter {name}", info.name))
}

fn output(info: &ModelInfo, name: &str) -> usize {
    info.outputs
        .iter()
        .position(|o| *o == name)
        .unwrap_or_else(|| panic!("{}: no output {name}", info.name))
}

/// `a − b` wrapped into `(−π, π]`.
fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    if d > PI {
        d - 2.0 * PI
    } else {
        d
    }
}

// ---------------------------------------------------------------------------------------------
// stiff_spring_pendulum

fn param_set(model: &mut dyn DynModel, values: &[(&str, f64)]) {
    for &(name, v) in values {
        model.set_param(param(model.info(), name), v);
    }
}

/// `M` and `F` at random states (and with changed parameters, up to the stiffest `k` of the
/// suite) against the equations written out by hand.
#[test]
fn stiff_spring_pendulum_mass_and_force_by_hand() {
    let info = &stiff_spring_pendulum::INFO;
    let mut model = model("stiff_spring_pendulum");
    let mut rng = Rng::new(31);
    let mut worst = 0.0f64;
    for &(m1, m2, l2, k, c, g) in &[
        (1.0, 1.0, 0.5, 1e4, 0.0, 9.81),
        (0.3, 2.5, 0.8, 1e6, 30.0, 3.0),
        (1.7, 0.01, 0.2, 1e8, 1e3, 9.81),
    ] {
        for (name, v) in [("m1", m1), ("m2", m2), ("l2", l2), ("k", k), ("c", c), ("g", g)] {
            model.set_param(param(info, name), v);
        }
        for _ in 0..50 {
            let q = Vector4::from_fn(|_, _| rng.uniform(-2.0, 2.0));
            let u = Vector4::from_fn(|_, _| rng.uniform(-3.0, 3.0));
            let (dx, dy) = (q[2] - q[0], q[3] - q[1]);
            let len = (dx * dx + dy * dy).sqrt();
            // Spring and damper along the spring: rate of its length from the relative velocity.
            let rate = (dx * (u[2] - u[0]) + dy * (u[3] - u[1])) / len;
            let tension = k * (len - l2) + c * rate;
            let (fx, fy) = (tension * dx / len, tension * dy / len);
            let fh = Vector4::new(fx, -m1 * g + fy, -fx, -m2 * g - fy);
            let mh = Matrix4::from_diagonal(&Vector4::new(m1, m1, m2, m2));
            let (mut mm, mut f) = (Matrix4::zeros(), Vector4::zeros());
            model.mass(0.0, q.as_slice(), mm.as_mut_slice());
            model.force(0.0, q.as_slice(), u.as_slice(), f.as_mut_slice());
            assert_eq!(mm, mh, "M at q = {q}");
            // Relative to the largest force component: the spring term is k·(L − l2), up to 1e8.
            let scale = fh.amax().max(1.0);
            let d = (f - fh).amax() / scale;
            assert!(d < 1e-14, "F at q = {q}: {f} vs {fh} (relative {d:e})");
            worst = worst.max(d);
            // The outputs: energy and stretch.
            let mut out = [0.0f64; 2];
            model.outputs(0.0, q.as_slice(), u.as_slice(), &mut out);
            let e = 0.5 * m1 * (u[0] * u[0] + u[1] * u[1])
                + 0.5 * m2 * (u[2] * u[2] + u[3] * u[3])
                + m1 * g * q[1]
                + m2 * g * q[3]
                + 0.5 * k * (len - l2).powi(2);
            assert!(
                (out[output(info, "energy")] - e).abs() <= 1e-14 * e.abs().max(1.0),
                "energy {} vs {e}",
                out[output(info, "energy")]
            );
            assert!(
                (out[output(info, "stretch")] - (len - l2)).abs() <= 1e-15 * len.max(1.0),
                "stretch"
            );
        }
    }
    eprintln!("stiff_spring_pendulum: largest |F − F_hand| / max|F_hand| = {worst:e}");
}

/// At `k = 1e4` (spring frequency ≈ 100 rad/s, 60 times the pendulum's): energy is conserved, the
/// rod stays at its length, the spring starts at the stretch `T0 / k` of the slow motion and stays
/// stiff.
#[test]
fn stiff_spring_pendulum_conserves_energy_and_keeps_the_rod() {
    let info = &stiff_spring_pendulum::INFO;
    let model = model("stiff_spring_pendulum");
    let (m1, m2, g, k, l1, theta0) = (1.0, 1.0, 9.81, 1e4, 1.0, 1.0f64);
    // The tension of a rigid rod in the spring's place, at rest at theta0 (the model's T0).
    let t0 = m1 * m2 * g * theta0.cos().powi(2) / (m1 + m2 * theta0.sin().powi(2));
    assert_eq!(model.param(param(info, "k")), k);
    let (ie, is) = (output(info, "energy"), output(info, "stretch"));
    let opts = SimOptions { t_end: 3.0, rtol: 1e-12, atol: 1e-12, ..Default::default() };
    let mut out = [0.0f64; 2];
    let (mut e0, mut de, mut max_stretch, mut min_stretch, mut rod) =
        (None, 0.0f64, f64::MIN, f64::MAX, 0.0f64);
    let s = simulate(&*model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        let e = *e0.get_or_insert(out[ie]);
        de = de.max((out[ie] - e).abs());
        if t == 0.0 {
            assert!(
                (out[is] - t0 / k).abs() < 1e-12,
                "initial stretch {} vs T0 / k = {}",
                out[is],
                t0 / k
            );
        }
        max_stretch = max_stretch.max(out[is]);
        min_stretch = min_stretch.min(out[is]);
        rod = rod.max(((q[0] * q[0] + q[1] * q[1]).sqrt() - l1).abs());
        Control::Continue
    })
    .unwrap();
    let e0 = e0.unwrap();
    eprintln!(
        "stiff_spring_pendulum k = 1e4, 3 s, rtol 1e-12: {} steps ({} rejected); max |ΔE| = {de:e} (E0 = {e0}); \
         stretch in [{min_stretch:e}, {max_stretch:e}] (m2 g / k = {:e}); max |rod residual| = {rod:e} (summary {:e})",
        s.steps,
        s.rejected,
        m2 * g / k,
        s.max_constraint_residual.position
    );
    // The spring forces a fast mode at ≈ 100 rad/s: at least 300 steps over 3 s for any
    // explicit method (accuracy, not stability, sets them at this tolerance).
    assert!(s.steps > 300, "{} steps", s.steps);
    // Measured: 8679 steps, |ΔE| 2.2e-12 (E0 = −15.507), rod residual 2.0e-14, stretch in
    // [9.8e-5, 5.0e-3]. (From the static stretch m2 g / k instead: 10318 steps, |ΔE| 4.8e-11, and
    // the fast mode, excited with an amplitude of 0.83 m2 g / k, compresses the spring to −7.0e-4.)
    assert!(de < 1e-10, "energy drift {de:e}");
    assert!(rod < 1e-12 && s.max_constraint_residual.position < 1e-12, "rod residual {rod:e}");
    // Stiff: the spring stretches by a few m2 g / k (tension up to a few m2 g), never by l2; and
    // started on the slow motion it never goes slack (the fast mode's amplitude stays well below
    // the smallest quasi-static stretch, ≈ 1e-4).
    assert!(
        max_stretch < 10.0 * m2 * g / k && min_stretch > 0.0,
        "stretch [{min_stretch}, {max_stretch}]"
    );
}

/// As `k` grows the spring becomes a rigid rod: the motion tends to that of the rigid double
/// pendulum (`double_pendulum_cartesian` with l2, th1_0 = theta0, th2_0 = 0), the difference
/// shrinking like 1/k; a start off the slow motion would leave a fast oscillation of amplitude
/// ~ m2 g / k instead, which shrinks like 1/k too, so this checks the limit, not the start.
#[test]
fn stiff_spring_pendulum_tends_to_the_rigid_double_pendulum() {
    let opts = SimOptions {
        t_end: 2.0,
        rtol: 1e-11,
        atol: 1e-12,
        sample: Some(0.01),
        ..Default::default()
    };
    let mut rigid = model("double_pendulum_cartesian");
    param_set(
        &mut *rigid,
        &[("m1", 1.0), ("m2", 1.0), ("l1", 1.0), ("l2", 0.5), ("th1_0", 1.0), ("th2_0", 0.0)],
    );
    let (reference, _) = cartesian_states(&*rigid, &opts);
    let mut diffs = Vec::new();
    for k in [1e4, 1e6] {
        let mut model = model("stiff_spring_pendulum");
        param_set(&mut *model, &[("k", k)]);
        let mut qs = Vec::new();
        let s = simulate(&*model, &opts, |t, _, q, _| {
            qs.push((t, Vector4::from_column_slice(q)));
            Control::Continue
        })
        .unwrap();
        assert_eq!(qs.len(), reference.len());
        let d = qs.iter().zip(&reference).map(|((ta, qa), (tb, qb, _))| {
            assert_eq!(ta, tb);
            (qa - qb).amax()
        });
        let d = d.fold(0.0f64, f64::max);
        eprintln!(
            "stiff_spring_pendulum k = {k:e}, 2 s: {} steps; max |q − q_rigid| = {d:e}",
            s.steps
        );
        diffs.push(d);
    }
    // Measured: 2.09e-2 (k = 1e4), 2.07e-4 (k = 1e6): a factor 101 for 100 in k.
    assert!(diffs[0] < 5e-2, "k = 1e4: {:e}", diffs[0]);
    assert!(diffs[1] < diffs[0] / 50.0, "k = 1e6: {:e} vs k = 1e4: {:e}", diffs[1], diffs[0]);
}

// ---------------------------------------------------------------------------------------------
// double_pendulum_cartesian

/// Samples `(t, th1, th2)` of the Cartesian model (outputs) under `opts`.
fn cartesian_angles(model: &dyn DynModel, opts: &SimOptions) -> (Vec<(f64, f64, f64)>, usize) {
    let info = &double_pendulum_cartesian::INFO;
    let (i1, i2) = (output(info, "th1"), output(info, "th2"));
    let mut out = vec![0.0f64; info.outputs.len()];
    let mut v = Vec::new();
    let s = simulate(model, opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        v.push((t, out[i1], out[i2]));
        Control::Continue
    })
    .unwrap_or_else(|e| panic!("double_pendulum_cartesian: {e}"));
    (v, s.steps)
}

/// The same motion as the angle form: the two runs are independent numerical solutions of the
/// same system, so they agree to the integration error.
#[test]
fn double_pendulum_cartesian_moves_like_the_angle_form() {
    let opts = SimOptions {
        t_end: 5.0,
        rtol: 1e-11,
        atol: 1e-11,
        sample: Some(0.01),
        ..Default::default()
    };
    let angles = model("double_pendulum");
    let mut a = Vec::new();
    simulate(&*angles, &opts, |t, _, q, _| {
        a.push((t, q[0], q[1]));
        Control::Continue
    })
    .unwrap();
    let (c, steps) = cartesian_angles(&*model("double_pendulum_cartesian"), &opts);
    assert_eq!(a.len(), c.len());
    assert_eq!(a.len(), 501);
    let mut worst = 0.0f64;
    let mut travel = 0.0f64;
    for ((ta, a1, a2), (tc, c1, c2)) in a.iter().zip(&c) {
        assert_eq!(ta, tc);
        worst = worst.max(angle_diff(*c1, *a1).abs()).max(angle_diff(*c2, *a2).abs());
        travel = travel.max(a1.abs()).max(a2.abs());
    }
    eprintln!("double_pendulum_cartesian vs double_pendulum, 5 s, rtol 1e-11: max |Δθ| = {worst:e} rad ({steps} steps; largest |θ| {travel:.3})");
    assert!(travel > 1.0, "the motion should be large: {travel}");
    // Measured 2.7e-10 rad (the two runs' integration errors); asked for: ≤ 1e-7.
    assert!(worst < 1e-8, "max |Δθ| = {worst:e}");
}

#[test]
fn double_pendulum_cartesian_conserves_energy() {
    let info = &double_pendulum_cartesian::INFO;
    let model = model("double_pendulum_cartesian");
    let ie = output(info, "energy");
    let opts = SimOptions {
        t_end: 20.0,
        rtol: 1e-12,
        atol: 1e-12,
        sample: Some(0.01),
        ..Default::default()
    };
    let mut out = vec![0.0f64; info.outputs.len()];
    let (mut e0, mut de) = (None, 0.0f64);
    let s = simulate(&*model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        let e = *e0.get_or_insert(out[ie]);
        de = de.max((out[ie] - e).abs());
        Control::Continue
    })
    .unwrap();
    let e0 = e0.unwrap();
    // E0 of the angle form: −(m1 + m2) g l1 cos th1_0 − m2 g l2 cos th2_0.
    let e_angles = -(1.5 * 9.81 * 1.2f64.cos()) - 0.5 * 9.81 * 0.7 * (-0.4f64).cos();
    eprintln!(
        "double_pendulum_cartesian, 20 s, rtol 1e-12: max |ΔE| = {de:e} (E0 = {e0}), max |φ| = {:e}, max |φ̇| = {:e}",
        s.max_constraint_residual.position, s.max_constraint_residual.velocity
    );
    assert!((e0 - e_angles).abs() < 1e-13, "E0 = {e0} vs {e_angles}");
    // Measured: |ΔE| 7.4e-10, |φ| 5.0e-11, |φ̇| 5.8e-12.
    assert!(de < 5e-9, "energy drift {de:e}");
    assert!(
        s.max_constraint_residual.position < 1e-9 && s.max_constraint_residual.velocity < 1e-9,
        "{:?}",
        s.max_constraint_residual
    );
}

/// A sampled state `(t, q, u)` of a model with four coordinates and velocities.
type State4 = (f64, Vector4<f64>, Vector4<f64>);

/// Sampled `(t, q, u)` of the Cartesian model, and its step count.
fn cartesian_states(model: &dyn DynModel, opts: &SimOptions) -> (Vec<State4>, usize) {
    let mut v = Vec::new();
    let s = simulate(model, opts, |t, _, q, u| {
        v.push((t, Vector4::from_column_slice(q), Vector4::from_column_slice(u)));
        Control::Continue
    })
    .unwrap_or_else(|e| panic!("double_pendulum_cartesian: {e}"));
    (v, s.steps)
}

/// Scaling every mass by `s` multiplies `M`, `F` and the reaction by `s`: the motion is the same.
#[test]
fn double_pendulum_cartesian_mass_scaling_leaves_the_motion_unchanged() {
    let info = &double_pendulum_cartesian::INFO;
    let opts = SimOptions {
        t_end: 5.0,
        rtol: 1e-11,
        atol: 1e-11,
        sample: Some(0.01),
        ..Default::default()
    };
    let (base, base_steps) = cartesian_states(&*model("double_pendulum_cartesian"), &opts);
    let vmax = base.iter().fold(0.0f64, |m, (_, _, u)| m.max(u.amax()));
    for s in [1e-6, 1e6] {
        let mut model = model("double_pendulum_cartesian");
        model.set_param(param(info, "m1"), 1.0 * s);
        model.set_param(param(info, "m2"), 0.5 * s);
        let (run, steps) = cartesian_states(&*model, &opts);
        assert_eq!(run.len(), base.len());
        let (mut dq, mut du) = (0.0f64, 0.0f64);
        for ((tb, qb, ub), (t, q, u)) in base.iter().zip(&run) {
            assert_eq!(tb, t);
            dq = dq.max((q - qb).amax());
            du = du.max((u - ub).amax());
        }
        // Lengths are 1 (l1) and 0.7 (l2): |Δq| is relative to the length scale, |Δu| to the
        // largest speed.
        let (rq, ru) = (dq / 1.0, du / vmax);
        eprintln!("double_pendulum_cartesian masses × {s:e}: {steps} steps (unscaled {base_steps}); max |Δq|/l1 = {rq:e}, max |Δu|/max|u| = {ru:e}");
        // Measured: the same 1271 steps, |Δq|/l1 ≤ 9.9e-14, |Δu|/max|u| ≤ 2.1e-13 (round-off).
        assert!(rq < 1e-11 && ru < 1e-11, "masses × {s:e}: {rq:e}, {ru:e}");
    }
}

/// Scaling every length by `s` (positions by `s`, velocities by `√s`) and time by `√s` leaves the
/// angles unchanged: `th(t √s)` of the scaled system equals `th(t)` of the unscaled one. With
/// `atol = 0` (pure relative error control) the integrator's error norm is invariant too, so the
/// scaled runs take the same steps (in scaled time) and differ only by round-off; the initial step
/// is given (scaled), as Hairer's heuristic divides by `atol + rtol·|x|`, which is 0 for the
/// velocities at rest.
#[test]
fn double_pendulum_cartesian_length_scaling_leaves_the_angles_unchanged() {
    let info = &double_pendulum_cartesian::INFO;
    let run = |s: f64| {
        let mut model = model("double_pendulum_cartesian");
        model.set_param(param(info, "l1"), 1.0 * s);
        model.set_param(param(info, "l2"), 0.7 * s);
        let ts = s.sqrt();
        let opts = SimOptions {
            t_end: 5.0 * ts,
            rtol: 1e-11,
            atol: 0.0,
            dt: Some(1e-3 * ts),
            sample: Some(0.01 * ts),
            init: InitOptions {
                position_tol: 1e-10 * s,
                velocity_tol: 1e-10 * ts,
                ..Default::default()
            },
            ..Default::default()
        };
        cartesian_angles(&*model, &opts)
    };
    let (base, base_steps) = run(1.0);
    assert_eq!(base.len(), 501);
    for s in [1e-6, 1e6] {
        let (scaled, steps) = run(s);
        assert_eq!(scaled.len(), base.len(), "lengths × {s:e}: samples");
        let (mut worst, mut dt) = (0.0f64, 0.0f64);
        for ((tb, b1, b2), (t, c1, c2)) in base.iter().zip(&scaled) {
            dt = dt.max((t / s.sqrt() - tb).abs());
            worst = worst.max(angle_diff(*c1, *b1).abs()).max(angle_diff(*c2, *b2).abs());
        }
        eprintln!("double_pendulum_cartesian lengths × {s:e}, time × {:e}: {steps} steps (unscaled {base_steps}); max |Δθ| = {worst:e} rad", s.sqrt());
        assert!(dt < 1e-12, "sample times");
        // Measured: the same 1698 steps, max |Δθ| 3.2e-13 (s = 1e-6), 1.4e-13 (s = 1e6).
        assert!(worst < 1e-11, "lengths × {s:e}: max |Δθ| = {worst:e}");
    }
}

// ---------------------------------------------------------------------------------------------
// four_bar

/// What a run of the four-bar linkage showed.
struct FourBarRun {
    /// Accepted steps across which `th1` crossed a multiple of π (a collinear configuration).
    passages: usize,
    /// Smallest `gram_det = det(J J')` at an accepted state, and `th1` there.
    min_gram: f64,
    th1_at_min_gram: f64,
    /// `max |E − E0|`, and `E0`.
    de: f64,
    e0: f64,
    /// Largest distance from the parallelogram branch, `max(|th2|, |th3 − th1|)` (angles wrapped),
    /// and the largest `|w2|`, `|w3 − w1|` (zero on the branch).
    off_branch: f64,
    off_branch_velocity: f64,
    /// The first accepted state with `max(|w2|, |w3 − w1|) > 1e-2`: `(t, th1, gram_det)`.
    departure: Option<(f64, f64, f64)>,
    /// The last accepted `(t, q, u)`.
    last: (f64, Vector3<f64>, Vector3<f64>),
}

fn run_four_bar(
    w0: f64,
    t_end: f64,
    rtol: f64,
    reaction: ReactionOptions,
) -> (FourBarRun, Result<RunSummary, SimError>) {
    let info = &four_bar::INFO;
    let mut model = model("four_bar");
    model.set_param(param(info, "w0"), w0);
    let (ie, ig) = (output(info, "energy"), output(info, "gram_det"));
    let opts = SimOptions { t_end, rtol, atol: rtol * 1e-2, reaction, ..Default::default() };
    let mut out = vec![0.0f64; info.outputs.len()];
    let mut r = FourBarRun {
        passages: 0,
        min_gram: f64::INFINITY,
        th1_at_min_gram: f64::NAN,
        de: 0.0,
        e0: f64::NAN,
        off_branch: 0.0,
        off_branch_velocity: 0.0,
        departure: None,
        last: (0.0, Vector3::zeros(), Vector3::zeros()),
    };
    let mut first = true;
    let result = simulate(&*model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        if first {
            r.e0 = out[ie];
            first = false;
        } else if (r.last.1[0] / PI).floor() != (q[0] / PI).floor() {
            r.passages += 1;
        }
        r.de = r.de.max((out[ie] - r.e0).abs());
        if out[ig] < r.min_gram {
            r.min_gram = out[ig];
            r.th1_at_min_gram = q[0];
        }
        r.off_branch =
            r.off_branch.max(angle_diff(q[1], 0.0).abs()).max(angle_diff(q[2], q[0]).abs());
        r.off_branch_velocity = r.off_branch_velocity.max(u[1].abs()).max((u[2] - u[0]).abs());
        if r.departure.is_none() && r.off_branch_velocity > 1e-2 {
            r.departure = Some((t, q[0], out[ig]));
        }
        r.last = (t, Vector3::from_column_slice(q), Vector3::from_column_slice(u));
        Control::Continue
    });
    (r, result)
}

/// On the parallelogram branch the linkage has one degree of freedom, crank and rocker turning
/// together: `T = (ma a²/3 + mc c²/3 + mb a²) w²/2`, `V = g (ma a/2 + mb a + mc c/2) sin th1`.
/// The defaults start on it, consistent; the energy decides whether the crank turns over.
#[test]
fn four_bar_starts_on_the_parallelogram_branch() {
    let info = &four_bar::INFO;
    let mut model = model("four_bar");
    let (th, w0) = (1.0f64, 6.0);
    model.set_param(param(info, "w0"), w0);
    let (q0, u0, report) =
        consistent_initial_values(&*model, 0, 0.0, &InitOptions::default()).unwrap();
    assert_eq!(q0, [th, 0.0, th]);
    assert_eq!(u0, [w0, 0.0, w0]);
    assert_eq!((report.position_iterations, report.velocity_iterations), (0, 0));
    let mut out = vec![0.0f64; info.outputs.len()];
    model.outputs(0.0, &q0, &u0, &mut out);
    let (inertia, k) = (1.0 / 3.0 + 1.0 / 3.0 + 1.0, 0.5 + 1.0 + 0.5);
    let e = inertia * w0 * w0 / 2.0 + 9.81 * k * th.sin();
    assert!(
        (out[output(info, "energy")] - e).abs() < 1e-12,
        "energy {} vs {e}",
        out[output(info, "energy")]
    );
    // Full turns: the kinetic energy left at the top (th1 = π/2) is positive, for w0 = 6 and
    // for the default w0 = 2.1.
    for w in [w0, 2.1] {
        assert!(inertia * w * w / 2.0 > 9.81 * k * (1.0 - th.sin()), "w0 = {w} does not turn over");
    }
    assert!(inertia * 1.9f64.powi(2) / 2.0 < 9.81 * k * (1.0 - th.sin()), "1.9 rad/s does not");
    // gram_det against J J' formed here, J = [[−a s1, −b s2, c s3], [a c1, b c2, −c c3]]; on the
    // branch (th2 = 0, th3 = th1 = θ) it is 2 a² b² sin²θ = 8 sin²θ.
    for &theta in &[0.0, 1e-3, 0.5, 1.0, PI / 2.0, PI - 1e-3, PI] {
        let q = [theta, 0.0, theta];
        model.outputs(0.0, &q, &u0, &mut out);
        let (s, c) = (theta.sin(), theta.cos());
        let j = [[-s, 0.0, s], [c, 2.0, -c]];
        let g11: f64 = j[0].iter().map(|x| x * x).sum();
        let g22: f64 = j[1].iter().map(|x| x * x).sum();
        let g12: f64 = j[0].iter().zip(&j[1]).map(|(x, y)| x * y).sum();
        let det = g11 * g22 - g12 * g12;
        let got = out[output(info, "gram_det")];
        assert!(
            (got - det).abs() < 1e-12 && (got - 8.0 * s * s).abs() < 1e-12,
            "gram_det at θ = {theta}: {got} vs {det}, 8 sin²θ"
        );
    }
    model.outputs(0.0, &[PI, 0.0, PI], &u0, &mut out);
    assert!(
        out[output(info, "gram_det")].abs() < 1e-28,
        "rank 1 at the folded collinear configuration"
    );
}

/// The checks the four-bar linkage should pass: through at least four collinear passages the
/// energy is conserved, the constraints hold, the motion stays on the parallelogram branch and
/// the run does not fail. It does not pass with the runtime as it is (see
/// `four_bar_leaves_the_parallelogram_branch_or_stops_at_the_first_collinear_passage`): run with
/// `--ignored`.
#[test]
#[ignore = "the runtime does not carry the linkage through on its branch: it stops at the first collinear passage \
            ('inconsistent constraints', rank 1 of 2) or turns onto another branch there (see \
            four_bar_leaves_the_parallelogram_branch_or_stops_at_the_first_collinear_passage)"]
fn four_bar_is_driven_through_the_collinear_configurations() {
    let (r, result) = run_four_bar(6.0, 4.0, 1e-10, ReactionOptions::default());
    let s = result.unwrap_or_else(|e| panic!("four_bar failed after {} passages: {e}", r.passages));
    eprintln!(
        "four_bar: {} passages, min gram_det {:e} (th1 = {}), max |ΔE| = {:e} (E0 = {}), off branch {:e} / {:e}, \
         rank {}..{}, max |Gλ − c| = {:e} ({:e} relative), max |φ| = {:e}",
        r.passages,
        r.min_gram,
        r.th1_at_min_gram,
        r.de,
        r.e0,
        r.off_branch,
        r.off_branch_velocity,
        s.min_rank,
        s.max_rank,
        s.max_consistency_residual,
        s.max_consistency_residual_rel,
        s.max_constraint_residual.position
    );
    assert!(r.passages >= 4, "{} passages", r.passages);
    assert!(r.min_gram < 1e-3, "min gram_det {}", r.min_gram);
    assert!(r.de < 1e-7 * r.e0, "energy drift {:e}", r.de);
    assert!(s.max_constraint_residual.position < 1e-8, "{:?}", s.max_constraint_residual);
    assert!(r.off_branch < 1e-6, "left the parallelogram branch: {:e}", r.off_branch);
}

/// What the runtime does at the collinear configuration with its default options (`w0 = 6`,
/// `rtol = 1e-10`, `atol = 1e-12`, 4 s), recorded so that a change shows. In both behaviours seen
/// so far the motion does not get through on the parallelogram branch:
///
/// (a) with the reaction solver before the equilibration of `G` (commit 2581249) the run **stops** at the first passage
/// (th1 → π, t ≈ 0.3473 s), at an accepted step 4e-7 rad short of π:
/// `inconsistent constraints: |G λ − c| = 6.1e-3 (9.7e-4 relative to |c|), rank 1 of 2 rows at
/// t = 0.34727435687617 in mode 'closed', q = {th1 = 3.141592252721454, th2 = 1.095e-11,
/// th3 = 3.141592252699543}, u = {w1 = 7.47091917990299, w2 = 2.04e-4, w3 = 7.470510926325243}`.
/// `gram_det` there is 1.3e-12 (8 sin²th1 on the branch): the rank decision (`rank_tol_rel =
/// 1e-12` on the pivots of `G`: rows independent to less than ~1e-6) declares rank 1, so
/// `min_rank` does drop to 1 on an accepted step — the one that stops the run — and the dropped
/// row's part of `c` is not small (~1e-3 relative, against the allowed `1e3 · rtol = 1e-7`).
/// The same at `rtol = 1e-12` (w2 = 1.4e-4 there).
///
/// (b) with the current reaction solver (equilibrated `G`, rank decisions revisited,
/// backward-error consistency test) the run
/// **completes** 5 passages with rank 2 on every accepted step (max |Gλ − c| 1.5e-7,
/// backward error 2.4e-16, max |φ| 1.2e-9) but leaves the parallelogram branch at the first
/// passage and ends on another one (max |th3 − th1| 3.14), energy conserved only to 3.2e-4
/// (E0 = 46.5).
///
/// Common to both, and the cause: up to the first passage the energy is conserved (1.6e-9) and
/// the *position* stays on the branch (|th2|, |th3 − th1| ≤ 2e-11), but the *velocity* leaves it
/// on the approach: `w2 = 2e-4`, `w3 − w1 = −4e-4` at 4e-7 rad from π. That is the
/// velocity-constraint residual (≈ 1.6e-10, the integration error) divided by the distance δ to
/// the singular point: near the collinear configuration the first loop-closure row constrains the
/// transverse velocity only with weight ~δ, so a residual r allows a transverse velocity r/δ,
/// unbounded as δ → 0, and the run either stops (a) or turns onto the other branch (b).
#[test]
fn four_bar_leaves_the_parallelogram_branch_or_stops_at_the_first_collinear_passage() {
    let (r, result) = run_four_bar(6.0, 4.0, 1e-10, ReactionOptions::default());
    eprintln!(
        "four_bar, default options, rtol 1e-10: {} passages, min gram_det {:e} (th1 = {}), max |ΔE| = {:e} (E0 = {}), \
         off branch {:e} (position) {:e} (velocity), velocity left the branch at {:?} (t, th1, gram_det)",
        r.passages, r.min_gram, r.th1_at_min_gram, r.de, r.e0, r.off_branch, r.off_branch_velocity, r.departure
    );
    assert!(
        r.min_gram < 1e-10,
        "min gram_det {:e}: the run did not get near the collinear configuration",
        r.min_gram
    );
    match &result {
        Err(err) => {
            // (a): stops at the first passage, rank 1.
            eprintln!("  (a) stopped: {err}");
            let SimError::Reaction {
                error: ReactionError::Inconsistent { relative, rank, rows, .. },
                at,
            } = err
            else {
                panic!("expected an inconsistent reaction, got: {err}");
            };
            assert_eq!((*rank, *rows), (1, 2), "{err}");
            assert!(*relative > 1e3 * 1e-10, "{err}");
            let th1 = at.q.iter().find(|(n, _)| n == "th1").unwrap().1;
            assert!(
                r.passages == 0 && at.t < 0.5 && (th1 - PI).abs() < 1e-5,
                "stopped at t = {}, th1 = {th1}",
                at.t
            );
            // Energy and position fine up to there; the velocity off the branch by far more than rtol.
            assert!(r.de < 1e-8 * r.e0, "energy drift {:e}", r.de);
            assert!(r.off_branch < 1e-9, "position off the branch {:e}", r.off_branch);
            assert!(
                r.off_branch_velocity > 1e-6,
                "velocity off the branch only {:e}",
                r.off_branch_velocity
            );
        }
        Ok(s) => {
            // (b): runs through, on another branch after the first passage.
            eprintln!(
                "  (b) completed: rank {}..{}, max |Gλ − c| = {:e} ({:e} relative), max |φ| = {:e}",
                s.min_rank,
                s.max_rank,
                s.max_consistency_residual,
                s.max_consistency_residual_rel,
                s.max_constraint_residual.position
            );
            assert!(r.passages >= 4, "{} passages", r.passages);
            let Some((t, th1, _)) = r.departure else {
                panic!(
                    "four_bar now stays on the parallelogram branch through {} passages (off {:e}, |ΔE| {:e}): the runtime's \
                     behaviour changed; enable four_bar_is_driven_through_the_collinear_configurations and update this test",
                    r.passages, r.off_branch, r.de
                );
            };
            assert!(t < 0.5 && (th1 - PI).abs() < 1e-2, "left the branch at t = {t}, th1 = {th1}");
            assert!(r.off_branch > 0.1, "off branch {:e}", r.off_branch);
        }
    }
}

/// With `rank_tol_rel = 0` (rank decided by the factorization alone) the same run (`w0 = 6`,
/// `rtol = 1e-10`, 4 s) does not fail: 5 passages, `min_rank = max_rank = 2` on every accepted
/// step, max |φ| 1.2e-9; but at the first passage the motion leaves the parallelogram branch
/// (`max(|w2|, |w3 − w1|)` > 1e-2 first at th1 ≈ π − 8e-7) and ends on another one (th2 ≈ 0.78,
/// th3 ≈ 1.24 at th1 ≈ 5.81 at t = 4). Measured with the reaction solver before equilibration:
/// 4444 steps, largest `|G λ − c|` 1.4e-6 (3.4e-8 relative to |c|), |ΔE| 2.8e-4 (E0 = 46.5); with
/// the current one: 4358 steps, 1.5e-7 (backward error 2.4e-16), |ΔE| 3.2e-4 — the same
/// run as (b) of the test above. With the solver before equilibration, at `rtol = 1e-12`, it stops
/// at the first passage instead: "inconsistent constraints ... 1.2e-8 relative ..., rank 2 of 2
/// rows" (the residual of solving with the near-singular `G`, relative to |c|, exceeds
/// `1e3 · rtol`). Looser tolerances with the default threshold (the CLI's default `rtol = 1e-8`,
/// and 1e-6) ran through with that solver too, no accepted step happening to land within ~1e-6
/// rad of th1 = π, and switched branch as well (|ΔE| 5e-3 and 9e-2).
#[test]
fn four_bar_without_a_rank_threshold_leaves_the_parallelogram_branch() {
    let reaction = ReactionOptions { rank_tol_rel: 0.0, ..Default::default() };
    let (r, result) = run_four_bar(6.0, 4.0, 1e-10, reaction);
    let s = result.unwrap_or_else(|e| {
        panic!("four_bar with rank_tol_rel = 0 failed after {} passages: {e}", r.passages)
    });
    eprintln!(
        "four_bar, rank_tol_rel = 0, rtol 1e-10: {} passages, {} steps, rank {}..{}, max |Gλ − c| = {:e} ({:e} relative), \
         max |φ| = {:e}, max |ΔE| = {:e} (E0 = {}), min gram_det {:e} (th1 = {}), left the branch at {:?} (t, th1, gram_det), \
         off branch {:e} / {:e}; final q = {:?}",
        r.passages,
        s.steps,
        s.min_rank,
        s.max_rank,
        s.max_consistency_residual,
        s.max_consistency_residual_rel,
        s.max_constraint_residual.position,
        r.de,
        r.e0,
        r.min_gram,
        r.th1_at_min_gram,
        r.departure,
        r.off_branch,
        r.off_branch_velocity,
        r.last.1.as_slice()
    );
    assert!(r.passages >= 4, "{} passages", r.passages);
    assert_eq!((s.min_rank, s.max_rank), (2, 2));
    assert!(s.max_constraint_residual.position < 1e-8, "{:?}", s.max_constraint_residual);
    assert!(r.de < 1e-3 * r.e0, "energy drift {:e}", r.de);
    // It leaves the branch, and it does so at the first collinear passage.
    let (t, th1, _) =
        r.departure.expect("the motion stays on the parallelogram branch: update this test");
    assert!(t < 0.5 && (th1 - PI).abs() < 1e-2, "left the branch at t = {t}, th1 = {th1}");
    assert!(r.off_branch > 0.1, "off branch {:e}", r.off_branch);
}
