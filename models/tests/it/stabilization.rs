//! Constraint stabilization: the projection onto the constraint manifold (least change in the `M`
//! metric, mixed position and velocity rows), and the drift of a long run without stabilization,
//! with Baumgarte's and with projection after every step.

use crate::common::{consistent_initial_values, model, simulate, Rng};
use mechgen_runtime::nalgebra::{DMatrix, DVector};
use mechgen_runtime::projection::{ManifoldProjection, ProjectionOptions};
use mechgen_runtime::reaction::ReactionOptions;
use mechgen_runtime::{
    Control, DynModel, Erased, InitOptions, Method, SimError, SimOptions, Stabilization,
};

/// Residuals `max |φ|`, `max |r|` of `mode` at `(q, u)`.
fn residuals(model: &dyn DynModel, mode: usize, q: &[f64], u: &[f64]) -> (f64, f64) {
    let c = model.dims().c.0;
    let (mut phi, mut r) = (vec![0.0; c], vec![0.0; c]);
    let mp = model.position_residual(mode, 0.0, q, &mut phi);
    let mr = model.velocity_residual(mode, 0.0, q, u, &mut r);
    let max = |v: &[f64], m: usize| (0..m).map(|i| v[i].abs()).fold(0.0, f64::max);
    (max(&phi, mp), max(&r, mr))
}

/// An orthonormal basis (columns) of the null space of the first `m` rows of `a`, by SVD.
fn null_space(a: DMatrix<f64>) -> DMatrix<f64> {
    let n = a.ncols();
    // Pad to square so that the SVD returns all n right singular vectors.
    let mut sq = DMatrix::zeros(n.max(a.nrows()), n);
    sq.rows_mut(0, a.nrows()).copy_from(&a);
    let svd = sq.svd(false, true);
    let v_t = svd.v_t.unwrap();
    let smax = svd.singular_values.max();
    let cols: Vec<DVector<f64>> = (0..n)
        .filter(|&i| svd.singular_values[i] <= 1e-10 * smax)
        .map(|i| v_t.row(i).transpose())
        .collect();
    DMatrix::from_columns(&cols)
}

/// Projects perturbed consistent states of `mode` and checks: on the manifold to round-off, and
/// the velocity correction `Δu` M-orthogonal to the null space of `A` (least change in the `M`
/// metric), the coordinate correction so to first order in the perturbation.
fn check_projection(model: &dyn DynModel, mode: usize, size: f64, seed: u64) {
    let (nq, n, nc) = (model.dims().q.0, model.dims().u.0, model.dims().c.0);
    let (q0, u0, _) = consistent_initial_values(model, mode, 0.0, &InitOptions::default()).unwrap();
    // The projection is generic over `Model`: it takes the model through `Erased` (its functions
    // by slices, `Dyn` sizes), compiled once whatever the model.
    let erased = Erased(model.boxed_clone());
    let mut p = ManifoldProjection::new(
        &erased,
        mode,
        ProjectionOptions::default(),
        ReactionOptions::default(),
    );
    let mut rng = Rng::new(seed);
    for _ in 0..20 {
        let mut q = DVector::from_column_slice(&q0);
        let mut u = DVector::from_column_slice(&u0);
        q.iter_mut().for_each(|v| *v += size * rng.uniform(-1.0, 1.0));
        let q_off = q.clone();
        // Velocity part: project positions first with the exact u, then perturb u and look at Δu.
        p.project(&erased, 0.0, &mut q, &mut u).unwrap();
        let (rp, _) = residuals(model, mode, q.as_slice(), u.as_slice());
        assert!(rp <= 1e-13, "position residual after projection {rp:e}");
        u.iter_mut().for_each(|v| *v += size * rng.uniform(-1.0, 1.0));
        let u_off = u.clone();
        let st = p.project(&erased, 0.0, &mut q, &mut u).unwrap();
        let (rp, rv) = residuals(model, mode, q.as_slice(), u.as_slice());
        assert!(rp <= 1e-13 && rv <= 1e-12, "after projection: φ {rp:e}, r {rv:e} ({st:?})");

        // `M` (n × n) and `A` (nc × n), column-major.
        let (mut mass, mut a, mut b) = (vec![0.0; n * n], vec![0.0; nc * n], vec![0.0; nc]);
        model.mass(0.0, q.as_slice(), &mut mass);
        let m = model.constraint_accel(mode, 0.0, q.as_slice(), u.as_slice(), &mut a, &mut b);
        let mass = DMatrix::from_column_slice(n, n, &mass);
        let a = DMatrix::from_fn(m, n, |i, j| a[i + nc * j]);
        let null = null_space(a);
        let du = DVector::from_fn(n, |i, _| u[i] - u_off[i]);
        let dq = DVector::from_fn(nq, |i, _| q[i] - q_off[i]);
        for k in 0..null.ncols() {
            let v = null.column(k).into_owned();
            let v_m = (v.transpose() * &mass * &v)[(0, 0)].sqrt();
            let du_m = (du.transpose() * &mass * &du)[(0, 0)].sqrt();
            let cos = (v.transpose() * &mass * &du)[(0, 0)] / (v_m * du_m);
            assert!(cos.abs() < 1e-6, "Δu not M-orthogonal to the tangent space: cos = {cos:e}");
            if nq == n {
                // u = q̇ in these models: Δq is M-orthogonal to first order (linearization error).
                let dq_m = (dq.transpose() * &mass * &dq)[(0, 0)].sqrt();
                let cos = (v.transpose() * &mass * &dq)[(0, 0)] / (v_m * dq_m);
                assert!(cos.abs() < 50.0 * size, "Δq not M-orthogonal: cos = {cos:e}");
            }
        }
    }
}

