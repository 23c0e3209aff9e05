//! The interpreted backend (`mechgen_codegen::TapeModel`, the model file compiled into tapes
//! at run time) against the generated code of every compiled model: every function of the `Model`
//! trait in every mode at random states (with default and with changed parameters), the reaction
//! (`evaluate_reaction`) and the physical forces (`evaluate_forces`) along a trajectory, and the
//! trajectory itself (`simulate`: the same steps, events and sampled states).
//!
//! Tolerance: `|x − y| ≤ 1e-12 · (1 + max(|x|, |y|))` (relative for values above 1, absolute
//! near 0 where cancellation leaves only round-off of the larger terms), the convention of
//! `tests/emitted_vs_graph.rs`. The two backends evaluate the same graph, but the generated code
//! shares subexpressions and hoists parameter-only parts, so single values agree to round-off,
//! not bit for bit.

use crate::common::Rng;
use mechgen_codegen::{TapeModel, Verified};
use mechgen_runtime::nalgebra::{DMatrix, DVector, DefaultAllocator, Dim, OMatrix, OVector, U1};
use mechgen_runtime::{
    evaluate_forces, evaluate_reaction, simulate, Control, Erased, Model, ModelAllocator,
    SimOptions,
};

const TOL: f64 = 1e-12;

/// Largest `|x − y| / (1 + max(|x|, |y|))` seen, over all comparisons.
struct Worst {
    value: f64,
    what: String,
}

impl Worst {
    fn check(&mut self, what: &str, a: &[f64], b: &[f64]) {
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            if x.is_nan() && y.is_nan() {
                continue;
            }
            let d = (x - y).abs() / (1.0 + x.abs().max(y.abs()));
            assert!(d <= TOL, "{what}[{i}]: generated {x}, interpreted {y} (difference {d:e})");
            if d > self.value {
                self.value = d;
                self.what = format!("{what}[{i}]");
            }
        }
    }
}

/// The packed forms of one backend against its own matrices, exactly: the diagonal of a
/// diagonal `M` ([`Model::diagonal_mass`]), and for a mode with blocks `A` over the row patterns
/// ([`Model::constraint_accel_packed`]) and `b`. Every entry is written (the buffers start as
/// NaN), and `A` has no nonzero outside the patterns.
fn assert_packed_forms<M: Model>(
    m: &M,
    k: usize,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
) where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let (info, d) = (m.info(), m.dims());
    let mode = &info.modes[k];
    let what = format!("{} mode {}", info.name, mode.name);
    let mut mass = OMatrix::<f64, M::U, M::U>::zeros_generic(d.u, d.u);
    m.mass(t, q, &mut mass);
    let mut diag = OVector::<f64, M::U>::from_element_generic(d.u, U1, f64::NAN);
    assert_eq!(m.diagonal_mass(t, q, &mut diag), info.mass_diagonal, "{what}: diagonal M");
    if info.mass_diagonal {
        for i in 0..diag.nrows() {
            assert_eq!(diag[i].to_bits(), mass[(i, i)].to_bits(), "{what}: M[{i},{i}]");
        }
    }
    let mut a = OMatrix::<f64, M::C, M::U>::zeros_generic(d.c, d.u);
    let mut b = OVector::<f64, M::C>::zeros_generic(d.c, U1);
    let rows = m.constraint_accel(k, t, q, u, &mut a, &mut b);
    let mut packed = vec![f64::NAN; mode.packed_len()];
    let mut pb = OVector::<f64, M::C>::from_element_generic(d.c, U1, f64::NAN);
    let got = m.constraint_accel_packed(k, t, q, u, &mut packed, &mut pb);
    assert_eq!(got, (!mode.blocks.is_empty()).then_some(rows), "{what}: packed rows");
    if got.is_none() {
        return;
    }
    for i in 0..rows {
        assert_eq!(pb[i].to_bits(), b[i].to_bits(), "{what}: packed b[{i}]");
    }
    let mut inside = vec![vec![false; d.u.value()]; rows];
    let mut base = 0;
    for block in mode.blocks {
        for (bi, &i) in block.rows.iter().enumerate() {
            let start = base + block.pattern_start(bi);
            for (p, &j) in block.row_pattern(bi).iter().enumerate() {
                inside[i][j] = true;
                let x = packed[start + p];
                assert_eq!(x.to_bits(), a[(i, j)].to_bits(), "{what}: packed A[{i},{j}] = {x}");
            }
        }
        base += block.pattern_len();
    }
    for (i, row) in inside.iter().enumerate() {
        for (j, &inside) in row.iter().enumerate() {
            assert!(inside || a[(i, j)] == 0.0, "{what}: A[{i},{j}] outside the row patterns");
        }
    }
}

