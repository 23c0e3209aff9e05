//! The declared `[[invariants]] energy` of the conservative models: the generated `invariants()`
//! equals the model's own `energy` output at random states, and along a run with the default
//! settings (dopri5, rtol 1e-8, atol 1e-10) the tracker's largest deviation stays below the
//! declared tolerance. `-- --nocapture` prints the measured deviations.

use crate::common::{model, simulate, Rng};
use mechgen_models::{knife_edge_heading, models};
use mechgen_runtime::invariants::InvariantCheck;
use mechgen_runtime::nalgebra::DVector;
use mechgen_runtime::{Control, Erased, InvariantReport, SimOptions};

/// The models that declare the energy invariant. Not declared: `moving_support_pendulum`
/// (rheonomic: the support's work changes the energy), `spring_mounted_pendulum` and
/// `stiff_spring_pendulum` (their damper `c` is a run-time parameter the stress suite sets),
/// the unicycles (thrust `F1` and torque `tau` do work), `knife_edge_heading` (a scene without
/// the coordinates the energy reads), `hostile_text` (at rest at its equilibrium: nothing to
/// track).
const CONSERVATIVE: &[&str] = &[
    "pendulum",
    "double_pendulum",
    "double_pendulum_cartesian",
    "four_bar",
    "particle_on_circle",
    "disk_on_circle",
    "sliding_pendulum",
    "rolling_disk",
    "sphere_skew_lines",
    "sphere_s2",
    "knife_edge",
    "coupled_p_form",
    "coupled_rates",
    // Conservative between its impacts, each of which changes the energy by what e says.
    "bouncing_ball",
    // The constraint families (mechgen_codegen::family).
    "pendulums_3",
    "pendulums_40",
    "loop_chain_3",
    "redundant_pendulum_40",
    "side_by_side_pendulums",
];

fn index(names: &[&str], name: &str, model: &str) -> usize {
    names
        .iter()
        .position(|&n| n == name)
        .unwrap_or_else(|| panic!("{model} has no `{name}` among {names:?}"))
}

/// `invariants()[energy]` against `outputs()[energy]` at random states near the initial one, for
/// the compiled model `name` (the model functions by slices, through `dyn DynModel`).
fn same_as_output(name: &str) -> f64 {
    let m = model(name);
    let info = m.info();
    let d = m.dims();
    let (io, ii) = (
        index(info.outputs, "energy", info.name),
        index(&info.invariants.iter().map(|i| i.name).collect::<Vec<_>>(), "energy", info.name),
    );
    let mut q0 = vec![0.0; d.q.0];
    m.initial_coordinates(&mut q0);
    let mut rng = Rng::new(7);
    let mut worst: f64 = 0.0;
    for _ in 0..20 {
        let t = rng.uniform(0.0, 2.0);
        let q: Vec<f64> = (0..d.q.0).map(|i| q0[i] + rng.uniform(-0.5, 0.5)).collect();
        let u: Vec<f64> = (0..d.u.0).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let mut out = vec![0.0; info.outputs.len()];
        let mut inv = vec![f64::NAN; info.invariants.len()];
        m.outputs(t, &q, &u, &mut out);
        m.invariants(t, &q, &u, &mut inv);
        let (a, b) = (inv[ii], out[io]);
        let rel = (a - b).abs() / (1.0 + b.abs());
        assert!(rel <= 1e-14, "{}: invariant {a}, output {b}", info.name);
        worst = worst.max(rel);
    }
    worst
}

#[test]
fn the_energy_invariant_is_the_energy_output() {
    // Each model by the name `same_as_output` finds it by in the registries.
    for name in CONSERVATIVE {
        println!("{name}: largest difference {:.1e}", same_as_output(name));
    }
    // Every other compiled model declares no invariant.
    for info in models().iter().map(|m| m.info) {
        assert_eq!(
            !info.invariants.is_empty(),
            CONSERVATIVE.contains(&info.name),
            "{}: {:?}",
            info.name,
            info.invariants
        );
    }
    assert!(knife_edge_heading::INFO.invariants.is_empty());
}

/// Runs the compiled model `name` in `mode` (default: the model's default mode) to `t_end` with the default settings, tracking the invariants at every
/// accepted step; returns the energy's report.
fn run(name: &str, mode: Option<&str>, t_end: f64) -> InvariantReport {
    let m = model(name);
    let info = m.info();
    let mode = mode.unwrap_or(info.modes[info.default_mode].name);
    let options = SimOptions {
        mode: info.mode_index(mode).unwrap_or_else(|| panic!("{}: no mode {mode}", info.name)),
        t_end,
        ..SimOptions::default()
    };
    // The tracker is generic over `Model`: it evaluates the invariants through `Erased` (the
    // model functions by slices), compiled once whatever the model.
    let erased = Erased(m.clone());
    let mut check = InvariantCheck::new(&erased);
    let mut failed = None;
    // The observer's first call, at the consistent initial state, starts the tracker.
    let summary = simulate(&*m, &options, |t, _mode, q, u| {
        let (q, u) = (DVector::from_column_slice(q), DVector::from_column_slice(u));
        if let Some(i) = check.track(&erased, t, &q, &u) {
            failed.get_or_insert((i, t));
        }
        Control::Continue
    })
    .unwrap_or_else(|e| panic!("{} {mode}: {e}", info.name));
    let report =
        check.report(info).into_iter().find(|r| r.name == "energy").expect("an energy invariant");
    let modes: Vec<&str> = std::iter::once(mode)
        .chain(summary.events.iter().map(|e| info.modes[e.to_mode].name))
        .collect();
    println!(
        "{:26} {mode:3} t = 0..{:<5} {:5} steps, modes {}: {report}; {:.1}x below the tolerance",
        info.name,
        summary.t,
        summary.steps,
        modes.join(" -> "),
        report.tolerance
            / if report.absolute {
                report.max_deviation
            } else {
                report.max_relative_deviation.unwrap_or(f64::INFINITY)
            }
    );
    assert_eq!(summary.t, t_end, "{} {mode}: the run ended early", info.name);
    assert_eq!(failed, None, "{} {mode}: {report}", info.name);
    assert!(report.ok, "{report}");
    report
}

#[test]
fn the_energy_holds_along_the_motion() {
    run("pendulum", None, 10.0);
    run("double_pendulum", None, 10.0);
    run("double_pendulum_cartesian", None, 10.0);
    run("four_bar", None, 1.0);
    run("particle_on_circle", None, 10.0);
    run("disk_on_circle", None, 10.0);
    run("sliding_pendulum", None, 10.0);
    run("rolling_disk", None, 10.0);
    for mode in ["S1", "S2", "S4"] {
        run("sphere_skew_lines", Some(mode), 10.0);
    }
    run("sphere_s2", None, 10.0);
    run("knife_edge", None, 10.0);
    run("coupled_p_form", None, 10.0);
    run("coupled_rates", None, 10.0);
}
