//! The hand-written sphere (`mechgen_studies::reference::SphereS2`, mode S2) against the generated
//! model of `models/sphere_skew_lines.toml`: every function of the right-hand side, and
//! `ModeRhs::eval`, at random states, to 1e-12 (relative to 1 + the size of the value). Also the
//! functions that a simulation uses (φ, ∂φ/∂q, velocity residuals, H, conditions, gaps, outputs,
//! initial values), and a short simulation. No timing here: speed is measured by `mechgen bench`
//! and `cargo bench -p mechgen-studies --bench rhs`.

use crate::common::Rng;
use mechgen_models::sphere_skew_lines as gen;
use mechgen_runtime::motion::{join_state, ModeRhs};
use mechgen_runtime::nalgebra::{DMatrix, OMatrix, OVector};
use mechgen_runtime::reaction::ReactionOptions;
use mechgen_runtime::{simulate, Control, Model, SimOptions};
use mechgen_studies::reference::SphereS2;

const TOL: f64 = 1e-12;

fn assert_close(what: &str, hand: &[f64], generated: &[f64]) {
    assert_eq!(hand.len(), generated.len(), "{what}: lengths");
    for (i, (x, y)) in hand.iter().zip(generated).enumerate() {
        assert!(
            (x - y).abs() <= TOL * (1.0 + x.abs().max(y.abs())),
            "{what}[{i}]: hand-written {x}, generated {y}"
        );
    }
}

fn s2_generated() -> usize {
    gen::INFO.mode_index("S2").unwrap()
}

/// Random `(t, q, u)` near the initial position of the model file (both contacts well defined).
fn random_state(rng: &mut Rng) -> (f64, OVector<f64, nalgebra_c<3>>, OVector<f64, nalgebra_c<6>>) {
    let t = rng.uniform(0.0, 2.0);
    let q =
        OVector::<f64, nalgebra_c<3>>::from_fn(|i, _| [2.5, 2.0, 1.7][i] + rng.uniform(-0.5, 0.5));
    let u = OVector::<f64, nalgebra_c<6>>::from_fn(|_, _| rng.uniform(-2.0, 2.0));
    (t, q, u)
}

#[allow(non_camel_case_types)]
type nalgebra_c<const N: usize> = mechgen_runtime::nalgebra::Const<N>;

#[test]
fn right_hand_side_functions_equal_the_generated_ones() {
    let (h, g) = (SphereS2::default(), gen::Model::default());
    let mode_g = s2_generated();
    let rows = gen::INFO.modes[mode_g].rows;
    assert_eq!(rows, 5);
    let mut rng = Rng::new(2003);
    for _ in 0..200 {
        let (t, q, u) = random_state(&mut rng);

        let (mut qd_h, mut qd_g) =
            (OVector::<f64, nalgebra_c<3>>::zeros(), OVector::<f64, nalgebra_c<3>>::zeros());
        h.rates(t, &q, &u, &mut qd_h);
        g.rates(t, &q, &u, &mut qd_g);
        assert_close("rates", qd_h.as_slice(), qd_g.as_slice());

        let (mut m_h, mut m_g) = (
            OMatrix::<f64, nalgebra_c<6>, nalgebra_c<6>>::from_element(7.0),
            OMatrix::<f64, nalgebra_c<6>, nalgebra_c<6>>::from_element(7.0),
        );
        h.mass(t, &q, &mut m_h);
        g.mass(t, &q, &mut m_g);
        assert_close("mass", m_h.as_slice(), m_g.as_slice());

        let (mut f_h, mut f_g) = (
            OVector::<f64, nalgebra_c<6>>::from_element(7.0),
            OVector::<f64, nalgebra_c<6>>::from_element(7.0),
        );
        h.force(t, &q, &u, &mut f_h);
        g.force(t, &q, &u, &mut f_g);
        assert_close("force", f_h.as_slice(), f_g.as_slice());

        let mut a_h = OMatrix::<f64, nalgebra_c<5>, nalgebra_c<6>>::from_element(7.0);
        let mut b_h = OVector::<f64, nalgebra_c<5>>::from_element(7.0);
        let mut a_g = OMatrix::<f64, nalgebra_c<8>, nalgebra_c<6>>::from_element(7.0);
        let mut b_g = OVector::<f64, nalgebra_c<8>>::from_element(7.0);
        assert_eq!(h.constraint_accel(0, t, &q, &u, &mut a_h, &mut b_h), 5);
        assert_eq!(g.constraint_accel(mode_g, t, &q, &u, &mut a_g, &mut b_g), 5);
        for i in 0..5 {
            let (rh, rg): (Vec<f64>, Vec<f64>) = (0..6).map(|j| (a_h[(i, j)], a_g[(i, j)])).unzip();
            assert_close(&format!("A row {i}"), &rh, &rg);
        }
        assert_close("b", b_h.as_slice(), &b_g.as_slice()[..5]);
    }
}