struct Compare {
    tape: TapeModel,
    worst: Worst,
    /// Successful `evaluate_reaction` / `evaluate_forces` pairs compared.
    reactions: usize,
    forces: usize,
}

type Sample = (f64, usize, Vec<f64>, Vec<f64>);

/// An event's time, contact or name, kind, mode after, and for an impact `u⁺`.
type EventSummary = (f64, &'static str, &'static str, usize, Vec<f64>);

impl Compare {
    fn methods<M: Model>(&mut self, m: &M, rng: &mut Rng) -> usize
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let (g, w) = (&self.tape, &mut self.worst);
        let info = m.info();
        let d = m.dims();
        let (nq, n, nc) = (info.coordinates.len(), info.velocities.len(), d.c.value());
        assert_eq!(
            (g.dims().q.value(), g.dims().u.value(), g.dims().c.value()),
            (nq, n, nc),
            "{}: dims",
            info.name
        );
        for (i, p) in info.parameters.iter().enumerate() {
            assert_eq!(m.param(i).to_bits(), g.param(i).to_bits(), "parameter {}", p.name);
        }
        let mut compared = 0;
        let mut q0 = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
        m.initial_coordinates(&mut q0);
        let mut gq0 = DVector::zeros(nq);
        g.initial_coordinates(&mut gq0);
        w.check("initial q", q0.as_slice(), gq0.as_slice());
        for _ in 0..10 {
            let t = rng.uniform(0.0, 2.0);
            let q = OVector::<f64, M::Q>::from_fn_generic(d.q, U1, |i, _| {
                q0[i] + rng.uniform(-0.3, 0.3)
            });
            let u = OVector::<f64, M::U>::from_fn_generic(d.u, U1, |_, _| rng.uniform(-1.0, 1.0));
            let (gq, gu) = (
                DVector::from_column_slice(q.as_slice()),
                DVector::from_column_slice(u.as_slice()),
            );
            let mut a = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
            let mut b = DVector::zeros(nq);
            m.rates(t, &q, &u, &mut a);
            g.rates(t, &gq, &gu, &mut b);
            w.check("rates", a.as_slice(), b.as_slice());
            let mut mm = OMatrix::<f64, M::U, M::U>::zeros_generic(d.u, d.u);
            let mut gm = DMatrix::zeros(n, n);
            m.mass(t, &q, &mut mm);
            g.mass(t, &gq, &mut gm);
            w.check("M", mm.as_slice(), gm.as_slice());
            let mut f = OVector::<f64, M::U>::zeros_generic(d.u, U1);
            let mut gf = DVector::zeros(n);
            m.force(t, &q, &u, &mut f);
            g.force(t, &gq, &gu, &mut gf);
            w.check("F", f.as_slice(), gf.as_slice());
            let mut out = vec![0.0; info.outputs.len()];
            let mut gout = out.clone();
            m.outputs(t, &q, &u, &mut out);
            g.outputs(t, &gq, &gu, &mut gout);
            w.check("outputs", &out, &gout);
            let mut gaps = vec![0.0; info.contacts.len()];
            let mut ggaps = gaps.clone();
            m.gaps(t, &q, &mut gaps);
            g.gaps(t, &gq, &mut ggaps);
            for (x, y) in gaps.iter().zip(&ggaps) {
                assert_eq!(x.is_nan(), y.is_nan(), "gaps: {gaps:?} vs {ggaps:?}");
            }
            w.check("gaps", &gaps, &ggaps);
            let (mut rates, mut grates) = (gaps.clone(), gaps.clone());
            m.gap_rates(t, &q, &u, &mut rates);
            g.gap_rates(t, &gq, &gu, &mut grates);
            w.check("gap rates", &rates, &grates);
            let mut ev = vec![0.0; info.events.len()];
            let mut gev = ev.clone();
            m.events(t, &q, &u, &mut ev);
            g.events(t, &gq, &gu, &mut gev);
            w.check("events", &ev, &gev);
            let mut inv = vec![0.0; info.invariants.len()];
            let mut ginv = inv.clone();
            m.invariants(t, &q, &u, &mut inv);
            g.invariants(t, &gq, &gu, &mut ginv);
            w.check("invariants", &inv, &ginv);
            for (k, mode) in info.modes.iter().enumerate() {
                let what = |s: &str| format!("{} mode {}: {s}", info.name, mode.name);
                let mut am = OMatrix::<f64, M::C, M::U>::zeros_generic(d.c, d.u);
                let mut bm = OVector::<f64, M::C>::zeros_generic(d.c, U1);
                let (mut ga, mut gb) = (DMatrix::zeros(nc, n), DVector::zeros(nc));
                let rows = m.constraint_accel(k, t, &q, &u, &mut am, &mut bm);
                assert_eq!(rows, g.constraint_accel(k, t, &gq, &gu, &mut ga, &mut gb));
                w.check(
                    &what("A"),
                    am.rows(0, rows).clone_owned().as_slice(),
                    ga.rows(0, rows).clone_owned().as_slice(),
                );
                w.check(&what("b"), &bm.as_slice()[..rows], &gb.as_slice()[..rows]);
                assert_packed_forms(m, k, t, &q, &u);
                assert_packed_forms::<TapeModel>(g, k, t, &gq, &gu);
                let (mut r, mut gr) =
                    (OVector::<f64, M::C>::zeros_generic(d.c, U1), DVector::zeros(nc));
                let rr = m.velocity_residual(k, t, &q, &u, &mut r);
                assert_eq!(rr, g.velocity_residual(k, t, &gq, &gu, &mut gr));
                w.check(&what("velocity form"), &r.as_slice()[..rr], &gr.as_slice()[..rr]);
                let p = m.position_residual(k, t, &q, &mut r);
                assert_eq!(p, g.position_residual(k, t, &gq, &mut gr));
                w.check(&what("φ"), &r.as_slice()[..p], &gr.as_slice()[..p]);
                let mut jac = OMatrix::<f64, M::C, M::Q>::zeros_generic(d.c, d.q);
                let mut gjac = DMatrix::zeros(nc, nq);
                assert_eq!(
                    m.position_jacobian(k, t, &q, &mut jac),
                    g.position_jacobian(k, t, &gq, &mut gjac)
                );
                w.check(
                    &what("∂φ/∂q"),
                    jac.rows(0, p).clone_owned().as_slice(),
                    gjac.rows(0, p).clone_owned().as_slice(),
                );
                let cols = info.max_reaction_columns;
                let (mut h, mut gh) = (DMatrix::zeros(n, cols), DMatrix::zeros(n, cols));
                let c = m.reaction_basis(k, t, &q, &u, &mut h);
                assert_eq!(c, g.reaction_basis(k, t, &gq, &gu, &mut gh));
                w.check(
                    &what("H"),
                    h.columns(0, c).clone_owned().as_slice(),
                    gh.columns(0, c).clone_owned().as_slice(),
                );
                let x: Vec<f64> = (0..c).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let (mut cond, mut gcond) =
                    (vec![0.0; mode.conditions.len()], vec![0.0; mode.conditions.len()]);
                assert_eq!(
                    m.conditions(k, t, &q, &u, &x, &mut cond),
                    g.conditions(k, t, &gq, &gu, &x, &mut gcond)
                );
                w.check(&what("conditions"), &cond, &gcond);
                compared += 1;
            }
            let (mut u0, mut gu0) =
                (OVector::<f64, M::U>::zeros_generic(d.u, U1), DVector::zeros(n));
            m.initial_velocities(t, &q, &mut u0);
            g.initial_velocities(t, &gq, &mut gu0);
            w.check("initial u", u0.as_slice(), gu0.as_slice());
        }
        compared
    }

    /// The reaction and the physical forces at `(t, mode, q, u)`.
    fn reactions<M: Model>(&mut self, m: &M, (t, mode, q, u): &Sample)
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let d = m.dims();
        let mq = OVector::<f64, M::Q>::from_iterator_generic(d.q, U1, q.iter().copied());
        let mu = OVector::<f64, M::U>::from_iterator_generic(d.u, U1, u.iter().copied());
        let (gq, gu) = (DVector::from_column_slice(q), DVector::from_column_slice(u));
        let what =
            |s: &str| format!("{} mode {} t = {t}: {s}", m.info().name, m.info().modes[*mode].name);
        let w = &mut self.worst;
        match (
            evaluate_reaction(m, *mode, *t, &mq, &mu),
            tape_reaction(&self.tape, *mode, *t, &gq, &gu),
        ) {
            (Ok(a), Ok(b)) => {
                assert_eq!((a.rows, a.rank), (b.rows, b.rank), "{}", what("rows, rank"));
                w.check(&what("reaction A"), a.a.as_slice(), b.a.as_slice());
                w.check(&what("reaction b"), a.b.as_slice(), b.b.as_slice());
                w.check(&what("reaction M"), a.mass.as_slice(), b.mass.as_slice());
                w.check(&what("reaction F"), a.force.as_slice(), b.force.as_slice());
                w.check(&what("λ"), a.lambda.as_slice(), b.lambda.as_slice());
                w.check(&what("A'λ"), a.reaction.as_slice(), b.reaction.as_slice());
                w.check(&what("u̇"), a.udot.as_slice(), b.udot.as_slice());
                self.reactions += 1;
            }
            (a, b) => assert_eq!(
                a.is_ok(),
                b.is_ok(),
                "{}: {:?} vs {:?}",
                what("evaluate_reaction"),
                a.err(),
                b.err()
            ),
        }
        match (
            evaluate_forces(m, *mode, *t, &mq, &mu),
            tape_forces(&self.tape, *mode, *t, &gq, &gu),
        ) {
            (Ok(a), Ok(b)) => {
                assert_eq!(
                    (a.rank, a.columns, a.determinate),
                    (b.rank, b.columns, b.determinate),
                    "{}",
                    what("forces rank")
                );
                w.check(&what("forces x"), &a.x, &b.x);
                w.check(&what("forces H"), a.basis.as_slice(), b.basis.as_slice());
                w.check(&what("forces A'λ"), a.generalized.as_slice(), b.generalized.as_slice());
                let cond = |r: &mechgen_runtime::ForcesReport| {
                    r.conditions.iter().map(|c| c.value).collect::<Vec<_>>()
                };
                w.check(&what("forces conditions"), &cond(&a), &cond(&b));
                let gaps = |r: &mechgen_runtime::ForcesReport| {
                    r.gaps.iter().map(|c| c.value).collect::<Vec<_>>()
                };
                w.check(&what("forces gaps"), &gaps(&a), &gaps(&b));
                self.forces += 1;
            }
            (a, b) => assert_eq!(
                a.is_ok(),
                b.is_ok(),
                "{}: {:?} vs {:?}",
                what("evaluate_forces"),
                a.err(),
                b.err()
            ),
        }
    }
}

