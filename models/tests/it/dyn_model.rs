//! The compiled models as values: the registry (`mechgen_models::models()`) and `dyn DynModel`,
//! through which the command line and the studies run them. A run through `dyn DynModel` must be
//! the run on the concrete type, bit for bit (it is the same monomorphised code, dispatched
//! once); the model functions by slices must be the concrete ones; the registry must describe
//! what it builds.

use crate::common::Rng;
use mechgen_models::{bouncing_ball, models, pendulums_40, rocking_block, sphere_skew_lines};
use mechgen_runtime::nalgebra::{DefaultAllocator, OMatrix, OVector, U1};
use mechgen_runtime::{
    simulate, CompiledModel, Control, DynModel, Erased, InitialOverrides, Model, ModelAllocator,
    SimOptions,
};

/// Every state the observer saw: `(t, mode, q, u)`.
type Trace = Vec<(f64, usize, Vec<f64>, Vec<f64>)>;

fn concrete_run<M: Model>(model: &M, options: &SimOptions) -> (Trace, String)
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let mut trace = Trace::new();
    let summary = simulate(model, options, |t, mode, q, u| {
        trace.push((t, mode, q.as_slice().to_vec(), u.as_slice().to_vec()));
        Control::Continue
    })
    .unwrap();
    let figures = format!("{:?}", summary.figures.events)
        + &format!(
            "{} {} {} {:?} {:?}",
            summary.steps,
            summary.rhs_evals,
            summary.t,
            summary.max_constraint_residual,
            summary.q.as_slice()
        );
    (trace, figures)
}

fn dyn_run(model: &dyn DynModel, options: &SimOptions) -> (Trace, String) {
    let mut trace = Trace::new();
    let mut observer = |t: f64, mode: usize, q: &[f64], u: &[f64]| {
        trace.push((t, mode, q.to_vec(), u.to_vec()));
        Control::Continue
    };
    let summary = model.simulate(options, InitialOverrides::default(), &mut observer).unwrap();
    let figures = format!("{:?}", summary.figures.events)
        + &format!(
            "{} {} {} {:?} {:?}",
            summary.steps, summary.rhs_evals, summary.t, summary.max_constraint_residual, summary.q
        );
    (trace, figures)
}

fn entry(name: &str) -> &'static CompiledModel {
    CompiledModel::find(models(), name).unwrap_or_else(|| panic!("{name} is compiled"))
}

/// A run through the registry's `dyn DynModel` takes the steps of the run on the concrete type:
/// every observed state, every event, the counts, bit for bit. Models with releases (the sphere),
/// impacts (the ball, the block) and `Dyn` sizes (40 pendulums).
#[test]
fn a_run_through_dyn_is_the_concrete_run_bit_for_bit() {
    fn check<M: Model + Default>(mode: &str, t_end: f64)
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let concrete = M::default();
        let info = concrete.info();
        let options =
            SimOptions { mode: info.mode_index(mode).unwrap(), t_end, ..SimOptions::default() };
        let dynamic = (entry(info.name).new)();
        let (a, fa) = concrete_run(&concrete, &options);
        let (b, fb) = dyn_run(&*dynamic, &options);
        assert!(a.len() > 10, "{}: {} states", info.name, a.len());
        assert_eq!(a, b, "{} {mode}: the observed states", info.name);
        assert_eq!(fa, fb, "{} {mode}: events and figures", info.name);
    }
    check::<sphere_skew_lines::Model>("S2", 10.0);
    check::<sphere_skew_lines::Model>("S1", 2.0);
    check::<bouncing_ball::Model>("flight", 3.0);
    check::<rocking_block::Model>("on_A", 2.0);
    check::<pendulums_40::Model>("swinging", 1.0);
}

