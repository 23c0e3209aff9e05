//! The build-time reaction kernel (`Model::kernel_accel`: `G = A M⁻¹ A'` and `c = b − A M⁻¹F`
//! formed symbolically from a diagonal or constant `M`) against the generic solve on `M`, `F`,
//! `A`, `b` (`ReactionSolver`), in every mode of every compiled model that has one, at states
//! along the motion: the same `u̇`, the same `A'λ`, the same rank.
//!
//! States along the motion, not random ones: in a redundant mode (the sphere's S1 and S2) `G λ = c`
//! is consistent only on the constraint manifold, and off it two correct solvers may return
//! different basic solutions.

use mechgen_models::models;
use mechgen_runtime::init::consistent_initial_values;
use mechgen_runtime::motion::{join_state, ModeRhs};
use mechgen_runtime::nalgebra::{DefaultAllocator, OMatrix, OVector, U1};
use mechgen_runtime::reaction::ReactionOptions;
use mechgen_runtime::{simulate, Control, Erased, InitOptions, Model, ModelAllocator, SimOptions};

fn close(what: &str, a: &[f64], b: &[f64], scale: f64) {
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= 1e-10 * (scale + x.abs().max(y.abs())),
            "{what}[{i}]: kernel {x}, generic {y}"
        );
    }
}

struct Compare;

/// `(modes with a kernel, states compared)`.
impl Compare {
    fn visit<M: Model>(self, model: M) -> (usize, usize)
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let info = model.info();
        let d = model.dims();
        let (mut modes, mut states) = (0, 0);
        for (mode, mi) in info.modes.iter().enumerate() {
            if !mi.kernel {
                continue;
            }
            modes += 1;
            // Consistent start, then the states of a short run (skipped if the mode cannot start
            // from the model's initial values, as some implicit modes cannot).
            let Ok(init) = consistent_initial_values(&model, mode, 0.0, &InitOptions::default())
            else {
                continue;
            };
            let mut samples = vec![(0.0, init.q.clone(), init.u.clone())];
            let opts = SimOptions {
                mode,
                t_end: 0.5,
                sample: Some(0.05),
                switch: false,
                ..Default::default()
            };
            let _ = simulate(&model, &opts, |t, m, q, u| {
                if m == mode {
                    samples.push((t, q.clone(), u.clone()));
                }
                Control::Continue
            });
            let mut kernel = ModeRhs::new(&model, mode, ReactionOptions::default());
            let mut generic = ModeRhs::new(&model, mode, ReactionOptions::default());
            generic.use_kernel = false;
            let mut x = OVector::<f64, M::X>::zeros_generic(d.x, U1);
            let (mut xk, mut xg) = (x.clone(), x.clone());
            for (t, q, u) in &samples {
                join_state(q, u, &mut x);
                let (rk, rg) = (kernel.eval(*t, &x, &mut xk), generic.eval(*t, &x, &mut xg));
                assert_eq!(
                    rk.is_ok(),
                    rg.is_ok(),
                    "{} {}: kernel {rk:?}, generic {rg:?}",
                    info.name,
                    mi.name
                );
                if rk.is_err() {
                    continue;
                }
                assert!(kernel.used_kernel(), "{} {}: the kernel was not used", info.name, mi.name);
                assert!(!generic.used_kernel());
                let scale = xg.amax();
                close(
                    &format!("{} {} ẋ at t={t}", info.name, mi.name),
                    xk.as_slice(),
                    xg.as_slice(),
                    scale,
                );
                // `A'λ = M u̇ − F` carries the round-off of the forces it balances: where the
                // reaction is (nearly) zero, its size is not the scale.
                let mut mass = OMatrix::<f64, M::U, M::U>::zeros_generic(d.u, d.u);
                let mut force = OVector::<f64, M::U>::zeros_generic(d.u, U1);
                model.mass(*t, q, &mut mass);
                model.force(*t, q, u, &mut force);
                let scale = generic
                    .reaction()
                    .amax()
                    .max(force.amax())
                    .max((&mass * generic.udot()).amax());
                close(
                    &format!("{} {} A'λ at t={t}", info.name, mi.name),
                    kernel.reaction().as_slice(),
                    generic.reaction().as_slice(),
                    scale,
                );
                let (sk, sg) = (kernel.last.unwrap(), generic.last.unwrap());
                assert_eq!(
                    (sk.rows, sk.rank),
                    (sg.rows, sg.rank),
                    "{} {}: rows and rank",
                    info.name,
                    mi.name
                );
                states += 1;
            }
        }
        (modes, states)
    }
}

#[test]
fn kernel_agrees_with_the_generic_solve_in_every_mode() {
    let mut total = 0;
    for entry in crate::common::every_model() {
        let info = entry.info;
        let (modes, states) = Compare.visit(Erased((entry.new)()));
        eprintln!("{:<24} modes with a kernel: {modes}, states compared: {states}", info.name);
        total += states;
    }
    assert!(total > 100, "too few states compared: {total}");
}

/// Which models get a kernel: every compiled model here has a diagonal or constant `M`, so every
/// mode of every model has one; and the sphere's modes do (its `M` is `diag(m, m, m, I, I, I)`).
#[test]
fn modes_with_a_kernel() {
    let sphere = models().iter().map(|m| m.info).find(|m| m.name == "sphere_skew_lines").unwrap();
    assert!(sphere.modes.iter().all(|m| m.kernel));
    assert!(sphere.mass_diagonal);
}

/// A mass matrix that is not positive definite is refused by the kernel itself, even where a
/// structural zero of `A` and `F` would let `1/J` fold away: the knife edge with `J = 0` (diagonal
/// `M`) and the sliding pendulum with a negative cart mass (constant `M`, a negative Cholesky pivot).
#[test]
fn kernel_refuses_a_mass_matrix_that_is_not_positive_definite() {
    use crate::common::model_with;
    use mechgen_runtime::__private::KernelContext;
    use mechgen_runtime::nalgebra::DVector;
    use mechgen_runtime::reaction::ReactionError;

    /// `ModeRhs` needs the `Model` trait: the compiled model goes through `Erased` (its functions
    /// by slices), compiled once whatever the model.
    fn refused(model: &Erased) {
        let d = model.dims();
        let mut q = DVector::zeros(d.q.0);
        model.initial_coordinates(&mut q);
        let u = DVector::zeros(d.u.0);
        let (mut udot, mut reaction) = (u.clone(), u.clone());
        let mut ctx = KernelContext::new(ReactionOptions::default());
        let r = model.kernel_accel(0, 0.0, &q, &u, &mut ctx, &mut udot, &mut reaction);
        assert!(
            matches!(r, Some(Err(ReactionError::MassNotPositiveDefinite))),
            "{}: {r:?}",
            model.info().name
        );
        // Through ModeRhs the generic solve then names the same failure.
        let mut x = DVector::zeros(d.x.0);
        join_state(&q, &u, &mut x);
        let mut xdot = x.clone();
        let err = ModeRhs::new(model, 0, ReactionOptions::default())
            .eval(0.0, &x, &mut xdot)
            .unwrap_err();
        assert!(err.to_string().contains("not positive definite"), "{err}");
    }

    refused(&Erased(model_with("knife_edge", &[("J", 0.0)])));
    refused(&Erased(model_with("sliding_pendulum", &[("M0", -1.5)])));
}