/// `simulate` in the default mode, `t = 0..1`, sampled every 0.1.
fn trajectory<M: Model>(m: &M) -> (Vec<Sample>, usize, usize, Vec<EventSummary>)
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let options = SimOptions {
        mode: m.info().default_mode,
        t_end: 1.0,
        rtol: 1e-10,
        atol: 1e-12,
        sample: Some(0.1),
        ..SimOptions::default()
    };
    let mut samples = Vec::new();
    let summary = simulate(m, &options, |t, mode, q, u| {
        samples.push((t, mode, q.as_slice().to_vec(), u.as_slice().to_vec()));
        Control::Continue
    })
    .unwrap_or_else(|e| panic!("{}: {e}", m.info().name));
    let events = summary
        .events
        .iter()
        .map(|e| {
            let u_after = e.impact.as_ref().map_or(Vec::new(), |i| i.u_after.clone());
            (e.t, e.name, e.kind.as_str(), e.to_mode, u_after)
        })
        .collect();
    (samples, summary.steps, summary.rejected, events)
}

// Non-generic wrappers: inside `visit<M>` the `DefaultAllocator` bounds of `M` hide those of
// `TapeModel` from inference.
fn tape_trajectory(m: &TapeModel) -> (Vec<Sample>, usize, usize, Vec<EventSummary>) {
    trajectory(m)
}