/// The registry: one entry per model, each building the model it describes, from the file it
/// names, unchanged since the build.
#[test]
fn the_registry_builds_what_it_describes() {
    let mut names: Vec<&str> = models().iter().map(|m| m.info.name).collect();
    let count = names.len();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), count, "names are unique");
    for entry in models() {
        let model = (entry.new)();
        assert!(std::ptr::eq(model.info(), entry.info), "{}", entry.info.name);
        let d = model.dims();
        assert_eq!(d.q.0, entry.info.coordinates.len());
        assert_eq!(d.u.0, entry.info.velocities.len());
        assert_eq!(d.x.0, d.q.0 + d.u.0);
        for (i, p) in entry.info.parameters.iter().enumerate() {
            assert_eq!(model.param(i), p.default, "{} {}", entry.info.name, p.name);
        }
        let text = std::fs::read(entry.file).unwrap();
        assert_eq!(mechgen_codegen::fnv1a(&text), entry.file_hash, "{}", entry.file);
    }
    assert!(CompiledModel::find(models(), "no_such_model").is_none());
}

/// The model functions through `dyn DynModel` (and through [`Erased`], which hands them to
/// generic code as a `Model` with `Dyn` sizes) are the concrete ones, bit for bit; a parameter set
/// through the vtable is the model's.
#[test]
fn the_model_functions_by_slices_are_the_concrete_ones() {
    let mut concrete = sphere_skew_lines::Model::default();
    let mut erased = Erased((entry("sphere_skew_lines").new)());
    // Through the vtable itself, too: the parameter and the functions by slices.
    let mut dynamic = (entry("sphere_skew_lines").new)();
    let g = sphere_skew_lines::INFO.parameters.iter().position(|p| p.name == "g").unwrap();
    concrete.set_param(g, 3.5);
    erased.set_param(g, 3.5);
    dynamic.set_param(g, 3.5);
    assert_eq!((erased.param(g), dynamic.param(g)), (3.5, 3.5));
    let d = Model::dims(&concrete);
    let (nu, nc) = (sphere_skew_lines::N, sphere_skew_lines::NC);
    let mut rng = Rng::new(3);
    for _ in 0..10 {
        let t = rng.uniform(0.0, 1.0);
        let q = OVector::<f64, _>::from_fn_generic(d.q, U1, |_, _| rng.uniform(-1.0, 1.0));
        let u = OVector::<f64, _>::from_fn_generic(d.u, U1, |_, _| rng.uniform(-1.0, 1.0));
        let (dq, du) = (
            mechgen_runtime::nalgebra::DVector::from_column_slice(q.as_slice()),
            mechgen_runtime::nalgebra::DVector::from_column_slice(u.as_slice()),
        );
        let mut m = OMatrix::<f64, _, _>::zeros_generic(d.u, d.u);
        let mut em = mechgen_runtime::nalgebra::DMatrix::zeros(nu, nu);
        concrete.mass(t, &q, &mut m);
        erased.mass(t, &dq, &mut em);
        assert_eq!(m.as_slice(), em.as_slice());
        let mut f = OVector::<f64, _>::zeros_generic(d.u, U1);
        let mut ef = mechgen_runtime::nalgebra::DVector::zeros(nu);
        concrete.force(t, &q, &u, &mut f);
        erased.force(t, &dq, &du, &mut ef);
        assert_eq!(f.as_slice(), ef.as_slice());
        let mut sf = vec![0.0; nu];
        dynamic.force(t, q.as_slice(), u.as_slice(), &mut sf);
        assert_eq!(f.as_slice(), &sf[..]);
        for mode in 0..sphere_skew_lines::INFO.modes.len() {
            let mut a = OMatrix::<f64, _, _>::from_element_generic(d.c, d.u, 7.0);
            let mut b = OVector::<f64, _>::from_element_generic(d.c, U1, 7.0);
            let mut ea = mechgen_runtime::nalgebra::DMatrix::from_element(nc, nu, 7.0);
            let mut eb = mechgen_runtime::nalgebra::DVector::from_element(nc, 7.0);
            let rows = concrete.constraint_accel(mode, t, &q, &u, &mut a, &mut b);
            assert_eq!(erased.constraint_accel(mode, t, &dq, &du, &mut ea, &mut eb), rows);
            // The rows below the mode's are left as they were, through the slices too.
            assert_eq!(a.as_slice(), ea.as_slice(), "mode {mode}");
            assert_eq!(b.as_slice(), eb.as_slice(), "mode {mode}");
        }
    }
}
