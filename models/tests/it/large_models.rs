//! The constraint families of `mechgen_codegen::family`, compiled by `build.rs`, against their
//! known answers: each of `n` independent pendulums keeps its own exact period (`pendulums_40`
//! is beyond the fixed-size limit: `Dyn` dimensions, 40 blocks of one row, no reaction
//! kernel), one pendulum held by 40 copies of its rod moves as the pendulum with one, and the
//! ladder of closed loops keeps its energy and its rods (with 12 loops, interpreted: its 36
//! rows are one block in band storage).

use std::f64::consts::PI;

use crate::common::{model, simulate};
use mechgen_models::{pendulums_3, pendulums_40, redundant_pendulum_40};
use mechgen_runtime::motion::{join_state, ModeRhs};
use mechgen_runtime::nalgebra::{DefaultAllocator, OVector, U1};
use mechgen_runtime::reaction::{takes_band, ReactionOptions};
use mechgen_runtime::{
    Control, DynModel, Erased, Model, ModelAllocator, ModelInfo, RunFigures, SimOptions,
};

/// The complete elliptic integral of the first kind `K(k)`, by the arithmetic-geometric mean:
/// `K = π / (2 AGM(1, √(1 − k²)))`.
pub(crate) fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - k * k).sqrt());
    // Quadratic convergence: a few steps reach round-off, where a and b may keep swapping
    // their last bits, so the loop is bounded.
    for _ in 0..64 {
        if (a - b).abs() <= 4.0 * f64::EPSILON * a {
            break;
        }
        (a, b) = ((a + b) / 2.0, (a * b).sqrt());
    }
    PI / (2.0 * a)
}

/// The exact period of a plane pendulum of length `l` released at rest at the angle `theta`.
pub(crate) fn period(l: f64, g: f64, theta: f64) -> f64 {
    4.0 * (l / g).sqrt() * elliptic_k((theta / 2.0).sin())
}

fn options(info: &ModelInfo, t_end: f64) -> SimOptions {
    SimOptions {
        mode: info.default_mode,
        t_end,
        rtol: 1e-11,
        atol: 1e-12,
        sample: Some(1e-3),
        ..Default::default()
    }
}

/// The times at which the sampled `x(t)` changes sign, each from the cubic Hermite interpolant
/// of the samples on both sides (values `x`, slopes `v`), refined by bisection.
pub(crate) fn crossings(samples: &[(f64, f64, f64)]) -> Vec<f64> {
    let mut out = Vec::new();
    for w in samples.windows(2) {
        let ((t0, x0, v0), (t1, x1, v1)) = (w[0], w[1]);
        if x0.signum() == x1.signum() || x0 == 0.0 {
            continue;
        }
        let h = t1 - t0;
        let at = |s: f64| {
            let (s2, s3) = (s * s, s * s * s);
            (2.0 * s3 - 3.0 * s2 + 1.0) * x0
                + (s3 - 2.0 * s2 + s) * h * v0
                + (-2.0 * s3 + 3.0 * s2) * x1
                + (s3 - s2) * h * v1
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = (lo + hi) / 2.0;
            if at(mid).signum() == x0.signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        out.push(t0 + h * (lo + hi) / 2.0);
    }
    out
}

/// Runs `model` (every bob `k` of `n` at `(q[2k], q[2k+1])`) and returns each bob's period
/// measured from the crossings of `x = 0` (two crossings half a period apart).
fn measured_periods(model: &dyn DynModel, n: usize, t_end: f64) -> Vec<f64> {
    let mut samples: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); n];
    let summary = simulate(model, &options(model.info(), t_end), |t, _, q, u| {
        for (k, s) in samples.iter_mut().enumerate() {
            s.push((t, q[2 * k], u[2 * k]));
        }
        Control::Continue
    })
    .unwrap_or_else(|e| panic!("{}: {e}", model.info().name));
    assert!(!summary.stopped && (summary.t - t_end).abs() < 1e-12, "the run reached t_end");
    assert!(
        summary.max_constraint_residual.position < 1e-8,
        "{:?}",
        summary.max_constraint_residual
    );
    samples
        .iter()
        .map(|s| {
            let c = crossings(s);
            assert!(c.len() >= 2, "two crossings of x = 0: {c:?}");
            2.0 * (c[1] - c[0])
        })
        .collect()
}

