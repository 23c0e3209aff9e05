//! The seed paper's example (docs/validation.md, "The seed's sphere"): a heavy sphere on two skew lines, in modes S1, S2, S4.

use crate::common::{consistent_initial_values, evaluate_reaction, model, simulate};
use mechgen_models::sphere_skew_lines as sphere;
use mechgen_runtime::nalgebra::{DMatrix, DVector, SVector, SymmetricEigen};
use mechgen_runtime::reaction::{ReactionMethod, ReactionOptions};
use mechgen_runtime::{Control, DynModel, SimOptions};

/// The sphere, compiled, through the registry.
fn sphere() -> Box<dyn DynModel> {
    model("sphere_skew_lines")
}

/// Indices of the model's outputs.
fn output(name: &str) -> usize {
    sphere::INFO.outputs.iter().position(|&o| o == name).unwrap()
}

fn mode(name: &str) -> usize {
    sphere::INFO.mode_index(name).unwrap()
}

/// A state along the motion: (t, q, u).
type State = (f64, Vec<f64>, Vec<f64>);

struct Run {
    states: Vec<State>,
    /// (t, X, full state) where `vX` changes sign, located on the dense samples.
    turns: Vec<(f64, f64, Vec<f64>)>,
    max_energy_error_rel: f64,
    summary_position: f64,
    summary_velocity: f64,
    min_rank: usize,
    max_rank: usize,
}

