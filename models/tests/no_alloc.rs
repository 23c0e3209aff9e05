//! The hot path does not allocate: evaluating a model and its reaction (`ModeRhs::eval`: `q̇`,
//! `M`, `F`, `A`, `b`, the pivoted or unpivoted factorization, `u̇`), and whole Dormand–Prince
//! integrations with it, make no heap allocation once the buffers exist (the first evaluation,
//! uncounted, makes the dense `M` and `A` of a model without packed forms) — for generated models
//! (fixed sizes, and `Dyn` ones solved block by block from the packed inputs) and for the
//! interpreted backend (`TapeModel`: tapes evaluated into slot buffers allocated once, `M`
//! factored in recycled storage, a ladder of loops in band storage).
//! Neither does tracking the declared invariants (`InvariantCheck::track`), nor the checks of the
//! declared reactions at an accepted state (`ContactForces::solve`: the covered part of `A'λ`,
//! the fit per contact, the checkability of the conditions on `null(H)`), nor an impact jump
//! (`ImpactSolver::jump`).
//!
//! The allocation counter is process-wide, so this binary has no test harness (`harness = false`
//! in Cargo.toml): libtest's main thread allocates when a test ends (its result, its line of
//! output), and under load that landed in another test's counted region (one allocation in all
//! three counted runs of the sphere in S4, once, in a CI run on a loaded machine). Here `main`
//! runs the checks one after the other on its one thread, and nothing else runs while one counts.

use mechgen_codegen::TapeModel;
use mechgen_models::{models, pendulum, sphere_skew_lines as sphere};
use mechgen_runtime::contact::{ContactForces, ImpactSolver};
use mechgen_runtime::init::consistent_initial_values;
use mechgen_runtime::integrate::{
    on_step, Dop853, Dopri5, Integrator, IntegratorOptions, Radau5, Rk4, StepObserver,
};
use mechgen_runtime::invariants::InvariantCheck;
use mechgen_runtime::motion::{join_state, ModeRhs};
use mechgen_runtime::nalgebra::{DefaultAllocator, OVector, U1};
use mechgen_runtime::projection::{ManifoldProjection, ProjectionOptions};
use mechgen_runtime::{Control, Model, ModelAllocator};
use stats_alloc::{Region, StatsAlloc, INSTRUMENTED_SYSTEM};

/// The sphere compiled by `mechgen_macros::model!` (the same module as the build script's).
mod by_macro {
    mechgen_macros::model!("sphere_skew_lines.toml");
}
use std::alloc::System;

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// The checks, run in this order on the main thread; a failure panics (exit code 101).
const CHECKS: [(&str, fn()); 6] = [
    ("evaluation_and_reaction_do_not_allocate", evaluation_and_reaction_do_not_allocate),
    ("tracking_invariants_does_not_allocate", tracking_invariants_does_not_allocate),
    (
        "checking_the_declared_reactions_does_not_allocate",
        checking_the_declared_reactions_does_not_allocate,
    ),
    (
        "every_integrator_with_stabilization_does_not_allocate",
        every_integrator_with_stabilization_does_not_allocate,
    ),
    ("impact_jumps_do_not_allocate", impact_jumps_do_not_allocate),
    ("timed_work_through_dyn_does_not_allocate", timed_work_through_dyn_does_not_allocate),
];

/// What `mechgen bench` times through `dyn DynModel` (the registry's models, as the command line
/// has them): the right-hand side, the model functions, the reaction solve and a step repeated
/// by `Work::repeat` allocate nothing, so the loop it times is the hot path itself.
fn timed_work_through_dyn_does_not_allocate() {
    use mechgen_runtime::dynamic::Benchmark;
    for name in ["sphere_skew_lines", "pendulums_40", "loop_chain_3"] {
        let entry = mechgen_runtime::CompiledModel::find(models(), name).expect("compiled model");
        let model = (entry.new)();
        let mode = entry.info.default_mode;
        for what in [
            Benchmark::Rhs,
            Benchmark::ModelFunctions,
            Benchmark::Reaction,
            Benchmark::Step { h: 1e-3 },
        ] {
            let mut work = model.benchmark(what, mode).unwrap();
            work.repeat(10); // the first calls may still grow a buffer
            let n = counted(|| {
                work.repeat(1000);
            });
            assert_eq!(n, 0, "{name} {what:?}: {n} allocations in 1000 repetitions");
        }
    }
}

