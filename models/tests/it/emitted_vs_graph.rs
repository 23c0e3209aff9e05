//! The emitted code of every compiled model against a direct evaluation of its expression graph
//! (`mechgen_codegen::GraphModel`): sharing, hoisting of parameter-only parts, structural
//! zeros and operator precedence in the emitted source must not change a single value beyond
//! round-off. Every function of the `Model` trait (the invariants too), every mode, at random
//! states.

use crate::common::Rng;
use mechgen_codegen::GraphModel;
use mechgen_runtime::nalgebra::{DMatrix, DVector, DefaultAllocator, Dim, OMatrix, OVector, U1};
use mechgen_runtime::{Erased, Model, ModelAllocator};

fn assert_close(what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let ok =
            (x - y).abs() <= 1e-12 * (1.0 + x.abs().max(y.abs())) || (x.is_nan() && y.is_nan());
        assert!(ok, "{what}[{i}]: emitted {x}, graph {y}");
    }
}

struct Compare<'a> {
    graph: GraphModel<'a>,
}

impl Compare<'_> {
    fn visit<M: Model>(self, m: M) -> usize
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let g = self.graph;
        let info = m.info();
        let d = m.dims();
        let (nq, n, nc) = (info.coordinates.len(), info.velocities.len(), d.c.value());
        let mut rng = Rng::new(11);
        let mut compared = 0;
        let dq = |v: &OVector<f64, M::Q>| DVector::from_column_slice(v.as_slice());
        let mut q0 = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
        m.initial_coordinates(&mut q0);
        let mut gq0 = DVector::zeros(nq);
        g.initial_coordinates(&mut gq0);
        assert_close("initial q", q0.as_slice(), gq0.as_slice());
        for _ in 0..10 {
            let t = rng.uniform(0.0, 2.0);
            let q = OVector::<f64, M::Q>::from_fn_generic(d.q, U1, |i, _| {
                q0[i] + rng.uniform(-0.3, 0.3)
            });
            let u = OVector::<f64, M::U>::from_fn_generic(d.u, U1, |_, _| rng.uniform(-1.0, 1.0));
            let (gq, gu) = (dq(&q), DVector::from_column_slice(u.as_slice()));
            let mut a = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
            let mut b = DVector::zeros(nq);
            m.rates(t, &q, &u, &mut a);
            g.rates(t, &gq, &gu, &mut b);
            assert_close("rates", a.as_slice(), b.as_slice());
            let mut mm = OMatrix::<f64, M::U, M::U>::zeros_generic(d.u, d.u);
            let mut gm = DMatrix::zeros(n, n);
            m.mass(t, &q, &mut mm);
            g.mass(t, &gq, &mut gm);
            assert_close("M", mm.as_slice(), gm.as_slice());
            let mut f = OVector::<f64, M::U>::zeros_generic(d.u, U1);
            let mut gf = DVector::zeros(n);
            m.force(t, &q, &u, &mut f);
            g.force(t, &gq, &gu, &mut gf);
            assert_close("F", f.as_slice(), gf.as_slice());
            let mut out = vec![0.0; info.outputs.len()];
            let mut gout = out.clone();
            m.outputs(t, &q, &u, &mut out);
            g.outputs(t, &gq, &gu, &mut gout);
            assert_close("outputs", &out, &gout);
            let mut gaps = vec![0.0; info.contacts.len()];
            let mut ggaps = gaps.clone();
            m.gaps(t, &q, &mut gaps);
            g.gaps(t, &gq, &mut ggaps);
            assert_close("gaps", &gaps, &ggaps);
            let mut ev = vec![0.0; info.events.len()];
            let mut gev = ev.clone();
            m.events(t, &q, &u, &mut ev);
            g.events(t, &gq, &gu, &mut gev);
            assert_close("events", &ev, &gev);
            let mut inv = vec![0.0; info.invariants.len()];
            let mut ginv = inv.clone();
            m.invariants(t, &q, &u, &mut inv);
            g.invariants(t, &gq, &gu, &mut ginv);
            assert_close("invariants", &inv, &ginv);
            for (k, mode) in info.modes.iter().enumerate() {
                let what = |s: &str| format!("{} mode {}: {s}", info.name, mode.name);
                let mut am = OMatrix::<f64, M::C, M::U>::zeros_generic(d.c, d.u);
                let mut bm = OVector::<f64, M::C>::zeros_generic(d.c, U1);
                let (mut ga, mut gb) = (DMatrix::zeros(nc, n), DVector::zeros(nc));
                let rows = m.constraint_accel(k, t, &q, &u, &mut am, &mut bm);
                assert_eq!(rows, g.constraint_accel(k, t, &gq, &gu, &mut ga, &mut gb));
                assert_close(
                    &what("A"),
                    am.rows(0, rows).clone_owned().as_slice(),
                    ga.rows(0, rows).clone_owned().as_slice(),
                );
                assert_close(&what("b"), &bm.as_slice()[..rows], &gb.as_slice()[..rows]);
                let (mut r, mut gr) =
                    (OVector::<f64, M::C>::zeros_generic(d.c, U1), DVector::zeros(nc));
                let rr = m.velocity_residual(k, t, &q, &u, &mut r);
                assert_eq!(rr, g.velocity_residual(k, t, &gq, &gu, &mut gr));
                assert_close(&what("velocity form"), &r.as_slice()[..rr], &gr.as_slice()[..rr]);
                let p = m.position_residual(k, t, &q, &mut r);
                assert_eq!(p, g.position_residual(k, t, &gq, &mut gr));
                assert_close(&what("φ"), &r.as_slice()[..p], &gr.as_slice()[..p]);
                let mut jac = OMatrix::<f64, M::C, M::Q>::zeros_generic(d.c, d.q);
                let mut gjac = DMatrix::zeros(nc, nq);
                m.position_jacobian(k, t, &q, &mut jac);
                g.position_jacobian(k, t, &gq, &mut gjac);
                assert_close(
                    &what("∂φ/∂q"),
                    jac.rows(0, p).clone_owned().as_slice(),
                    gjac.rows(0, p).clone_owned().as_slice(),
                );
                let cols = info.max_reaction_columns;
                let (mut h, mut gh) = (DMatrix::zeros(n, cols), DMatrix::zeros(n, cols));
                let c = m.reaction_basis(k, t, &q, &u, &mut h);
                assert_eq!(c, g.reaction_basis(k, t, &gq, &gu, &mut gh));
                assert_close(
                    &what("H"),
                    h.columns(0, c).clone_owned().as_slice(),
                    gh.columns(0, c).clone_owned().as_slice(),
                );
                let x: Vec<f64> = (0..c).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let (mut cond, mut gcond) =
                    (vec![0.0; mode.conditions.len()], vec![0.0; mode.conditions.len()]);
                m.conditions(k, t, &q, &u, &x, &mut cond);
                g.conditions(k, t, &gq, &gu, &x, &mut gcond);
                assert_close(&what("conditions"), &cond, &gcond);
                compared += 1;
            }
            let (mut u0, mut gu0) =
                (OVector::<f64, M::U>::zeros_generic(d.u, U1), DVector::zeros(n));
            m.initial_velocities(t, &q, &mut u0);
            g.initial_velocities(t, &gq, &mut gu0);
            assert_close("initial u", u0.as_slice(), gu0.as_slice());
        }
        compared
    }
}

#[test]
fn emitted_code_evaluates_the_graph() {
    for entry in crate::common::every_model() {
        let (info, path) = (entry.info, entry.file);
        // The file the model was built from (a model file or a scene file).
        let source = std::fs::read_to_string(path).unwrap();
        let derived = mechgen_codegen::load(path, &source).unwrap().derive().unwrap();
        let graph = derived.graph_model();
        let compared = Compare { graph }.visit(Erased((entry.new)()));
        println!("{}: {compared} mode evaluations compared", info.name);
        assert!(compared >= 10);
    }
}
