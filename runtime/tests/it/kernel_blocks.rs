//! The reaction kernel solved block by block (`kernel::solve_kernel_block`, as generated code
//! calls it for a mode with blocks) against the generic block solve
//! (`ReactionSolver::solve_from` from `A` and a unit `M`) and against the dense kernel
//! (`solve_kernel` on the whole block-diagonal `G`), along a path on which one block's rank
//! decision persists, drops (a dependent row, a zero single row), is revisited (a nearly
//! dependent row whose dropped pivot would leave the system inconsistent) and fails (an
//! inconsistent `c`), while the other blocks stay full-rank.
//!
//! With `M = I` the generic solve's `B' = A` and its `G` and `c` are sums this test can repeat
//! in the same order, so the two block solves see the same numbers and must agree bit for bit:
//! `λ`, the stats, the errors and the count of kept pivots, for all three methods.

use mechgen_runtime::__private::{
    finish_kernel_blocks, solve_kernel, solve_kernel_block, solve_kernel_block_expecting,
    KernelBlocks, KernelContext,
};
use mechgen_runtime::nalgebra::{DMatrix, DVector, Dyn};
use mechgen_runtime::reaction::{
    MassInput, ReactionError, ReactionMethod, ReactionOptions, ReactionSolver, ReactionStats,
    RowsInput,
};
use mechgen_runtime::RowBlock;

const N: usize = 9;
const ROWS: usize = 6;
/// Interleaved rows over disjoint columns: rows 0 and 3; row 1 alone; rows 2, 4 and 5.
const BLOCK_ROWS: [&[usize]; 3] = [&[0, 3], &[1], &[2, 4, 5]];
const BLOCK_COLUMNS: [&[usize]; 3] = [&[0, 1, 2], &[3, 4], &[5, 6, 7, 8]];
const BLOCKS: [RowBlock; 3] = [
    RowBlock::dense(BLOCK_ROWS[0], BLOCK_COLUMNS[0]),
    RowBlock::dense(BLOCK_ROWS[1], BLOCK_COLUMNS[1]),
    RowBlock::dense(BLOCK_ROWS[2], BLOCK_COLUMNS[2]),
];

/// `A`, `b` and `F` at step `k` of the path (`s = k / 100`):
/// - block 0 turns with `s`, full rank throughout;
/// - row 1 (block 1) is zero, with `b₁ = 0`, for `0.6 ≤ s < 0.8`: a single row of rank 0;
/// - row 5 is `0.6 row 2 − 0.8 row 4 + d e₈`: independent for `s < 1`, nearly dependent for
///   `1 ≤ s < 1.1` (with a part of `b` along it: revisited), dependent for `1.1 ≤ s < 2`
///   (and inconsistent for `1.5 ≤ s < 1.55`), independent again after.
fn system(k: usize) -> (DMatrix<f64>, DVector<f64>, DVector<f64>) {
    let s = k as f64 * 0.01;
    let mut a = DMatrix::zeros(ROWS, N);
    let (c, sn) = (s.cos(), s.sin());
    for (j, x) in [1.0, 0.3 * c, -0.4 * sn].into_iter().enumerate() {
        a[(0, j)] = x;
    }
    for (j, x) in [0.2 * sn, 1.1, 0.5].into_iter().enumerate() {
        a[(3, j)] = x;
    }
    let single = if (0.6..0.8).contains(&s) { 0.0 } else { 1.0 + 0.5 * s };
    a[(1, 3)] = single;
    a[(1, 4)] = -0.7 * single;
    let r2 = [1.0, -0.3, 0.2 * c, 0.5];
    let r4 = [0.1, 1.0, -0.6, 0.3 * sn];
    let d = match s {
        s if s < 1.0 => 0.3 * (1.0 - s) + 0.01,
        s if s < 1.1 => 5e-7,
        s if s < 2.0 => 0.0,
        s => 0.1 * (s - 2.0) + 0.01,
    };
    for j in 0..4 {
        a[(2, 5 + j)] = r2[j];
        a[(4, 5 + j)] = r4[j];
        a[(5, 5 + j)] = 0.6 * r2[j] - 0.8 * r4[j] + if j == 3 { d } else { 0.0 };
    }
    // Consistent, b = A v, but for an offset on row 5.
    let v = DVector::from_fn(N, |j, _| 0.3 * j as f64 - 1.0);
    let mut b = &a * v;
    b[5] += match s {
        s if (1.0..1.1).contains(&s) => 1e-6,
        s if (1.5..1.55).contains(&s) => 1e-3,
        _ => 0.0,
    };
    let f = DVector::from_fn(N, |j, _| (j as f64 + s).sin());
    (a, b, f)
}

