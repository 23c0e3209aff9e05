//! Bodies emitted in pieces (`mechgen_codegen::Config::piece_ops`) against the same bodies
//! emitted whole: every function of the `Model` trait, in every mode, at random states, bit
//! for bit. The pieces compute the same bindings with the same operations in the same order
//! and pass them through a local array, so nothing may differ, not even round-off.
//! `mechgen_test_models::in_pieces` has the models emitted with pieces of about 8 operations, so
//! that nearly every body of them is cut.

use crate::common::Rng;
use mechgen_models::{loop_chain_3, nlink_5, pendulums_3, sphere_skew_lines};
use mechgen_runtime::__private::KernelContext;
use mechgen_runtime::nalgebra::{DMatrix, DefaultAllocator, Dim, OMatrix, OVector, U1};
use mechgen_runtime::reaction::ReactionOptions;
use mechgen_runtime::{Model, ModelAllocator};
use mechgen_test_models::in_pieces;

pub(crate) fn same(what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(x.to_bits(), y.to_bits(), "{what}[{i}]: {x} against {y}");
    }
}

/// Compares `whole` and `pieces` (the same model) at `states` random states, every function
/// bit for bit; returns the comparisons of per-mode functions made.
///
/// On the concrete types, and so compiled for each pair: the point is the generated code of
/// each model at its own sizes, and the models in pieces (`in_pieces`, `model!`'s) are in no
/// registry. Only the model functions are called here, not the run machinery.
pub(crate) fn compare<A, B>(whole: &A, pieces: &B, rng: &mut Rng, states: usize) -> usize
where
    A: Model,
    B: Model<Q = A::Q, U = A::U, C = A::C, X = A::X>,
    DefaultAllocator: ModelAllocator<A::Q, A::U, A::C, A::X>,
{
    let (info, d) = (whole.info(), whole.dims());
    let name = info.name;
    let vq = || OVector::<f64, A::Q>::zeros_generic(d.q, U1);
    let vu = || OVector::<f64, A::U>::zeros_generic(d.u, U1);
    let vc = || OVector::<f64, A::C>::zeros_generic(d.c, U1);
    let (mut q0, mut p0) = (vq(), vq());
    whole.initial_coordinates(&mut q0);
    pieces.initial_coordinates(&mut p0);
    same(&format!("{name}: initial q"), q0.as_slice(), p0.as_slice());
    let mut compared = 0;
    for _ in 0..states {
        let t = rng.uniform(0.0, 2.0);
        let q =
            OVector::<f64, A::Q>::from_fn_generic(d.q, U1, |i, _| q0[i] + rng.uniform(-0.3, 0.3));
        let u = OVector::<f64, A::U>::from_fn_generic(d.u, U1, |_, _| rng.uniform(-1.0, 1.0));
        let what = |s: &str| format!("{name} at t = {t}: {s}");
        let (mut x, mut y) = (vq(), vq());
        whole.rates(t, &q, &u, &mut x);
        pieces.rates(t, &q, &u, &mut y);
        same(&what("q̇"), x.as_slice(), y.as_slice());
        let mut mm = OMatrix::<f64, A::U, A::U>::zeros_generic(d.u, d.u);
        let mut pm = mm.clone();
        whole.mass(t, &q, &mut mm);
        pieces.mass(t, &q, &mut pm);
        same(&what("M"), mm.as_slice(), pm.as_slice());
        let (mut x, mut y) = (vu(), vu());
        assert_eq!(whole.diagonal_mass(t, &q, &mut x), pieces.diagonal_mass(t, &q, &mut y));
        same(&what("diagonal of M"), x.as_slice(), y.as_slice());
        whole.force(t, &q, &u, &mut x);
        pieces.force(t, &q, &u, &mut y);
        same(&what("F"), x.as_slice(), y.as_slice());
        whole.initial_velocities(t, &q, &mut x);
        pieces.initial_velocities(t, &q, &mut y);
        same(&what("initial u"), x.as_slice(), y.as_slice());
        let lists = [
            info.outputs.len(),
            info.contacts.len(),
            info.contacts.len(),
            info.events.len(),
            info.invariants.len(),
        ];
        let [mut o, mut g, mut r, mut e, mut i] = lists.map(|n| vec![0.0; n]);
        let [mut po, mut pg, mut pr, mut pe, mut pi] = lists.map(|n| vec![0.0; n]);
        whole.outputs(t, &q, &u, &mut o);
        pieces.outputs(t, &q, &u, &mut po);
        whole.gaps(t, &q, &mut g);
        pieces.gaps(t, &q, &mut pg);
        whole.gap_rates(t, &q, &u, &mut r);
        pieces.gap_rates(t, &q, &u, &mut pr);
        whole.events(t, &q, &u, &mut e);
        pieces.events(t, &q, &u, &mut pe);
        whole.invariants(t, &q, &u, &mut i);
        pieces.invariants(t, &q, &u, &mut pi);
        for (s, a, b) in [
            ("outputs", &o, &po),
            ("gaps", &g, &pg),
            ("gap rates", &r, &pr),
            ("events", &e, &pe),
            ("invariants", &i, &pi),
        ] {
            same(&what(s), a, b);
        }
        for (k, mode) in info.modes.iter().enumerate() {
            let what = |s: &str| format!("{name} mode {} at t = {t}: {s}", mode.name);
            let mut am = OMatrix::<f64, A::C, A::U>::zeros_generic(d.c, d.u);
            let mut pa = am.clone();
            let (mut b, mut pb) = (vc(), vc());
            let rows = whole.constraint_accel(k, t, &q, &u, &mut am, &mut b);
            assert_eq!(rows, pieces.constraint_accel(k, t, &q, &u, &mut pa, &mut pb));
            same(&what("A"), am.as_slice(), pa.as_slice());
            same(&what("b"), b.as_slice(), pb.as_slice());
            let (mut packed, mut ppacked) =
                (vec![0.0; mode.packed_len()], vec![0.0; mode.packed_len()]);
            assert_eq!(
                whole.constraint_accel_packed(k, t, &q, &u, &mut packed, &mut b),
                pieces.constraint_accel_packed(k, t, &q, &u, &mut ppacked, &mut pb)
            );
            same(&what("A over row patterns"), &packed, &ppacked);
            let (mut x, mut y) = (vc(), vc());
            assert_eq!(
                whole.position_residual(k, t, &q, &mut x),
                pieces.position_residual(k, t, &q, &mut y)
            );
            same(&what("φ"), x.as_slice(), y.as_slice());
            assert_eq!(
                whole.velocity_residual(k, t, &q, &u, &mut x),
                pieces.velocity_residual(k, t, &q, &u, &mut y)
            );
            same(&what("velocity form"), x.as_slice(), y.as_slice());
            let mut jac = OMatrix::<f64, A::C, A::Q>::zeros_generic(d.c, d.q);
            let mut pjac = jac.clone();
            assert_eq!(
                whole.position_jacobian(k, t, &q, &mut jac),
                pieces.position_jacobian(k, t, &q, &mut pjac)
            );
            same(&what("∂φ/∂q"), jac.as_slice(), pjac.as_slice());
            let cols = info.max_reaction_columns;
            let (mut h, mut ph) =
                (DMatrix::zeros(d.u.value(), cols), DMatrix::zeros(d.u.value(), cols));
            let c = whole.reaction_basis(k, t, &q, &u, &mut h);
            assert_eq!(c, pieces.reaction_basis(k, t, &q, &u, &mut ph));
            same(&what("H"), h.as_slice(), ph.as_slice());
            let xs: Vec<f64> = (0..c).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let (mut cond, mut pcond) =
                (vec![0.0; mode.conditions.len()], vec![0.0; mode.conditions.len()]);
            assert_eq!(
                whole.conditions(k, t, &q, &u, &xs, &mut cond),
                pieces.conditions(k, t, &q, &u, &xs, &mut pcond)
            );
            same(&what("conditions"), &cond, &pcond);
            let options = ReactionOptions::default();
            let (mut ctx, mut pctx) = (KernelContext::new(options), KernelContext::new(options));
            let (mut x, mut y, mut rx, mut ry) = (vu(), vu(), vu(), vu());
            let kw = whole.kernel_accel(k, t, &q, &u, &mut ctx, &mut x, &mut rx);
            let kp = pieces.kernel_accel(k, t, &q, &u, &mut pctx, &mut y, &mut ry);
            assert_eq!(format!("{kw:?}"), format!("{kp:?}"), "{}", what("kernel"));
            same(&what("kernel u̇"), x.as_slice(), y.as_slice());
            same(&what("kernel A'λ"), rx.as_slice(), ry.as_slice());
            compared += 1;
        }
    }
    compared
}

/// The generated source of a model of `in_pieces` has pieces.
fn pieces_in(source: &str) -> usize {
    source.matches("fn piece_").count()
}

#[test]
fn bodies_in_pieces_compute_what_whole_bodies_do() {
    let mut rng = Rng::new(21);
    for s in in_pieces::SOURCES {
        assert!(pieces_in(s) >= 3, "the models of in_pieces are cut: {} pieces", pieces_in(s));
    }
    let mut compared = 0;
    compared +=
        compare(&nlink_5::Model::default(), &in_pieces::nlink_5::Model::default(), &mut rng, 20);
    compared += compare(
        &pendulums_3::Model::default(),
        &in_pieces::pendulums_3::Model::default(),
        &mut rng,
        20,
    );
    compared += compare(
        &loop_chain_3::Model::default(),
        &in_pieces::loop_chain_3::Model::default(),
        &mut rng,
        20,
    );
    compared += compare(
        &sphere_skew_lines::Model::default(),
        &in_pieces::sphere_skew_lines::Model::default(),
        &mut rng,
        20,
    );
    assert!(compared >= 80, "{compared} mode comparisons");
}