fn run(mode_name: &str, t_end: f64, tol: f64, sample: f64) -> Run {
    let model = sphere();
    // In one mode: a release stops the run (tests/variable_structure.rs follows the switches).
    let opts = SimOptions {
        mode: mode(mode_name),
        t_end,
        rtol: tol,
        atol: tol,
        sample: Some(sample),
        switch: false,
        ..Default::default()
    };
    let mut out = vec![0.0; sphere::INFO.outputs.len()];
    let mut states: Vec<State> = Vec::new();
    let mut e0 = None;
    let mut max_err: f64 = 0.0;
    let s = simulate(&*model, &opts, |t, _, q, u| {
        model.outputs(t, q, u, &mut out);
        let e = out[output("energy")];
        let e0 = *e0.get_or_insert(e);
        max_err = max_err.max(((e - e0) / e0).abs());
        states.push((t, q.to_vec(), u.to_vec()));
        Control::Continue
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let mut turns = Vec::new();
    for w in states.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if a.2[0] != 0.0 && a.2[0].signum() != b.2[0].signum() {
            // Linear interpolation of the crossing of vX = 0 between two fine samples.
            let f = a.2[0] / (a.2[0] - b.2[0]);
            let x = a.1[0] + f * (b.1[0] - a.1[0]);
            let full: Vec<f64> =
                a.1.iter()
                    .chain(&a.2)
                    .zip(b.1.iter().chain(&b.2))
                    .map(|(p, q)| p + f * (q - p))
                    .collect();
            turns.push((a.0 + f * (b.0 - a.0), x, full));
        }
    }
    Run {
        states,
        turns,
        max_energy_error_rel: max_err,
        summary_position: s.max_constraint_residual.position,
        summary_velocity: s.max_constraint_residual.velocity,
        min_rank: s.min_rank,
        max_rank: s.max_rank,
    }
}

#[test]
fn initial_state_is_the_papers() {
    let model = sphere();
    let (q, u, report) =
        consistent_initial_values(&*model, mode("S1"), 0.0, &Default::default()).unwrap();
    assert_eq!(q[0], 2.5);
    // On top of both lines: the solution with the larger Z.
    assert!((q[1] - 1.985238360653).abs() < 1e-9 && (q[2] - 1.723443882263).abs() < 1e-9, "{q:?}");
    let mut out = vec![0.0; sphere::INFO.outputs.len()];
    model.outputs(0.0, &q, &u, &mut out);
    assert!((out[output("omega_c1c2")] + 1.55).abs() < 1e-12, "ω0 = −1.55 along e12");
    assert!(out[output("v_c1")] < 1e-12, "no slip at C1");
    // ω0 lies along e12, which points (mostly) along +y, "in the direction OO'".
    let w = [u[3], u[4], u[5]];
    assert!(w[1] < 0.0 && w[1].abs() > w[0].abs() && w[1].abs() > w[2].abs());
    assert!(
        report.velocity_change < 1e-12,
        "the paper's velocities already satisfy S1: {}",
        report.velocity_change
    );
}

/// S1 (8 equations, rank 5) at tight tolerance: energy, constraint residuals, periodicity and
/// the turning points the paper describes (near X = 0 and near X = −0.89).
#[test]
fn s1_conserves_energy_and_is_periodic() {
    let r = run("S1", 40.0, 1e-13, 1e-3);
    println!(
        "S1 over 40 s at rtol = atol = 1e-13: energy error {:.1e} relative, position residual {:.1e}, velocity residual {:.1e}",
        r.max_energy_error_rel, r.summary_position, r.summary_velocity
    );
    assert_eq!((r.min_rank, r.max_rank), (5, 5));
    assert!(r.max_energy_error_rel < 1e-9, "energy error {:e}", r.max_energy_error_rel);
    assert!(
        r.summary_position < 1e-8 && r.summary_velocity < 1e-8,
        "residuals {:e} {:e}",
        r.summary_position,
        r.summary_velocity
    );
    let xs: Vec<f64> = r.turns.iter().map(|t| t.1).collect();
    println!(
        "S1 turning points (t, X): {:?}",
        r.turns.iter().map(|t| (t.0, t.1)).collect::<Vec<_>>()
    );
    // First stop: just short of X = 0 (on the positive side).
    assert!(xs[0] > 0.0 && xs[0] < 0.3, "{xs:?}");
    // Then the extreme positions (passing below the lines), then the second stop near −0.89.
    let second = xs.iter().copied().filter(|x| x.abs() < 2.0).nth(1).expect("a second stop");
    assert!((second + 0.89).abs() < 0.05 * 0.89, "second stop at {second}, paper −0.89");
    // Periodic: the next stop just short of 0 repeats the first one's state.
    let again = r
        .turns
        .iter()
        .skip(1)
        .find(|t| (t.1 - xs[0]).abs() < 1e-3)
        .expect("the first stop again within 40 s");
    let first = &r.turns[0].2;
    let diff = first.iter().zip(&again.2).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(diff < 1e-4, "state at the repeated stop differs by {diff}");
    println!("S1 period ≈ {:.6} s", again.0 - r.turns[0].0);
}

/// An independent minimum-norm reaction: `A' G⁺ c` with `G⁺` from the eigendecomposition of
/// `G = A M⁻¹ A'` (relative cutoff); and formula (2.4), `L B⁺ c` with `B = A L^{-T}`, from
/// nalgebra's SVD — `None` when that SVD does not reconstruct `B`, which happens on this model
/// (docs/design/reactions.md warns of it: nalgebra issue #1172).
fn independent_reactions(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    m: &DMatrix<f64>,
    f: &DVector<f64>,
) -> (DVector<f64>, Option<DVector<f64>>) {
    let chol = m.clone().cholesky().unwrap();
    let minv = chol.inverse();
    let free = &minv * f;
    let c = b - a * &free;
    let g = a * &minv * a.transpose();
    let eig = SymmetricEigen::new(g.clone());
    let smax = eig.eigenvalues.amax();
    let mut lambda = DVector::zeros(c.len());
    for i in 0..eig.eigenvalues.len() {
        let s = eig.eigenvalues[i];
        if s > 1e-10 * smax {
            let v = eig.eigenvectors.column(i);
            lambda += v * (v.dot(&c) / s);
        }
    }
    let from_eigen = a.transpose() * lambda;
    let l = chol.l();
    let bm = a * l.clone().try_inverse().unwrap().transpose();
    let svd = bm.clone().svd(true, true);
    let recon = svd.u.as_ref().unwrap()
        * DMatrix::from_diagonal(&svd.singular_values)
        * svd.v_t.as_ref().unwrap();
    if (&recon - &bm).amax() > 1e-12 * bm.amax() {
        return (from_eigen, None);
    }
    let smax = svd.singular_values.max();
    let bplus = svd.pseudo_inverse(1e-10 * smax).unwrap();
    (from_eigen, Some(l * bplus * c))
}

#[test]
fn s1_reaction_equals_minimum_norm_computation() {
    let model = sphere();
    let r = run("S1", 12.0, 1e-11, 0.5);
    let (mut worst, mut svd_failures) = (0.0f64, 0);
    for (t, q, u) in &r.states {
        let rep = evaluate_reaction(&*model, mode("S1"), *t, q, u).unwrap();
        assert_eq!((rep.rows, rep.rank), (8, 5));
        let (eig, svd) = independent_reactions(&rep.a, &rep.b, &rep.mass, &rep.force);
        let scale = rep.reaction.norm().max(1.0);
        let e1 = (&rep.reaction - &eig).norm() / scale;
        assert!(e1 < 1e-10, "t = {t}: |A'λ − A'G⁺c| = {e1:e}");
        worst = worst.max(e1);
        match svd {
            Some(svd) => {
                let e2 = (&rep.reaction - &svd).norm() / scale;
                assert!(e2 < 1e-10, "t = {t}: |A'λ − (2.4)| = {e2:e}");
                worst = worst.max(e2);
            }
            None => svd_failures += 1,
        }
        // And the motion satisfies both (2.1) and (2.2).
        let udot = &rep.udot;
        assert!((&rep.a * udot - &rep.b).amax() < 1e-9 * (1.0 + rep.b.amax()));
        assert!(
            (&rep.mass * udot - &rep.force - &rep.reaction).amax()
                < 1e-12 * (1.0 + rep.force.amax())
        );
    }
    println!("S1: worst relative difference of A'λ from the minimum-norm computations: {worst:e}; nalgebra SVD failed to reconstruct B at {svd_failures} of {} states", r.states.len());
    assert!(svd_failures < r.states.len() / 2, "(2.4) was checked at most states");
}

#[test]
fn s4_formulas_2_5_and_2_6_agree() {
    let model = sphere();
    let r = run("S4", 8.0, 1e-10, 0.25);
    for (t, q, u) in &r.states {
        let pinv = model
            .evaluate_reaction(
                mode("S4"),
                *t,
                q,
                u,
                &ReactionOptions { method: ReactionMethod::PseudoInverse, ..Default::default() },
            )
            .unwrap();
        let full = model
            .evaluate_reaction(
                mode("S4"),
                *t,
                q,
                u,
                &ReactionOptions { method: ReactionMethod::FullRank, ..Default::default() },
            )
            .unwrap();
        assert_eq!((full.rows, full.rank), (2, 2));
        let d = (&pinv.reaction - &full.reaction).norm() / full.reaction.norm().max(1.0);
        assert!(d < 1e-12, "t = {t}: (2.5) and (2.6) differ by {d:e}");
    }
}

/// S2: no slip at C1 throughout; the first stop near the paper's X = 1.25.
#[test]
fn s2_rolls_on_line_one_and_turns_near_1_25() {
    let model = sphere();
    let r = run("S2", 6.0, 1e-11, 1e-3);
    assert_eq!((r.min_rank, r.max_rank), (4, 4), "touch1 is implied by roll1: 5 equations, rank 4");
    let mut out = vec![0.0; sphere::INFO.outputs.len()];
    for (t, q, u) in &r.states {
        model.outputs(*t, q, u, &mut out);
        assert!(out[output("v_c1")] < 1e-8, "|v_C1| = {} at t = {t}", out[output("v_c1")]);
    }
    let first = r.turns[0].1;
    println!("S2 first stop at X = {first}");
    assert!((first - 1.25).abs() < 0.05 * 1.25, "first stop at X = {first}, paper 1.25");
}

/// The generated `H` against the paper's (3.3): `H x = (R1 + R2, ρ1 × R1 + ρ2 × R2)` with
/// `R_i` free (rolling) or `μ_i ρ_i` (sliding), at random states and unknowns.
#[test]
fn reaction_basis_is_the_papers_3_3() {
    use mechgen_runtime::nalgebra::{DMatrix, Vector3};
    let model = sphere();
    let mut h = DMatrix::zeros(sphere::N, sphere::INFO.max_reaction_columns);
    let mut seed = 1u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for _ in 0..20 {
        let q = SVector::<f64, 3>::from_fn(|i, _| [2.5, 1.98, 1.72][i] + 0.3 * rnd());
        let u = SVector::<f64, 6>::from_fn(|_, _| rnd());
        let c = Vector3::new(q[0], q[1], q[2]);
        let (beta, a) = (std::f64::consts::PI / 6.0, 3.0);
        let d1 = Vector3::new(beta.cos(), 0.0, beta.sin());
        let rho1 = d1 * d1.dot(&c) - c;
        let rho2 = Vector3::new(q[0], a, 0.0) - c;
        for (name, free1, free2) in [("S1", true, true), ("S2", true, false), ("S4", false, false)]
        {
            let k = mode(name);
            let cols = model.reaction_basis(k, 0.0, q.as_slice(), u.as_slice(), &mut h);
            assert_eq!(cols, sphere::INFO.modes[k].reaction_columns);
            let x: Vec<f64> = (0..cols).map(|_| rnd()).collect();
            let hx = h.columns(0, cols) * DVector::from_column_slice(&x);
            let (r1, rest) = if free1 {
                (Vector3::new(x[0], x[1], x[2]), &x[3..])
            } else {
                (rho1 * x[0], &x[1..])
            };
            let r2 = if free2 { Vector3::new(rest[0], rest[1], rest[2]) } else { rho2 * rest[0] };
            let force = r1 + r2;
            let torque = rho1.cross(&r1) + rho2.cross(&r2);
            for i in 0..3 {
                assert!(
                    (hx[i] - force[i]).abs() < 1e-12 && (hx[3 + i] - torque[i]).abs() < 1e-12,
                    "{name}: H x = {hx:?}, (3.3) gives {force:?} {torque:?}"
                );
            }
        }
    }
}