/// `G` and `c` of block `blk` as the generic solve forms them with `M = I`: `c_i = b_i − Σ a_ij
/// F_j` and `G_ij = Σ a_il a_jl` over the block's columns in ascending order.
fn block_system<const B: usize>(
    blk: usize,
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    f: &DVector<f64>,
) -> ([[f64; B]; B], [f64; B]) {
    let (rows, cols) = (BLOCK_ROWS[blk], BLOCK_COLUMNS[blk]);
    assert_eq!(rows.len(), B);
    let g = std::array::from_fn(|p| {
        std::array::from_fn(|q| {
            let mut s = 0.0;
            for &j in cols {
                s += a[(rows[p], j)] * a[(rows[q], j)];
            }
            s
        })
    });
    let c = std::array::from_fn(|p| {
        let mut s = b[rows[p]];
        for &j in cols {
            s -= a[(rows[p], j)] * f[j];
        }
        s
    });
    (g, c)
}

/// The decisions a kernel may expect for its blocks (block-local order, rank).
type Expected = (([usize; 2], usize), ([usize; 1], usize), ([usize; 3], usize));

/// `λ` of all rows and the stats through the kernel's block solve, with an expected decision
/// per block or none.
fn kernel_solve(
    k: usize,
    ctx: &mut KernelContext,
    expected: Option<Expected>,
) -> Result<([f64; ROWS], ReactionStats), ReactionError> {
    let (a, b, f) = system(k);
    let mut blocks = KernelBlocks::new();
    let mut lambda = [0.0; ROWS];
    macro_rules! block {
        ($blk:literal, $b:literal, $exp:expr) => {{
            let (g, c) = block_system::<$b>($blk, &a, &b, &f);
            let l = match ($exp, expected.is_some()) {
                (Some((order, rank)), true) => {
                    solve_kernel_block_expecting::<$b>(&g, &c, ctx, $blk, &mut blocks, &order, rank)
                }
                _ => solve_kernel_block::<$b>(&g, &c, ctx, $blk, &mut blocks),
            }?;
            for (p, &i) in BLOCK_ROWS[$blk].iter().enumerate() {
                lambda[i] = l[p];
            }
        }};
    }
    block!(0, 2, expected.map(|e| e.0));
    block!(1, 1, expected.map(|e| e.1));
    block!(2, 3, expected.map(|e| e.2));
    let stats = finish_kernel_blocks(&blocks, &lambda, ctx)?;
    Ok((lambda, stats))
}

/// The generic block solve from `A` and `M = I`: `λ` and the stats.
fn generic_solve(
    k: usize,
    solver: &mut ReactionSolver<Dyn, Dyn>,
) -> Result<([f64; ROWS], ReactionStats), ReactionError> {
    let (a, b, f) = system(k);
    let ones = DVector::from_element(N, 1.0);
    let stats = solver.solve_from(
        &BLOCKS,
        ROWS,
        MassInput::Diagonal(&ones),
        &f,
        RowsInput::Matrix(&a),
        &b,
    )?;
    Ok((std::array::from_fn(|i| solver.lambda()[i]), stats))
}

const STEPS: usize = 300;