fn main() {
    // `cargo test -- FILTER` passes its arguments on: run the checks whose name contains one.
    let filters: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    let selected = CHECKS.iter().filter(|(name, _)| {
        filters.is_empty() || filters.iter().any(|f| name.contains(f.as_str()))
    });
    let mut ran = 0;
    for (name, check) in selected {
        check();
        println!("no_alloc: {name} ... ok");
        ran += 1;
    }
    println!("no_alloc: {ran} checks passed");
}
/// Allocations made by 1000 right-hand-side calls and by a 2-second integration in `mode`, with
/// the model's build-time reaction kernel (where it has one).
fn allocations<M: Model>(model: &M, mode: usize) -> (usize, usize)
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    allocations_with(model, mode, true)
}

/// The same, through the kernel or always through the generic `ReactionSolver`.
fn allocations_with<M: Model>(model: &M, mode: usize, kernel: bool) -> (usize, usize)
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let d = model.dims();
    let init = consistent_initial_values(model, mode, 0.0, &Default::default()).unwrap();
    let mut x = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    join_state(&init.q, &init.u, &mut x);
    let mut xdot = x.clone();
    let mut rhs = ModeRhs::new(model, mode, Default::default());
    rhs.use_kernel = kernel;
    let mut dopri = Dopri5::new(d.x, IntegratorOptions::with_tolerances(1e-10, 1e-10));
    rhs.eval(0.0, &x, &mut xdot).unwrap(); // warm-up outside the counted region

    let per_call = counted(|| {
        for k in 0..1000 {
            x[0] += 1e-9 * k as f64;
            rhs.eval(0.0, &x, &mut xdot).unwrap();
        }
    });

    let integration = counted(|| {
        join_state(&init.q, &init.u, &mut x);
        let mut steps = 0;
        let outcome = dopri.integrate(
            0.0,
            &x,
            2.0,
            |t, x, xdot| rhs.eval(t, x, xdot),
            on_step(|_| {
                steps += 1;
                Control::Continue
            }),
        );
        assert!(outcome.is_ok() && steps > 10);
    });
    assert_eq!(
        rhs.used_kernel(),
        kernel && model.info().modes[mode].kernel,
        "which reaction path was measured"
    );
    (per_call, integration)
}

/// Heap allocations made while `f` runs, the fewest of up to three runs: a first run may still
/// grow a buffer that is then kept; an allocation on the measured path shows in every run.
fn counted(mut f: impl FnMut()) -> usize {
    let mut fewest = usize::MAX;
    for _ in 0..3 {
        let region = Region::new(GLOBAL);
        f();
        fewest = fewest.min(region.change().allocations);
        if fewest == 0 {
            break;
        }
    }
    fewest
}

fn tape_model(name: &str) -> TapeModel {
    let path = mechgen_runtime::CompiledModel::find(models(), name).expect("compiled model").file;
    let source = std::fs::read_to_string(path).unwrap();
    let verified = mechgen_codegen::load_verified(path, &source).unwrap_or_else(|e| panic!("{e}"));
    verified.interpret()
}

fn evaluation_and_reaction_do_not_allocate() {
    let s = sphere::Model::default();
    for name in ["S1", "S2", "S4"] {
        let mode = sphere::INFO.mode_index(name).unwrap();
        assert_eq!(
            allocations(&s, mode),
            (0, 0),
            "sphere {name}: heap allocations (per 1000 calls, per integration)"
        );
        assert_eq!(
            allocations_with(&s, mode, false),
            (0, 0),
            "sphere {name}, generic reaction solve"
        );
    }
    let s = by_macro::sphere_skew_lines::Model::default();
    for name in ["S1", "S2", "S4"] {
        let mode = s.info().mode_index(name).unwrap();
        assert_eq!(allocations(&s, mode), (0, 0), "sphere {name} compiled by model!");
    }
    assert_eq!(allocations(&pendulum::Model::default(), 0), (0, 0), "pendulum");
    assert_eq!(
        allocations(&mechgen_models::sliding_pendulum::Model::default(), 0),
        (0, 0),
        "sliding pendulum (constant M)"
    );
    // A reaction kernel solved block by block (three blocks, one of rank 1).
    assert_eq!(
        allocations(&mechgen_models::side_by_side_pendulums::Model::default(), 0),
        (0, 0),
        "side_by_side_pendulums (kernel by blocks)"
    );

    // The interpreted backend, same checks.
    let s = tape_model("sphere_skew_lines");
    for name in ["S1", "S2", "S4"] {
        let mode = s.info().mode_index(name).unwrap();
        assert_eq!(allocations(&s, mode), (0, 0), "interpreted sphere {name}");
    }
    for name in ["pendulum", "knife_edge", "disk_on_circle", "particle_on_circle"] {
        let m = tape_model(name);
        assert_eq!(allocations(&m, m.info().default_mode), (0, 0), "interpreted {name}");
    }

    // The block solve from the packed inputs (a diagonal `M` as its diagonal, `A` over the row
    // patterns): forty one-row blocks (generated, `Dyn`), and a ladder of twelve loops in band
    // storage (interpreted).
    let p = mechgen_models::pendulums_40::Model::default();
    assert_eq!(allocations(&p, p.info().default_mode), (0, 0), "pendulums_40 (blocks)");
    let source = mechgen_codegen::family::loop_chain(12);
    let ladder = mechgen_codegen::load_verified("loop_chain_12.toml", &source).unwrap().interpret();
    assert_eq!(
        allocations(&ladder, ladder.info().default_mode),
        (0, 0),
        "interpreted loop_chain_12 (band storage)"
    );
}