fn assert_periods(name: &str, n: usize, measured: &[f64]) {
    let (l, g, theta0) = (1.0, 9.81, 1.0); // the family's defaults
    for (k, &t) in measured.iter().enumerate() {
        let exact = period(l, g, theta0 * (k + 1) as f64 / n as f64);
        let rel = (t - exact).abs() / exact;
        assert!(rel < 1e-8, "{name}: bob {}: period {t} against {exact} (relative {rel:e})", k + 1);
    }
    println!(
        "{name}: {n} periods from {:.9} to {:.9}, each within 1e-8 of K",
        measured[0],
        measured[n - 1]
    );
}

#[test]
fn every_pendulum_keeps_its_own_period() {
    assert!(pendulums_40::INFO.modes[0].blocks.len() == 40, "40 blocks of one row");
    assert!(!pendulums_40::INFO.modes[0].kernel, "beyond the kernel's rows");
    assert!(pendulums_3::INFO.modes[0].kernel, "3 rows: a reaction kernel");
    // The largest amplitude (1 rad) has the longest period, 2.1 s; two crossings by 1.7 s.
    let p3 = measured_periods(&*model("pendulums_3"), 3, 1.8);
    assert_periods("pendulums_3", 3, &p3);
    let p40 = measured_periods(&*model("pendulums_40"), 40, 1.8);
    assert_periods("pendulums_40", 40, &p40);
}

#[test]
fn forty_copies_of_a_rod_move_the_bob_as_one() {
    let info = &redundant_pendulum_40::INFO;
    assert_eq!(info.modes[0].rows, 40);
    let model = model("redundant_pendulum_40");
    let mut samples = Vec::new();
    let summary = simulate(&*model, &options(info, 1.8), |t, _, q, u| {
        samples.push((t, q[0], u[0]));
        Control::Continue
    })
    .unwrap();
    assert_eq!((summary.min_rank, summary.max_rank), (1, 1), "40 rows of rank 1");
    let c = crossings(&samples);
    let (t, exact) = (2.0 * (c[1] - c[0]), period(1.0, 9.81, 1.0));
    assert!((t - exact).abs() < 1e-8 * exact, "period {t} against {exact}");
}

/// A ladder's run kept its energy to 1e-8 (relative), its rods (`|φ|`, `|Ȧ|` below 1e-8) and
/// the rank of its `rods` independent rows (`summary`: a run's figures, of either summary).
fn assert_ladder_holds(what: &str, summary: &RunFigures, rods: usize) {
    let energy = summary.invariants.iter().find(|i| i.name == "energy").unwrap();
    let residual = &summary.max_constraint_residual;
    println!(
        "{what}: energy {} ± {:e}, max |φ| {:e}, max |Ȧ| {:e}",
        energy.initial, energy.max_deviation, residual.position, residual.velocity
    );
    assert!(energy.max_deviation < 1e-8 * energy.initial.abs(), "{what}: energy drifts");
    assert!(residual.position < 1e-8, "{what}: |φ|");
    assert!(residual.velocity < 1e-8, "{what}: |Ȧ|");
    assert_eq!((summary.min_rank, summary.max_rank), (rods, rods), "{what}: independent rods");
}

#[test]
fn the_ladder_of_loops_keeps_its_energy_and_its_rods() {
    let model = model("loop_chain_3");
    let opts = SimOptions { sample: Some(0.05), ..options(model.info(), 5.0) };
    let mut lowest_x = f64::INFINITY;
    let summary = simulate(&*model, &opts, |_, _, q, _| {
        lowest_x = lowest_x.min(q[0]);
        Control::Continue
    })
    .unwrap();
    assert_ladder_holds("loop_chain_3 over t = 0..5", &summary, 9);
    assert!(lowest_x < -0.1, "the ladder swings through the vertical (from x = 0.56): {lowest_x}");
}

