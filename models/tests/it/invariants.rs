//! The declared `[[invariants]] energy` of the conservative models: the generated `invariants()`
//! equals the model's own `energy` output at random states, and along a run with the default
//! settings (dopri5, rtol 1e-8, atol 1e-10) the tracker's largest deviation stays below the
//! declared tolerance. `-- --nocapture` prints the measured deviations.

use crate::common::Rng;
use mechgen_models::{
    bouncing_ball, disk_on_circle, double_pendulum, double_pendulum_cartesian, four_bar,
    knife_edge, knife_edge_heading, models, particle_on_circle, pendulum, rolling_disk,
    sliding_pendulum, sphere_s2, sphere_skew_lines,
};
use mechgen_runtime::invariants::InvariantCheck;
use mechgen_runtime::nalgebra::{DefaultAllocator, OVector, U1};
use mechgen_runtime::{simulate, Control, InvariantReport, Model, ModelAllocator, SimOptions};
use mechgen_test_models::{coupled_p_form, coupled_rates};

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

/// `invariants()[energy]` against `outputs()[energy]` at random states near the initial one.
fn same_as_output<M: Model + Default>() -> f64
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let m = M::default();
    let info = m.info();
    let d = m.dims();
    let (io, ii) = (
        index(info.outputs, "energy", info.name),
        index(&info.invariants.iter().map(|i| i.name).collect::<Vec<_>>(), "energy", info.name),
    );
    let mut q0 = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
    m.initial_coordinates(&mut q0);
    let mut rng = Rng::new(7);
    let mut worst: f64 = 0.0;
    for _ in 0..20 {
        let t = rng.uniform(0.0, 2.0);
        let q =
            OVector::<f64, M::Q>::from_fn_generic(d.q, U1, |i, _| q0[i] + rng.uniform(-0.5, 0.5));
        let u = OVector::<f64, M::U>::from_fn_generic(d.u, U1, |_, _| rng.uniform(-2.0, 2.0));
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

/// A model's name and a check of it returning the largest difference found.
type NamedCheck = (&'static str, fn() -> f64);

#[test]
fn the_energy_invariant_is_the_energy_output() {
    let checks: &[NamedCheck] = &[
        ("pendulum", same_as_output::<pendulum::Model>),
        ("double_pendulum", same_as_output::<double_pendulum::Model>),
        ("double_pendulum_cartesian", same_as_output::<double_pendulum_cartesian::Model>),
        ("four_bar", same_as_output::<four_bar::Model>),
        ("particle_on_circle", same_as_output::<particle_on_circle::Model>),
        ("disk_on_circle", same_as_output::<disk_on_circle::Model>),
        ("sliding_pendulum", same_as_output::<sliding_pendulum::Model>),
        ("rolling_disk", same_as_output::<rolling_disk::Model>),
        ("sphere_skew_lines", same_as_output::<sphere_skew_lines::Model>),
        ("sphere_s2", same_as_output::<sphere_s2::Model>),
        ("knife_edge", same_as_output::<knife_edge::Model>),
        ("coupled_p_form", same_as_output::<coupled_p_form::Model>),
        ("coupled_rates", same_as_output::<coupled_rates::Model>),
        ("bouncing_ball", same_as_output::<bouncing_ball::Model>),
        ("pendulums_3", same_as_output::<mechgen_models::pendulums_3::Model>),
        ("pendulums_40", same_as_output::<mechgen_models::pendulums_40::Model>),
        ("loop_chain_3", same_as_output::<mechgen_models::loop_chain_3::Model>),
        ("redundant_pendulum_40", same_as_output::<mechgen_models::redundant_pendulum_40::Model>),
        ("side_by_side_pendulums", same_as_output::<mechgen_models::side_by_side_pendulums::Model>),
    ];
    assert_eq!(checks.iter().map(|c| c.0).collect::<Vec<_>>(), CONSERVATIVE);
    for (name, check) in checks {
        println!("{name}: largest difference {:.1e}", check());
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

/// Runs `M` in `mode` (default: the model's default mode) to `t_end` with the default settings, tracking the invariants at every
/// accepted step; returns the energy's report.
fn run<M: Model + Default>(mode: Option<&str>, t_end: f64) -> InvariantReport
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let m = M::default();
    let info = m.info();
    let mode = mode.unwrap_or(info.modes[info.default_mode].name);
    let options = SimOptions {
        mode: info.mode_index(mode).unwrap_or_else(|| panic!("{}: no mode {mode}", info.name)),
        t_end,
        ..SimOptions::default()
    };
    let mut check = InvariantCheck::new(&m);
    let mut failed = None;
    // The observer's first call, at the consistent initial state, starts the tracker.
    let summary = simulate(&m, &options, |t, _mode, q, u| {
        if let Some(i) = check.track(&m, t, q, u) {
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
    run::<pendulum::Model>(None, 10.0);
    run::<double_pendulum::Model>(None, 10.0);
    run::<double_pendulum_cartesian::Model>(None, 10.0);
    run::<four_bar::Model>(None, 1.0);
    run::<particle_on_circle::Model>(None, 10.0);
    run::<disk_on_circle::Model>(None, 10.0);
    run::<sliding_pendulum::Model>(None, 10.0);
    run::<rolling_disk::Model>(None, 10.0);
    for mode in ["S1", "S2", "S4"] {
        run::<sphere_skew_lines::Model>(Some(mode), 10.0);
    }
    run::<sphere_s2::Model>(None, 10.0);
    run::<knife_edge::Model>(None, 10.0);
    run::<coupled_p_form::Model>(None, 10.0);
    run::<coupled_rates::Model>(None, 10.0);
}
