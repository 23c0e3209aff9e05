//! The right-hand side `ModeRhs::eval` of the sphere on two skew lines in mode S2 (`q̇`, `M`, `F`,
//! `A`, `b`, the reaction solve, `u̇`) at its consistent initial state, for the three backends:
//! generated (`mechgen_models::sphere_skew_lines`), interpreted (`TapeModel` of the model file)
//! and hand-written (`mechgen_studies::reference::SphereS2`). `cargo bench -p mechgen-studies --bench rhs`; the same
//! measurement as the `rhs` row of `mechgen bench sphere_skew_lines --mode S2`.

use divan::black_box;
use mechgen_models::sphere_skew_lines as generated;
use mechgen_runtime::init::consistent_initial_values;
use mechgen_runtime::motion::{join_state, ModeRhs};
use mechgen_runtime::nalgebra::{DefaultAllocator, OVector, U1};
use mechgen_runtime::reaction::ReactionOptions;
use mechgen_runtime::{InitOptions, Model, ModelAllocator};
use mechgen_studies::reference::SphereS2;

fn main() {
    divan::main();
}

/// The same sampling for the three backends: divan's automatic choice gave the generated
/// backend 100 calls per sample and the hand-written one 3200 (about 120 against 100 ns on the
/// same kernel), which measures the sampling more than the code.
const SAMPLES: u32 = 100;
const ITERS: u32 = 2000;

/// Times `ModeRhs::eval` of `model` in the mode called `mode` at its consistent initial state.
fn bench_rhs<M: Model>(bencher: divan::Bencher, model: &M, mode: &str)
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let mode = model.info().mode_index(mode).expect("mode");
    let d = model.dims();
    let init = consistent_initial_values(model, mode, 0.0, &InitOptions::default())
        .expect("initial values");
    let mut x = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    join_state(&init.q, &init.u, &mut x);
    let mut xdot = OVector::<f64, M::X>::zeros_generic(d.x, U1);
    let mut rhs = ModeRhs::new(model, mode, ReactionOptions::default());
    rhs.eval(0.0, &x, &mut xdot).expect("rhs");
    bencher.bench_local(|| {
        let r = rhs.eval(black_box(0.0), black_box(&x), &mut xdot);
        black_box((&r, &xdot));
    });
}

#[divan::bench(sample_count = SAMPLES, sample_size = ITERS)]
fn sphere_s2_generated(bencher: divan::Bencher) {
    bench_rhs(bencher, &generated::Model::default(), "S2");
}

#[divan::bench(sample_count = SAMPLES, sample_size = ITERS)]
fn sphere_s2_interpreted(bencher: divan::Bencher) {
    let path = mechgen_runtime::CompiledModel::find(mechgen_models::models(), "sphere_skew_lines")
        .expect("a compiled model")
        .file;
    let source = std::fs::read_to_string(path).expect("read the model file");
    let verified = mechgen_codegen::load_verified(path, &source).expect("model file");
    bench_rhs(bencher, &verified.interpret(), "S2");
}

#[divan::bench(sample_count = SAMPLES, sample_size = ITERS)]
fn sphere_s2_hand_written(bencher: divan::Bencher) {
    bench_rhs(bencher, &SphereS2::default(), "S2");
}