/// Twelve loops: 36 rods in one block of bandwidth 3, which the reaction solve factors in band
/// storage at every right-hand side; the run keeps the energy and the rods as the short
/// ladder does.
#[test]
fn a_long_ladder_is_solved_in_band_storage() {
    let source = mechgen_codegen::family::loop_chain(12);
    let model = mechgen_codegen::load_verified("loop_chain_12.toml", &source).unwrap().interpret();
    let mode = &model.info().modes[model.info().default_mode];
    assert_eq!((mode.rows, mode.blocks.len()), (36, 1));
    assert_eq!(mode.blocks[0].bandwidth, 3);
    assert!(takes_band(&mode.blocks[0]), "36 rows of bandwidth 3 take the band path");
    let opts = SimOptions { sample: Some(0.05), ..options(model.info(), 2.0) };
    // The interpreter's model runs as itself: it has no registry entry behind `dyn DynModel`
    // (and is one type whatever its file, so its run machinery is compiled once here).
    let summary = mechgen_runtime::simulate(&model, &opts, |_, _, _, _| Control::Continue).unwrap();
    assert_ladder_holds("loop_chain_12 (interpreted) over t = 0..2", &summary, 36);
}

/// The right-hand side from the packed forms (the diagonal of `M`, `A` over the row patterns)
/// against the same right-hand side from the matrices (`ReactionInputs::use_packed = false`):
/// the same operations on the same numbers, so `ẋ` and the stats are equal bit for bit. On
/// the forty pendulums (generated: one-row blocks) and the ladder of twelve loops
/// (interpreted: one block in band storage), at the initial state and after half a second.
#[test]
fn packed_inputs_give_the_matrices_right_hand_side_bit_for_bit() {
    /// `ModeRhs` needs the `Model` trait: the generated model goes through [`Erased`] (its
    /// functions by slices, the same values; `pendulums_40` has `Dyn` sizes of its own), the
    /// interpreter's as itself. `states`: `(t, q, u)` of the run, at its start and its end.
    fn compare<M: Model>(what: &str, model: &M, states: [(f64, Vec<f64>, Vec<f64>); 2])
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let mode = model.info().default_mode;
        let options = ReactionOptions::default();
        let (mut packed, mut dense) =
            (ModeRhs::new(model, mode, options), ModeRhs::new(model, mode, options));
        dense.inputs.use_packed = false;
        let d = model.dims();
        for (t, q, u) in states {
            let q = OVector::<f64, M::Q>::from_column_slice_generic(d.q, U1, &q);
            let u = OVector::<f64, M::U>::from_column_slice_generic(d.u, U1, &u);
            let mut x = OVector::<f64, M::X>::zeros_generic(d.x, U1);
            join_state(&q, &u, &mut x);
            let (mut xp, mut xd) = (x.clone(), x.clone());
            packed.eval(t, &x, &mut xp).unwrap();
            dense.eval(t, &x, &mut xd).unwrap();
            assert_eq!(packed.inputs.forms(), (true, true), "{what}: packed forms used");
            assert_eq!(dense.inputs.forms(), (false, false), "{what}: matrices used");
            assert!(!packed.used_kernel(), "{what}: the block solve, not a kernel");
            for i in 0..x.nrows() {
                assert_eq!(xp[i].to_bits(), xd[i].to_bits(), "{what} at t = {t}: ẋ[{i}]");
            }
            assert_eq!(packed.last, dense.last, "{what} at t = {t}: stats");
        }
        assert_eq!(packed.solver.banded, dense.solver.banded, "{what}: band solves");
    }
    let forty = model("pendulums_40");
    let summary =
        simulate(&*forty, &options(forty.info(), 0.5), |_, _, _, _| Control::Continue).unwrap();
    let states =
        [(0.0, summary.initial_q, summary.initial_u), (summary.figures.t, summary.q, summary.u)];
    compare("pendulums_40", &Erased(forty), states);
    let source = mechgen_codegen::family::loop_chain(12);
    let ladder = mechgen_codegen::load_verified("loop_chain_12.toml", &source).unwrap().interpret();
    let summary = mechgen_runtime::simulate(&ladder, &options(ladder.info(), 0.5), |_, _, _, _| {
        Control::Continue
    })
    .unwrap();
    let init = (summary.init.q.as_slice().to_vec(), summary.init.u.as_slice().to_vec());
    let end = (summary.q.as_slice().to_vec(), summary.u.as_slice().to_vec());
    compare(
        "loop_chain_12 (interpreted)",
        &ladder,
        [(0.0, init.0, init.1), (summary.t, end.0, end.1)],
    );
}