/// Both kernels remember `S2_DECISION` after a solve at the consistent initial state, so that
/// both run the solve in the order they expect (and the benchmark compares like with like).
#[test]
fn both_kernels_take_the_expected_decision_at_the_initial_state() {
    use mechgen_runtime::__private::KernelContext;
    use mechgen_runtime::init::consistent_initial_values;
    use mechgen_runtime::InitOptions;
    use mechgen_studies::reference::S2_DECISION;
    let (h, g) = (SphereS2::default(), gen::Model::default());
    let init = consistent_initial_values(&g, s2_generated(), 0.0, &InitOptions::default()).unwrap();
    let (order, rank) = S2_DECISION;
    let (mut udot, mut reaction) = (init.u, init.u);
    let mut ctx = KernelContext::new(ReactionOptions::default());
    g.kernel_accel(s2_generated(), 0.0, &init.q, &init.u, &mut ctx, &mut udot, &mut reaction)
        .unwrap()
        .unwrap();
    assert!(ctx.memory.holds(&order, rank), "generated: {:?}", ctx.memory.decision());
    let mut ctx = KernelContext::new(ReactionOptions::default());
    h.kernel_accel(0, 0.0, &init.q, &init.u, &mut ctx, &mut udot, &mut reaction).unwrap().unwrap();
    assert!(ctx.memory.holds(&order, rank), "hand-written: {:?}", ctx.memory.decision());
}

#[test]
fn mode_rhs_equals_the_generated_one() {
    let (h, g) = (SphereS2::default(), gen::Model::default());
    let mut rhs_h = ModeRhs::new(&h, 0, ReactionOptions::default());
    let mut rhs_g = ModeRhs::new(&g, s2_generated(), ReactionOptions::default());
    let mut rng = Rng::new(7);
    for _ in 0..200 {
        let (t, q, u) = random_state(&mut rng);
        let mut x = OVector::<f64, nalgebra_c<9>>::zeros();
        join_state(&q, &u, &mut x);
        let (mut xd_h, mut xd_g) =
            (OVector::<f64, nalgebra_c<9>>::zeros(), OVector::<f64, nalgebra_c<9>>::zeros());
        rhs_h.eval(t, &x, &mut xd_h).unwrap();
        rhs_g.eval(t, &x, &mut xd_g).unwrap();
        assert_close("ModeRhs::eval", xd_h.as_slice(), xd_g.as_slice());
        assert_close("A'λ", rhs_h.reaction().as_slice(), rhs_g.reaction().as_slice());
    }
}

