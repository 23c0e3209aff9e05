//! The parallelogram linkage with a redundant third crank (`models/parallelogram_redundant.toml`):
//! three distance constraints of rank 2 on three coordinates. Its motion is that of a simple
//! pendulum of length l (period `4 sqrt(l/g) K(sin(θ0/2))`, the coupler never turns), and of the
//! three crank forces only their sum (the pendulum's tension `m v²/l + m g cos θ`) and `f0 = f2`
//! are determined: `H` has rank 2 of 3 columns, null direction `(1, −2, 1)/√6`.

use crate::common::{consistent_initial_values, evaluate_forces, simulate};
use mechgen_models::parallelogram_redundant as linkage;
use mechgen_runtime::{Control, DynModel, EventKind, Method, RunSummary, SimError, SimOptions};

/// Complete elliptic integral of the first kind `K(k)` by the arithmetic–geometric mean.
fn ellip_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - k * k).sqrt());
    for _ in 0..40 {
        (a, b) = ((a + b) / 2.0, (a * b).sqrt());
    }
    std::f64::consts::PI / (2.0 * a)
}

fn output(name: &str) -> usize {
    linkage::INFO
        .outputs
        .iter()
        .position(|o| *o == name)
        .unwrap_or_else(|| panic!("no output {name}"))
}

fn model_with(values: &[(&str, f64)]) -> Box<dyn DynModel> {
    crate::common::model_with("parallelogram_redundant", values)
}

/// What a run saw at its reported states.
#[derive(Default)]
struct Watch {
    e0: Option<f64>,
    /// Largest |E − E0|.
    de: f64,
    /// Largest |φ| and |φ̇|.
    phi: f64,
    w: f64,
    theta_min: f64,
    theta_max: f64,
    /// θ and E at the last reported state.
    theta_last: f64,
    e_last: f64,
}

fn run(model: &dyn DynModel, opts: &SimOptions) -> (Watch, Result<RunSummary, SimError>) {
    let mut out = vec![0.0; linkage::INFO.outputs.len()];
    let (ie, it, ip) = (output("energy"), output("theta"), output("phi_dev"));
    let mut wt = Watch { theta_min: f64::MAX, theta_max: f64::MIN, ..Default::default() };
    let result = simulate(model, opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        let e0 = *wt.e0.get_or_insert(out[ie]);
        wt.de = wt.de.max((out[ie] - e0).abs());
        wt.phi = wt.phi.max(out[ip].abs());
        wt.w = wt.w.max(u[2].abs());
        wt.theta_min = wt.theta_min.min(out[it]);
        wt.theta_max = wt.theta_max.max(out[it]);
        (wt.theta_last, wt.e_last) = (out[it], out[ie]);
        Control::Continue
    });
    (wt, result)
}

/// The defaults start on the linkage, at rest, with no iteration, and with the energy of the
/// closed form `−m g l cos θ0` (7.859 at θ0 = 2.5, m = l = 1).
#[test]
fn starts_on_the_linkage_with_the_pendulum_energy() {
    for theta0 in [1.0f64, 2.5] {
        let model = model_with(&[("theta0", theta0)]);
        let (q, u, report) =
            consistent_initial_values(&*model, 0, 0.0, &Default::default()).unwrap();
        assert_eq!(u, [0.0; 3]);
        assert_eq!(q[2], 0.0);
        assert_eq!((report.position_iterations, report.velocity_iterations), (0, 0));
        let mut out = vec![0.0; linkage::INFO.outputs.len()];
        model.outputs(0.0, &q, &u, &mut out);
        let e = -9.81 * theta0.cos();
        assert!(
            (out[output("energy")] - e).abs() < 1e-12,
            "θ0 = {theta0}: energy {} vs {e}",
            out[output("energy")]
        );
        assert!((out[output("theta")] - theta0).abs() < 1e-14, "θ = {}", out[output("theta")]);
    }
    let mut out = vec![0.0; linkage::INFO.outputs.len()];
    model_with(&[]).outputs(0.0, &[1.0 + 2.5f64.sin(), -2.5f64.cos(), 0.0], &[0.0; 3], &mut out);
    assert!((out[output("energy")] - 7.859).abs() < 5e-4, "{}", out[output("energy")]);
}

