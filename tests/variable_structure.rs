//! Systems of variable structure (issue 4): physical reactions, unilateral conditions, release
//! events and mode switching, on the seed's sphere and on two problems with known answers.

use mechgen::models::{disk_on_circle, particle_on_circle, sphere_skew_lines as sphere};
use mechgen::runtime::nalgebra::Vector3;
use mechgen::runtime::{evaluate_forces, simulate, Control, EventKind, Model, ModelInfo, SimOptions, Summary};

fn run<M: Model>(model: &M, mode: &str, t_end: f64, tol: f64) -> Summary<M>
where
    mechgen::runtime::nalgebra::DefaultAllocator: mechgen::runtime::ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let opts = SimOptions { mode: model.info().mode_index(mode).unwrap(), t_end, rtol: tol, atol: tol, ..Default::default() };
    simulate(model, &opts, |_, _, _, _| Control::Continue).unwrap_or_else(|e| panic!("{e}"))
}

fn param(info: &ModelInfo, name: &str) -> usize {
    info.parameters.iter().position(|p| p.name == name).unwrap()
}

/// S1: the forces of the two lines are known only up to `k·C1C2` (the paper, after (3.4)).
#[test]
fn s1_reactions_are_indeterminate_along_c1c2() {
    let model = sphere::Model::default();
    let s1 = sphere::INFO.mode_index("S1").unwrap();
    let mut states = Vec::new();
    let opts = SimOptions { mode: s1, t_end: 10.0, rtol: 1e-11, atol: 1e-11, sample: Some(0.5), ..Default::default() };
    let summary = simulate(&model, &opts, |t, _, q, u| {
        states.push((t, *q, *u));
        Control::Continue
    })
    .unwrap();
    assert!(summary.events.is_empty(), "no release can be decided in S1: {:?}", summary.events);
    assert!(summary.indeterminate);
    let beta = std::f64::consts::PI / 6.0;
    let d1 = Vector3::new(beta.cos(), 0.0, beta.sin());
    for (t, q, u) in &states {
        let f = evaluate_forces(&model, s1, *t, q, u).unwrap();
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

/// S2: ρ1·R1 and μ2 along the motion; the contact with line 1 is lost first, and the run goes
/// on with line 2 only.
#[test]
fn s2_loses_line_one_first_and_continues_on_line_two() {
    let model = sphere::Model::default();
    let s = run(&model, "S2", 6.0, 1e-10);
    let first = &s.events[0];
    println!("S2 events: {:?}", s.events.iter().map(|e| (e.t, e.kind, e.name, sphere::INFO.modes[e.to_mode].name, e.q[0])).collect::<Vec<_>>());
    assert_eq!((first.kind, first.name, first.reaction), (EventKind::Release, "line1", Some("R1")));
    let touch2 = sphere::INFO.mode_index("touch2").unwrap();
    assert_eq!(first.to_mode, touch2, "released from line 1: sliding on line 2 only");
    // At the release ρ1·R1 = 0 while μ2 < 0 (line 2 still pushes).
    let q = mechgen::runtime::nalgebra::SVector::<f64, 3>::from_column_slice(&first.q);
    let u = mechgen::runtime::nalgebra::SVector::<f64, 6>::from_column_slice(&first.u);
    let f = evaluate_forces(&model, sphere::INFO.mode_index("S2").unwrap(), first.t, &q, &u).unwrap();
    let rho1_r1 = f.conditions.iter().find(|c| c.reaction == "R1").unwrap().value;
    let mu2 = f.reactions.iter().find(|r| r.name == "mu2").unwrap().values[0];
    assert!(rho1_r1.abs() < 1e-7, "ρ1·R1 at the release: {rho1_r1}");
    assert!(mu2 < 0.0, "μ2 = {mu2}");
    // Then line 2 releases as well (or the run reaches t_end in `touch2`).
    if let Some(second) = s.events.get(1) {
        assert_eq!((second.kind, second.name, second.from_mode), (EventKind::Release, "line2", touch2));
    }
}

/// S4: the contact with line 1 is lost at a larger X than in S2.
#[test]
fn s4_loses_line_one_at_a_larger_x_than_s2() {
    let model = sphere::Model::default();
    let s2 = run(&model, "S2", 6.0, 1e-10);
    let s4 = run(&model, "S4", 6.0, 1e-10);
    let (x2, x4) = (s2.events[0].q[0], s4.events[0].q[0]);
    println!("line 1 lost at X = {x2} (S2, t = {}), X = {x4} (S4, t = {})", s2.events[0].t, s4.events[0].t);
    assert_eq!((s4.events[0].name, s4.events[0].reaction), ("line1", Some("mu1")));
    assert!(x4 > x2, "S4 {x4} vs S2 {x2}");
}

/// Release times converge with the integration tolerance. The root finder locates the crossing
/// of the dense output to 1e-12 relative; what remains is the integrator's global error, which
/// with `rtol = atol = tol` is a small multiple of `tol`: halving the tolerance changes the release
/// time by 0.3–4.0·tol (measured, S2 and S4, tol = 1e-8 … 1e-11), not always by less than `tol`.
#[test]
fn release_times_converge() {
    let model = sphere::Model::default();
    for mode in ["S2", "S4"] {
        for tol in [1e-8, 1e-9, 1e-10, 1e-11] {
            let t1 = run(&model, mode, 5.0, tol).events[0].t;
            let t2 = run(&model, mode, 5.0, tol / 2.0).events[0].t;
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
        let mut model = particle_on_circle::Model::default();
        model.set_param(param(&particle_on_circle::INFO, "v0"), v0);
        let s = run(&model, "sliding", 10.0, 1e-12);
        let e = &s.events[0];
        assert_eq!((e.kind, e.name), (EventKind::Release, "circle"));
        let cos = e.q[1] / e.q[0].hypot(e.q[1]);
        let exact = (2.0 + v0 * v0 / 9.81) / 3.0;
        println!("particle, v0 = {v0}: leaves at cos θ = {cos:.12} (exact {exact:.12}), t = {}", e.t);
        assert!((cos - exact).abs() < 1e-8, "v0 = {v0}: cos θ = {cos}, exact {exact}");
        assert_eq!(model.info().modes[s.final_mode].name, "free");
    }
}

/// A uniform disk rolling without slipping on the outside of a circle leaves it at
/// `cos θ = (4 + 3 v0²/(g (Rc + r)))/7` (4/7 from rest at the top).
#[test]
fn disk_leaves_the_circle_at_cos_four_sevenths() {
    for v0 in [1e-3, 0.5] {
        let mut model = disk_on_circle::Model::default();
        model.set_param(param(&disk_on_circle::INFO, "v0"), v0);
        let s = run(&model, "rolling", 10.0, 1e-12);
        let e = &s.events[0];
        assert_eq!((e.kind, e.name), (EventKind::Release, "circle"));
        let cos = e.q[1] / e.q[0].hypot(e.q[1]);
        let exact = (4.0 + 3.0 * v0 * v0 / (9.81 * 1.2)) / 7.0;
        println!("disk, v0 = {v0}: leaves at cos θ = {cos:.12} (exact {exact:.12}), t = {}", e.t);
        assert!((cos - exact).abs() < 1e-8, "v0 = {v0}: cos θ = {cos}, exact {exact}");
    }
}