#[test]
fn simulation_functions_equal_the_generated_ones() {
    let (h, g) = (SphereS2::default(), gen::Model::default());
    let mode_g = s2_generated();
    let mut rng = Rng::new(42);
    for _ in 0..100 {
        let (t, q, u) = random_state(&mut rng);
        let mut p_h = OVector::<f64, nalgebra_c<5>>::zeros();
        let mut p_g = OVector::<f64, nalgebra_c<8>>::zeros();
        assert_eq!(
            h.position_residual(0, t, &q, &mut p_h),
            g.position_residual(mode_g, t, &q, &mut p_g)
        );
        assert_close("phi", &p_h.as_slice()[..2], &p_g.as_slice()[..2]);

        let mut j_h = OMatrix::<f64, nalgebra_c<5>, nalgebra_c<3>>::zeros();
        let mut j_g = OMatrix::<f64, nalgebra_c<8>, nalgebra_c<3>>::zeros();
        assert_eq!(
            h.position_jacobian(0, t, &q, &mut j_h),
            g.position_jacobian(mode_g, t, &q, &mut j_g)
        );
        for i in 0..2 {
            let (rh, rg): (Vec<f64>, Vec<f64>) = (0..3).map(|j| (j_h[(i, j)], j_g[(i, j)])).unzip();
            assert_close(&format!("dphi/dq row {i}"), &rh, &rg);
        }

        assert_eq!(
            h.velocity_residual(0, t, &q, &u, &mut p_h),
            g.velocity_residual(mode_g, t, &q, &u, &mut p_g)
        );
        assert_close("velocity residual", p_h.as_slice(), &p_g.as_slice()[..5]);

        let (mut h_h, mut h_g) = (DMatrix::<f64>::zeros(6, 6), DMatrix::<f64>::zeros(6, 6));
        assert_eq!(
            h.reaction_basis(0, t, &q, &u, &mut h_h),
            g.reaction_basis(mode_g, t, &q, &u, &mut h_g)
        );
        assert_close(
            "H",
            h_h.view((0, 0), (6, 4)).clone_owned().as_slice(),
            h_g.view((0, 0), (6, 4)).clone_owned().as_slice(),
        );

        let x: Vec<f64> = (0..4).map(|_| rng.uniform(-5.0, 5.0)).collect();
        let (mut c_h, mut c_g) = ([0.0; 2], [0.0; 2]);
        assert_eq!(
            h.conditions(0, t, &q, &u, &x, &mut c_h),
            g.conditions(mode_g, t, &q, &u, &x, &mut c_g)
        );
        assert_close("conditions", &c_h, &c_g);

        let (mut gap_h, mut gap_g) = ([0.0; 2], [0.0; 2]);
        h.gaps(t, &q, &mut gap_h);
        g.gaps(t, &q, &mut gap_g);
        assert_close("gaps", &gap_h, &gap_g);

        let (mut o_h, mut o_g) = ([0.0; 5], [0.0; 5]);
        h.outputs(t, &q, &u, &mut o_h);
        g.outputs(t, &q, &u, &mut o_g);
        assert_close("outputs", &o_h, &o_g);

        let (mut u_h, mut u_g) =
            (OVector::<f64, nalgebra_c<6>>::zeros(), OVector::<f64, nalgebra_c<6>>::zeros());
        h.initial_velocities(t, &q, &mut u_h);
        g.initial_velocities(t, &q, &mut u_g);
        assert_close("initial u", u_h.as_slice(), u_g.as_slice());
    }
    let (mut q_h, mut q_g) =
        (OVector::<f64, nalgebra_c<3>>::zeros(), OVector::<f64, nalgebra_c<3>>::zeros());
    h.initial_coordinates(&mut q_h);
    g.initial_coordinates(&mut q_g);
    assert_close("initial q", q_h.as_slice(), q_g.as_slice());
    for i in 0..8 {
        assert_eq!(h.param(i), g.param(i), "parameter {i}");
        assert_eq!(h.info().parameters[i].name, gen::INFO.parameters[i].name);
    }
}

#[test]
fn a_short_simulation_follows_the_generated_one() {
    let (h, g) = (SphereS2::default(), gen::Model::default());
    let opts = SimOptions { t_end: 1.0, ..Default::default() };
    let sh = simulate(&h, &SimOptions { mode: 0, ..opts }, |_, _, _, _| Control::Continue).unwrap();
    let sg =
        simulate(&g, &SimOptions { mode: s2_generated(), ..opts }, |_, _, _, _| Control::Continue)
            .unwrap();
    // Same math, round-off differences only: the trajectories agree far below the tolerances.
    assert_eq!((sh.t, sh.steps, sh.rejected), (sg.t, sg.steps, sg.rejected));
    let xh = sh.q.iter().chain(sh.u.iter());
    for (i, (a, b)) in xh.zip(sg.q.iter().chain(sg.u.iter())).enumerate() {
        assert!((a - b).abs() < 1e-7, "x[{i}]: hand-written {a}, generated {b}");
    }
    assert!(sh.events.is_empty() && sg.events.is_empty());
}