#[test]
fn projection_is_the_least_change_in_the_mass_metric() {
    // Constant, non-diagonal M: the M metric differs from the Euclidean one.
    check_projection(&*model("sliding_pendulum"), 0, 1e-4, 1);
    check_projection(&*model("pendulum"), 0, 1e-3, 2);
}

#[test]
fn projection_handles_mixed_and_redundant_rows_of_the_sphere() {
    let model = model("sphere_skew_lines");
    let info = model.info();
    // S2: position rows (touch1, touch2) and velocity rows (roll1); S1: 8 rows of rank 5.
    for name in ["S2", "S1", "S4"] {
        check_projection(&*model, info.mode_index(name).unwrap(), 1e-5, 3);
    }
}

/// The drift of the pendulum over `periods` periods of the swing at `rtol`.
fn pendulum_drift(stabilization: Stabilization, periods: f64, rtol: f64) -> (f64, f64, f64) {
    let model = model("pendulum");
    // θ0 = π/2 and l = 1, g = 9.81: period 2.3678 s.
    let t_end = periods * 2.3678;
    let opts = SimOptions {
        t_end,
        rtol,
        atol: rtol,
        stabilization,
        sample: Some(t_end),
        ..Default::default()
    };
    let mut energy = Vec::new();
    let s = simulate(&*model, &opts, |t, _, q, u| {
        let mut out = [0.0; 2];
        model.outputs(t, q, u, &mut out);
        energy.push(out[0]);
        Control::Continue
    })
    .unwrap();
    let de = (energy.last().unwrap() - energy[0]).abs() / 9.81;
    assert!(s.final_constraint_residual.position <= s.max_constraint_residual.position);
    (s.max_constraint_residual.position, s.max_constraint_residual.velocity, de)
}

#[test]
fn projection_holds_the_manifold_where_no_stabilization_drifts() {
    let none = pendulum_drift(Stabilization::None, 100.0, 1e-6);
    let projection =
        pendulum_drift(Stabilization::Projection(ProjectionOptions::default()), 100.0, 1e-6);
    let baumgarte = pendulum_drift(Stabilization::baumgarte(10.0), 100.0, 1e-6);
    eprintln!("100 periods, rtol 1e-6: max |φ|, max |r|, |ΔE|/(m g l)");
    eprintln!("  none       {:.2e} {:.2e} {:.2e}", none.0, none.1, none.2);
    eprintln!("  baumgarte  {:.2e} {:.2e} {:.2e}", baumgarte.0, baumgarte.1, baumgarte.2);
    eprintln!("  projection {:.2e} {:.2e} {:.2e}", projection.0, projection.1, projection.2);
    assert!(projection.0 <= 1e-13 && projection.1 <= 1e-12, "projection: {projection:?}");
    assert!(none.0 > 1e3 * projection.0.max(1e-16), "no stabilization should drift: {none:?}");
    assert!(baumgarte.0 < none.0, "Baumgarte should reduce the drift: {baumgarte:?} vs {none:?}");
}

#[test]
fn every_method_and_stabilization_reaches_the_same_state() {
    let model = model("pendulum");
    let reference = simulate(
        &*model,
        &SimOptions { t_end: 2.0, rtol: 1e-12, atol: 1e-12, ..Default::default() },
        |_, _, _, _| Control::Continue,
    )
    .unwrap();
    for method in Method::ALL {
        for stabilization in [
            Stabilization::None,
            Stabilization::baumgarte(5.0),
            Stabilization::Projection(ProjectionOptions::default()),
        ] {
            let dt = (method == Method::Rk4).then_some(1e-3);
            let opts = SimOptions {
                t_end: 2.0,
                rtol: 1e-9,
                atol: 1e-9,
                dt,
                method,
                stabilization,
                ..Default::default()
            };
            let s = simulate(&*model, &opts, |_, _, _, _| Control::Continue)
                .unwrap_or_else(|e| panic!("{method} {stabilization}: {e}"));
            let v = |x: &[f64]| DVector::from_column_slice(x);
            let err = (v(&s.q) - v(&reference.q)).amax().max((v(&s.u) - v(&reference.u)).amax());
            eprintln!(
                "{method:7} {:11} error {err:.1e}, rhs {}, projections {}",
                stabilization.name(),
                s.rhs_evals,
                s.projections
            );
            assert!(err < 1e-6, "{method} {stabilization}: error {err:e}");
            assert_eq!(s.method, method);
            assert_eq!(s.projections > 0, matches!(stabilization, Stabilization::Projection(_)));
        }
    }
}

#[test]
fn rk4_needs_a_step_size() {
    let model = model("pendulum");
    let opts = SimOptions { method: Method::Rk4, dt: None, ..Default::default() };
    match simulate(&*model, &opts, |_, _, _, _| Control::Continue) {
        Err(SimError::InvalidInput(s)) => assert!(s.contains("dt"), "{s}"),
        other => panic!("expected InvalidInput, got {:?}", other.map(|s| s.t)),
    }
}