/// For amplitudes below π/2 the swing period is the pendulum's, measured between the located
/// crossings of the downward vertical (user event `bottom`, x = d), with energy conserved and the
/// coupler not turning. Generically rank 2 of 3 rows: the redundant crank is carried along.
#[test]
fn period_is_the_pendulums() {
    let (l, g) = (1.0f64, 9.81f64);
    for theta0 in [0.3, 1.0, 1.5] {
        let model = model_with(&[("theta0", theta0)]);
        let t_exact = 4.0 * (l / g).sqrt() * ellip_k((theta0 / 2.0).sin());
        let opts =
            SimOptions { t_end: 2.3 * t_exact, rtol: 1e-12, atol: 1e-12, ..Default::default() };
        let (wt, s) = run(&*model, &opts);
        let s = s.unwrap_or_else(|e| panic!("θ0 = {theta0}: {e}"));
        let crossings: Vec<f64> = s
            .events
            .iter()
            .filter(|e| e.kind == EventKind::User && e.name == "bottom")
            .map(|e| e.t)
            .collect();
        assert!(crossings.len() >= 4, "θ0 = {theta0}: crossings {crossings:?}");
        // Crossings at T/4, 3T/4, 5T/4, …: two periods from the first and the second half swing.
        let p1 = crossings[2] - crossings[0];
        let p2 = crossings[3] - crossings[1];
        let err = ((p1 - t_exact).abs()).max((p2 - t_exact).abs()) / t_exact;
        let e0 = wt.e0.unwrap();
        println!(
            "θ0 = {theta0}: period {p1:.12} / {p2:.12} s, exact {t_exact:.12} s, relative error {err:.1e}; {} steps, \
             |ΔE| = {:.1e} (E0 = {e0:.6}), max |φ| = {:.1e}, max |φ̇| = {:.1e}, θ in [{:.12}, {:.12}], rank {}..{}, \
             max |φ_k| = {:.1e}, max |Gλ − c| = {:.1e}, indeterminate = {}",
            s.steps, wt.de, wt.phi, wt.w, wt.theta_min, wt.theta_max, s.min_rank, s.max_rank,
            s.max_constraint_residual.position, s.max_consistency_residual, s.indeterminate
        );
        assert!(err < 1e-9, "θ0 = {theta0}: period {p1}, {p2} vs exact {t_exact}");
        // Relative to m g l (E0 = −m g l cos θ0 goes to 0 at θ0 = π/2).
        assert!(wt.de < 1e-10 * g * l, "θ0 = {theta0}: energy drift {:e}", wt.de);
        assert!(
            wt.phi < 1e-12 && wt.w < 1e-12,
            "θ0 = {theta0}: the coupler turned: |φ| {:e}, |φ̇| {:e}",
            wt.phi,
            wt.w
        );
        // θ at the accepted steps: within ±θ0, and close to −θ0 at the far turning point.
        assert!(
            wt.theta_max <= theta0 + 1e-9 && wt.theta_min >= -theta0 - 1e-9,
            "θ in [{}, {}]",
            wt.theta_min,
            wt.theta_max
        );
        assert!(wt.theta_min < -theta0 + 1e-2, "θ in [{}, {}]", wt.theta_min, wt.theta_max);
        assert_eq!((s.min_rank, s.max_rank), (2, 2), "three rows of rank 2 throughout");
        assert!(s.events.iter().all(|e| e.kind == EventKind::User), "no release: {:?}", s.events);
        // H has rank 2 of 3 (next test): the crank forces are indeterminate, and the summary says
        // so although none of them has a condition.
        assert!(s.indeterminate && s.unchecked_conditions.is_empty());
    }
}