fn tape_reaction(
    m: &TapeModel,
    mode: usize,
    t: f64,
    q: &DVector<f64>,
    u: &DVector<f64>,
) -> Result<mechgen_runtime::ReactionReport, mechgen_runtime::reaction::ReactionError> {
    evaluate_reaction(m, mode, t, q, u)
}

fn tape_forces(
    m: &TapeModel,
    mode: usize,
    t: f64,
    q: &DVector<f64>,
    u: &DVector<f64>,
) -> Result<mechgen_runtime::ForcesReport, mechgen_runtime::SimError> {
    evaluate_forces(m, mode, t, q, u)
}

impl Compare {
    fn visit<M: Model>(mut self, mut m: M) -> (usize, usize, Compare)
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let name = m.info().name;
        let mut rng = Rng::new(7);
        let mut compared = self.methods(&m, &mut rng);
        // With changed parameters: the generated code recomputes its hoisted parts.
        for (i, p) in m.info().parameters.iter().enumerate() {
            let v = p.default * 1.1 + 0.01;
            m.set_param(i, v);
            self.tape.set_param(i, v);
        }
        compared += self.methods(&m, &mut rng);
        for (i, p) in m.info().parameters.iter().enumerate() {
            m.set_param(i, p.default);
            self.tape.set_param(i, p.default);
        }