/// Allocations made by 1000 `InvariantCheck::track` calls (after `new` and `start`, which may
/// allocate), at states moving away from the initial one.
fn tracker_allocations<M: Model>(model: &M) -> usize
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let mode = model.info().default_mode;
    let init = consistent_initial_values(model, mode, 0.0, &Default::default()).unwrap();
    let mut check = InvariantCheck::new(model);
    assert!(!check.is_empty(), "{} declares invariants", model.info().name);
    check.start(model, 0.0, &init.q, &init.u);
    let mut u = init.u.clone();
    let count = counted(|| {
        for k in 0..1000 {
            u[0] += 1e-9 * k as f64;
            let _ = check.track(model, 1e-3 * k as f64, &init.q, &u);
        }
    });
    assert!(check.report(model.info()).iter().all(|r| r.max_deviation > 0.0), "the states moved");
    count
}

fn tracking_invariants_does_not_allocate() {
    assert_eq!(tracker_allocations(&pendulum::Model::default()), 0, "pendulum");
    assert_eq!(tracker_allocations(&sphere::Model::default()), 0, "sphere");
    assert_eq!(tracker_allocations(&tape_model("pendulum")), 0, "interpreted pendulum");
    assert_eq!(tracker_allocations(&tape_model("sphere_skew_lines")), 0, "interpreted sphere");
}

/// Allocations made by 1000 `ContactForces::solve` calls with the fit per contact (after `new`),
/// at states moving away from the initial one of `mode`.
fn contact_force_allocations<M: Model>(model: &M, mode: usize) -> usize
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let init = consistent_initial_values(model, mode, 0.0, &Default::default()).unwrap();
    let d = model.dims();
    let mut x = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    join_state(&init.q, &init.u, &mut x);
    let mut xdot = x.clone();
    let mut rhs = ModeRhs::new(model, mode, Default::default());
    rhs.eval(0.0, &x, &mut xdot).unwrap();
    let reaction = rhs.reaction().clone();
    let mut forces = ContactForces::new(model, Default::default(), Default::default());
    let mut u = init.u.clone();
    let count = counted(|| {
        for k in 0..1000 {
            u[0] += 1e-9 * k as f64;
            forces.solve(model, mode, 0.0, &init.q, &u, &reaction, None, true).unwrap();
        }
    });
    assert!(forces.worst_residual().is_some(), "{}: the contacts were fitted", model.info().name);
    count
}

fn checking_the_declared_reactions_does_not_allocate() {
    let s = sphere::Model::default();
    // S1: indeterminate (the null space, the conditions moved along it); S2: two contacts (λ, a
    // fit per contact).
    for name in ["S1", "S2", "S4"] {
        let mode = sphere::INFO.mode_index(name).unwrap();
        assert_eq!(contact_force_allocations(&s, mode), 0, "sphere {name}");
        assert_eq!(
            contact_force_allocations(&tape_model("sphere_skew_lines"), mode),
            0,
            "interpreted sphere {name}"
        );
    }
}

/// An observer that projects every accepted state onto the constraint manifold.
/// (Borrows its buffers, so that making one allocates nothing.)
struct Projecting<'m, M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    model: &'m M,
    projection: &'m mut ManifoldProjection<M>,
    q: &'m mut OVector<f64, M::Q>,
    u: &'m mut OVector<f64, M::U>,
    steps: usize,
}