/// Along the motion (other parameters than the defaults): `H` has 3 columns and rank 2, null
/// direction ±(1, −2, 1)/√6; the crank forces' sum is the pendulum's tension
/// `m v²/l + m g cos θ` and f0 = f2; the minimum-norm solution shares it equally.
#[test]
fn crank_forces_sum_to_the_pendulum_tension() {
    let (m, l, d, j, g, theta0) = (1.7f64, 0.8f64, 0.6f64, 0.05f64, 9.81f64, 1.3f64);
    let model = model_with(&[("m", m), ("l", l), ("d", d), ("J", j), ("theta0", theta0)]);
    let opts = SimOptions {
        t_end: 3.0,
        rtol: 1e-11,
        atol: 1e-11,
        sample: Some(0.05),
        ..Default::default()
    };
    let mut states = Vec::new();
    simulate(&*model, &opts, |t, _, q, u| {
        states.push((t, q.to_vec(), u.to_vec()));
        Control::Continue
    })
    .unwrap();
    let expected_null = [1.0 / 6f64.sqrt(), -2.0 / 6f64.sqrt(), 1.0 / 6f64.sqrt()];
    let (mut worst_sum, mut worst_f02, mut worst_null, mut worst_res) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (t, q, u) in &states {
        let f = evaluate_forces(&*model, 0, *t, q, u).unwrap();
        assert_eq!((f.columns, f.rank, f.determinate), (3, 2, false), "t = {t}");
        assert_eq!(f.null_space.len(), 1, "t = {t}");
        let n = &f.null_space[0];
        let sign = n[0].signum();
        let dn = (0..3).map(|i| (sign * n[i] - expected_null[i]).abs()).fold(0.0, f64::max);
        worst_null = worst_null.max(dn);
        let names: Vec<&str> = f.reactions.iter().map(|r| r.name).collect();
        assert_eq!(names, ["f0", "f1", "f2"]);
        let fk: Vec<f64> = f.reactions.iter().map(|r| r.values[0]).collect();
        let cos_theta = -q[1] / l;
        let tension = m * (u[0] * u[0] + u[1] * u[1]) / l + m * g * cos_theta;
        worst_sum = worst_sum.max((fk[0] + fk[1] + fk[2] - tension).abs() / (m * g));
        worst_f02 = worst_f02.max((fk[0] - fk[2]).abs() / (m * g));
        worst_res = worst_res.max(f.residual_rel);
        // The minimum-norm member of the family (a, T − 2a, a) + c (1, −2, 1): a third each.
        for &fi in &fk {
            assert!(
                (fi - tension / 3.0).abs() < 1e-8 * m * g,
                "t = {t}: {fk:?} vs T/3 = {}",
                tension / 3.0
            );
        }
    }
    println!(
        "crank forces over {} states: |Σf − (m v²/l + m g cos θ)| ≤ {worst_sum:.1e} m g, |f0 − f2| ≤ {worst_f02:.1e} m g, \
         null direction within {worst_null:.1e} of (1, −2, 1)/√6, |H x − A'λ| / |A'λ| ≤ {worst_res:.1e}",
        states.len()
    );
    assert!(worst_sum < 1e-9 && worst_f02 < 1e-9, "sum {worst_sum:e}, f0 − f2 {worst_f02:e}");
    assert!(worst_null < 1e-9, "null direction off by {worst_null:e}");
    assert!(worst_res < 1e-9, "the declared forces do not produce A'λ: {worst_res:e}");
}