        let (a, steps, rejected, events) = trajectory(&m);
        let (b, gsteps, grejected, gevents) = tape_trajectory(&self.tape);
        assert_eq!((steps, rejected), (gsteps, grejected), "{name}: steps, rejected");
        assert_eq!(a.len(), b.len(), "{name}: samples");
        assert_eq!(events.len(), gevents.len(), "{name}: events {events:?} vs {gevents:?}");
        for ((ta, na, ka, ma, ua), (tb, nb, kb, mb, ub)) in events.iter().zip(&gevents) {
            assert_eq!((na, ka, ma), (nb, kb, mb), "{name}: event name, kind, mode after");
            self.worst.check(&format!("{name}: event {na} t"), &[*ta], &[*tb]);
            self.worst.check(&format!("{name}: {ka} {na} u after"), ua, ub);
        }
        for (sa, sb) in a.iter().zip(&b) {
            // Grid samples at the same times; event times (a switch is reported there) to
            // round-off.
            assert_eq!(sa.1, sb.1, "{name}: sample mode at t = {}", sa.0);
            self.worst.check(&format!("{name}: sample time"), &[sa.0], &[sb.0]);
            let what = format!("{name} trajectory t = {}", sa.0);
            self.worst.check(&format!("{what}: q"), &sa.2, &sb.2);
            self.worst.check(&format!("{what}: u"), &sa.3, &sb.3);
        }
        for s in a.iter().step_by(3) {
            self.reactions(&m, s);
        }
        (compared, a.len(), self)
    }
}

#[test]
fn interpreted_backend_agrees_with_generated_code() {
    let mut overall: f64 = 0.0;
    for entry in crate::common::every_model() {
        let (info, name, path) = (entry.info, entry.info.name, entry.file);
        let source = std::fs::read_to_string(path).unwrap();
        let tape = verified(path, &source).interpret();
        let has_contacts = !info.contacts.is_empty();
        let worst = Worst { value: 0.0, what: String::new() };
        let compare = Compare { tape, worst, reactions: 0, forces: 0 };
        let (compared, samples, c) = compare.visit(Erased((entry.new)()));
        let worst = c.worst;
        println!(
            "{name}: {compared} mode evaluations, {samples} trajectory samples, {} reactions, {} force reports; largest difference {:.2e} ({})",
            c.reactions, c.forces, worst.value, worst.what
        );
        // 11 samples on the grid, and two more (before and after) at each mode switch.
        assert!(compared >= 20 && samples >= 11 && c.reactions >= 4);
        assert!(!has_contacts || c.forces >= 4, "{name}: physical forces compared");
        overall = overall.max(worst.value);
    }
    println!("largest difference over all models: {overall:.2e}");
}

/// The sphere compiled by `model!` (`tests/it/macro_model.rs`) against the interpreter, as every
/// model the build script compiles is.
#[test]
fn interpreted_backend_agrees_with_the_macros_model() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/sphere_skew_lines.toml");
    let source = std::fs::read_to_string(path).unwrap();
    let tape = verified(path, &source).interpret();
    let worst = Worst { value: 0.0, what: String::new() };
    let compare = Compare { tape, worst, reactions: 0, forces: 0 };
    // The point is the macro's own type: boxed here, its `DynModel` code is compiled in this
    // binary (it is in no registry).
    let by_macro = crate::macro_model::by_macro::sphere_skew_lines::Model::default();
    let (compared, samples, c) = compare.visit(Erased(mechgen_runtime::dynamic::boxed(by_macro)));
    println!(
        "sphere by model!: {compared} mode evaluations, {samples} trajectory samples, {} reactions, {} force reports; largest difference {:.2e} ({})",
        c.reactions, c.forces, c.worst.value, c.worst.what
    );
    assert!(compared >= 20 && samples >= 11 && c.reactions >= 4 && c.forces >= 4);
}

/// A model file through every stage of the generator up to its checks at the initial state.
fn verified(path: &str, source: &str) -> Verified {
    mechgen_codegen::load_verified(path, source).unwrap_or_else(|e| panic!("{e}"))
}