impl<M: Model> StepObserver<M::X, mechgen_runtime::SimError> for Projecting<'_, M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    fn project(
        &mut self,
        t: f64,
        x: &mut OVector<f64, M::X>,
    ) -> Result<bool, mechgen_runtime::SimError> {
        mechgen_runtime::motion::split_state(x, self.q, self.u);
        self.projection.project(self.model, t, self.q, self.u).unwrap();
        join_state(self.q, self.u, x);
        Ok(true)
    }
    fn accepted(&mut self, _step: &mechgen_runtime::integrate::Step<'_, M::X>) -> Control {
        self.steps += 1;
        Control::Continue
    }
}

/// Allocations of a 1-second integration of `mode` with integrator `I` (built outside the counted
/// region), with Baumgarte's terms in the right-hand side and a projection after every step.
fn integrator_allocations<I: Integrator<M::X>, M: Model>(
    model: &M,
    mode: usize,
    options: IntegratorOptions,
) -> usize
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let d = model.dims();
    let init = consistent_initial_values(model, mode, 0.0, &Default::default()).unwrap();
    let mut x = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    join_state(&init.q, &init.u, &mut x);
    let mut rhs = ModeRhs::new(model, mode, Default::default()).with_baumgarte(5.0, 5.0);
    let mut integrator = I::new(d.x, options);
    let mut projection =
        ManifoldProjection::new(model, mode, ProjectionOptions::default(), Default::default());
    let (mut q, mut u) = (init.q.clone(), init.u.clone());
    let mut xdot = x.clone();
    rhs.eval(0.0, &x, &mut xdot).unwrap(); // warm-up outside the counted region
    counted(|| {
        let obs = Projecting { model, projection: &mut projection, q: &mut q, u: &mut u, steps: 0 };
        let outcome = integrator.integrate(0.0, &x, 1.0, |t, x, xdot| rhs.eval(t, x, xdot), obs);
        assert!(outcome.is_ok_and(|o| o.stats.accepted > 5), "integration failed or too short");
    })
}

fn every_integrator_with_stabilization_does_not_allocate() {
    let s = sphere::Model::default();
    let tol = IntegratorOptions::with_tolerances(1e-8, 1e-8);
    for name in ["S2", "S1"] {
        let mode = sphere::INFO.mode_index(name).unwrap();
        assert_eq!(
            integrator_allocations::<Rk4<_>, _>(&s, mode, IntegratorOptions::fixed_step(1e-2)),
            0,
            "rk4, sphere {name}"
        );
        assert_eq!(
            integrator_allocations::<Dopri5<_>, _>(&s, mode, tol),
            0,
            "dopri5, sphere {name}"
        );
        assert_eq!(
            integrator_allocations::<Dop853<_>, _>(&s, mode, tol),
            0,
            "dop853, sphere {name}"
        );
        assert_eq!(
            integrator_allocations::<Radau5<_>, _>(&s, mode, tol),
            0,
            "radau5, sphere {name}"
        );
    }
}

/// 1000 impact jumps (`ImpactSolver::jump`) of the seed's sphere at its
/// initial state in S1 (8 rows of rank 5): the rows of `A` as impact rows, plastic.
fn impact_jumps_do_not_allocate() {
    let s = sphere::Model::default();
    let mode = s.info().mode_index("S1").unwrap();
    let init = consistent_initial_values(&s, mode, 0.0, &Default::default()).unwrap();
    let d = s.dims();
    let mut mass = mechgen_runtime::nalgebra::OMatrix::<f64, _, _>::zeros_generic(d.u, d.u);
    let mut a = mechgen_runtime::nalgebra::OMatrix::<f64, _, _>::zeros_generic(d.c, d.u);
    let mut b = OVector::<f64, _>::zeros_generic(d.c, U1);
    s.mass(0.0, &init.q, &mut mass);
    let rows = s.constraint_accel(mode, 0.0, &init.q, &init.u, &mut a, &mut b);
    let v_plus = OVector::<f64, _>::zeros_generic(d.c, U1);
    let mut impact = ImpactSolver::new(d.u, d.c, Default::default());
    let mut u = init.u;
    u[0] -= 0.5;
    impact.jump(rows, &mass, &a, &u, &v_plus).unwrap();
    let count = counted(|| {
        for k in 0..1000 {
            u[1] += 1e-9 * k as f64;
            impact.jump(rows, &mass, &a, &u, &v_plus).unwrap();
        }
    });
    assert_eq!(count, 0, "impact jumps (sphere S1, 8 rows) allocated");
}