#[test]
fn block_kernel_equals_the_generic_block_solve_bit_for_bit() {
    for method in [ReactionMethod::Auto, ReactionMethod::PseudoInverse, ReactionMethod::FullRank] {
        let options = ReactionOptions { method, ..Default::default() };
        let mut ctx = KernelContext::new(options);
        let mut solver = ReactionSolver::new(Dyn(N), Dyn(ROWS), options);
        solver.diagonal_mass = true;
        let (mut deficient, mut errors, mut single_dropped) = (0, 0, 0);
        for k in 0..=STEPS {
            let ours = kernel_solve(k, &mut ctx, None);
            let theirs = generic_solve(k, &mut solver);
            assert_eq!(format!("{ours:?}"), format!("{theirs:?}"), "{method:?}, step {k}");
            assert_eq!(ctx.near_singular, solver.near_singular, "{method:?}, step {k}");
            // The last `λ` is kept for the run exactly when the solve succeeded.
            match &ours {
                Ok((lambda, st)) => {
                    assert_eq!(ctx.lambda(), Some(&lambda[..]));
                    deficient += usize::from(st.rank < ROWS);
                    single_dropped += usize::from(lambda[1] == 0.0);
                }
                Err(_) => {
                    assert_eq!(ctx.lambda(), None);
                    errors += 1;
                }
            }
        }
        assert!(errors > 0, "{method:?}: no failing step");
        if method != ReactionMethod::FullRank {
            assert!(
                deficient > 0 && single_dropped > 0,
                "{method:?}: {deficient} {single_dropped}"
            );
            assert!(ctx.near_singular > 0, "{method:?}: no revisited decision");
        }
    }
}

/// With the decisions of the initial state expected (full rank; one that never holds), the
/// fast path gives the same numbers and memory as the decision made afresh.
#[test]
fn expected_block_decisions_take_the_same_steps() {
    let full: Expected = (([0, 1], 2), ([0], 1), ([0, 1, 2], 3));
    let never: Expected = (([1, 0], 1), ([0], 0), ([2, 1, 0], 1));
    let mut plain = KernelContext::new(ReactionOptions::default());
    let mut expecting = [plain, plain];
    for k in 0..=STEPS {
        let ours = kernel_solve(k, &mut plain, None);
        for (ctx, exp) in expecting.iter_mut().zip([full, never]) {
            let theirs = kernel_solve(k, ctx, Some(exp));
            assert_eq!(format!("{ours:?}"), format!("{theirs:?}"), "step {k}, expecting {exp:?}");
            assert_eq!(ctx.block_memory, plain.block_memory, "step {k}");
            assert_eq!(ctx.near_singular, plain.near_singular, "step {k}");
        }
    }
}

/// The block solve against the dense kernel on the whole block-diagonal `G`: the same rank and
/// outcome, and the same `A'λ` (unique, whatever basis each picks) to round-off.
#[test]
fn block_kernel_agrees_with_the_dense_kernel() {
    let mut blocked = KernelContext::new(ReactionOptions::default());
    let mut dense = KernelContext::new(ReactionOptions::default());
    let mut compared = 0;
    for k in 0..=STEPS {
        let (a, b, f) = system(k);
        let (g, c) = {
            // The whole G and c in the same sums: zero between blocks.
            let mut g = [[0.0; ROWS]; ROWS];
            let mut c = [0.0; ROWS];
            for blk in 0..3 {
                let rows = BLOCK_ROWS[blk];
                for &i in rows {
                    let mut s = b[i];
                    for &j in BLOCK_COLUMNS[blk] {
                        s -= a[(i, j)] * f[j];
                    }
                    c[i] = s;
                    for &l in rows {
                        let mut s = 0.0;
                        for &j in BLOCK_COLUMNS[blk] {
                            s += a[(i, j)] * a[(l, j)];
                        }
                        g[i][l] = s;
                    }
                }
            }
            (g, c)
        };
        let ours = kernel_solve(k, &mut blocked, None);
        let theirs = solve_kernel::<ROWS>(&g, &c, &mut dense);
        assert_eq!(ours.is_ok(), theirs.is_ok(), "step {k}: {ours:?} vs {theirs:?}");
        let (Ok((lo, so)), Ok((ld, sd))) = (ours, theirs) else { continue };
        assert_eq!(so.rank, sd.rank, "step {k}");
        let reaction = |l: &[f64; ROWS]| a.transpose() * DVector::from_column_slice(l);
        let (ro, rd) = (reaction(&lo), reaction(&ld));
        let scale = rd.amax().max(1.0);
        assert!((ro - &rd).amax() <= 1e-9 * scale, "step {k}: A'λ {lo:?} vs {ld:?}");
        compared += 1;
    }
    assert!(compared > 250, "{compared}");
}