/// Released from θ0 = 2.5 the linkage must pass the horizontal, where A drops to rank 1 (the
/// motion is well defined there: the coupler keeps translating). At the command line's default
/// settings the stabilization is `auto`, which projects the accepted states of a redundant mode onto the
/// constraint manifold: the explicit methods swing through for 10 s with the energy conserved to
/// 1e-6 and the coupler not turning. Radau IIA's Newton iteration at the singular configuration
/// turns the coupler (w ≈ 0.1, a direction the constraints hold only to second order there), and
/// the run must then fail with [`SimError::SingularConfiguration`], never go on with the energy
/// gone (before the per-step checks, both methods returned Ok with the energy at 0.3 % of its value).
#[test]
fn swings_through_the_horizontal() {
    let model = model_with(&[("theta0", 2.5)]);
    // Every method first, then the verdict, so that a failing run still reports all.
    let mut failures = Vec::new();
    for method in [Method::Dopri5, Method::Dop853, Method::Radau5] {
        // The command line's default; the library's is `none` (the test below).
        let opts = SimOptions {
            method,
            t_end: 10.0,
            stabilization: mechgen_runtime::Stabilization::Auto,
            ..Default::default()
        };
        let (wt, s) = run(&*model, &opts);
        let e0 = wt.e0.unwrap();
        let s = match s {
            Err(e @ SimError::SingularConfiguration { .. }) if method == Method::Radau5 => {
                println!("{method:?}: fails as it must: {e}");
                continue;
            }
            // Radau IIA too, if it succeeds, must really swing through (checked below).
            Ok(s) => s,
            Err(e) => {
                let msg = format!("{method:?}: {e}; up to there |ΔE| = {:e} (E0 = {e0}), θ in [{}, {}], max |φ| = {:e}", wt.de, wt.theta_min, wt.theta_max, wt.phi);
                println!("{msg}");
                failures.push(msg);
                continue;
            }
        };
        let bottoms: Vec<f64> =
            s.events.iter().filter(|e| e.name == "bottom").map(|e| e.t).collect();
        println!(
            "{method:?}: t = {}, {} steps, {} projections, |ΔE| / E0 = {:e} (E0 = {e0}), θ in [{}, {}], max |φ| = {:e}, rank {}..{}, \
             max |Gλ − c| = {:e} ({:e} backward, {:e} of c), final θ = {}, E = {}, crossings of the bottom at {bottoms:?}",
            s.t, s.steps, s.projections, wt.de / e0, wt.theta_min, wt.theta_max, wt.phi, s.min_rank, s.max_rank,
            s.max_consistency_residual, s.max_consistency_residual_rel, s.max_consistency_residual_rhs_rel, wt.theta_last, wt.e_last
        );
        if s.stopped_early.is_some() || s.t < 10.0 {
            failures.push(format!("{method:?}: stopped at {}", s.t));
        }
        if wt.de.is_nan() || wt.de >= 1e-6 * e0 {
            failures.push(format!("{method:?}: energy drift {:e} relative", wt.de / e0));
        }
        if !(wt.theta_min >= -2.5 - 1e-6 && wt.theta_min < -2.5 + 2e-2) {
            failures.push(format!("{method:?}: min θ = {}", wt.theta_min));
        }
        if wt.phi.is_nan() || wt.phi >= 1e-6 {
            failures.push(format!("{method:?}: |φ| = {}", wt.phi));
        }
        if !s.invariants.iter().all(|i| i.ok) {
            failures.push(format!("{method:?}: invariants {:?}", s.invariants));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// With no stabilization asked for (`none`), the drift near the horizontal is amplified by the
/// nearly dependent rows: the run must fail at the singular configuration (exit 1 in the CLI),
/// not return with the energy gone.
#[test]
fn without_stabilization_the_singular_configuration_is_a_failure_not_a_wrong_answer() {
    use mechgen_runtime::Stabilization;
    let model = model_with(&[("theta0", 2.5)]);
    for method in [Method::Dopri5, Method::Radau5] {
        let opts = SimOptions {
            method,
            t_end: 10.0,
            stabilization: Stabilization::None,
            ..Default::default()
        };
        let (wt, s) = run(&*model, &opts);
        match s {
            Err(e @ SimError::SingularConfiguration { .. }) => println!("{method:?}: {e}"),
            Err(e) => {
                panic!("{method:?}: a failure that does not name the singular configuration: {e}")
            }
            Ok(s) => assert!(
                wt.de < 1e-6 * wt.e0.unwrap(),
                "{method:?}: Ok with |ΔE| = {} at t = {}",
                wt.de,
                s.t
            ),
        }
    }
}
