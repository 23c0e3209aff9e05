//! Large blocks of small bandwidth (a chain of constraint rows, each sharing a component of
//! `M` with its neighbours) through `ReactionSolver::solve_in_blocks` with row patterns: the
//! band path against the same block solved densely (bit for bit), against the dense solve of
//! all rows and against an independent `A'G⁺c`; a redundant row, which sends the block to the
//! pivoted factorization and back; a contradiction; and many blocks of one row.

use crate::common::{pseudo_inverse_reaction, Rng};
use mechgen_runtime::nalgebra::{DMatrix, DVector, Dyn};
use mechgen_runtime::reaction::{
    takes_band, MassInput, ReactionError, ReactionOptions, ReactionSolver, RowsInput,
};
use mechgen_runtime::RowBlock;

/// Rows of the chain: row `i` uses the columns of bodies `i / 2` and `i / 2 + 1` (two rows per
/// link, as the two rods of a ladder's bay), so that rows up to three apart share one.
const ROWS: usize = 60;
const BODIES: usize = ROWS / 2 + 1;
/// Columns per body.
const SIZE: usize = 3;

struct Chain {
    /// `M` dense within a body (its components are the bodies), or diagonal.
    coupled: bool,
    block: RowBlock,
}

impl Chain {
    fn new(coupled: bool) -> Chain {
        let size = SIZE;
        let columns: Vec<usize> = (0..BODIES * size).collect();
        let mut starts = vec![0];
        let mut pattern = Vec::new();
        for i in 0..ROWS {
            for comp in [i / 2, i / 2 + 1] {
                pattern.extend((0..size).map(|c| comp * size + c));
            }
            starts.push(pattern.len());
        }
        // The bandwidth by its definition, over all pairs of rows.
        let shares =
            |i: usize, k: usize| i / 2 == k / 2 || i / 2 + 1 == k / 2 || k / 2 + 1 == i / 2;
        let bandwidth = (0..ROWS)
            .flat_map(|i| (0..i).filter(move |&k| shares(i, k)).map(move |k| i - k))
            .max()
            .unwrap();
        let rows: Vec<usize> = (0..ROWS).collect();
        let block = RowBlock {
            rows: rows.leak(),
            columns: columns.leak(),
            row_starts: starts.leak(),
            row_columns: pattern.leak(),
            bandwidth,
        };
        Chain { coupled, block }
    }

    fn n(&self) -> usize {
        BODIES * SIZE
    }

    /// The same rows without patterns: the block solved densely.
    fn dense_block(&self) -> RowBlock {
        RowBlock::dense(self.block.rows, self.block.columns)
    }

    fn solver(&self) -> ReactionSolver<Dyn, Dyn> {
        let mut s = ReactionSolver::new(Dyn(self.n()), Dyn(ROWS), ReactionOptions::default());
        s.diagonal_mass = !self.coupled;
        s
    }

    /// A random problem on the chain's structure, consistent (`b = A v`).
    fn problem(&self, rng: &mut Rng) -> Problem {
        let n = self.n();
        let mut mass = DMatrix::zeros(n, n);
        for j in 0..n {
            for l in 0..=j {
                if j == l || (self.coupled && j / SIZE == l / SIZE) {
                    let x = if j == l { 2.0 + rng.uniform() } else { 0.4 * rng.uniform() };
                    mass[(j, l)] = x;
                    mass[(l, j)] = x;
                }
            }
        }
        let mut a = DMatrix::zeros(ROWS, n);
        for i in 0..ROWS {
            // Two columns of each of the row's bodies (the third stays a zero that the pattern
            // covers: `L⁻¹` of a coupled `M` fills it).
            for body in [i / 2, i / 2 + 1] {
                let skip = rng.below(SIZE);
                for c in (0..SIZE).filter(|&c| c != skip) {
                    a[(i, body * SIZE + c)] = rng.uniform();
                }
            }
        }
        let force = DVector::from_fn(n, |_, _| rng.uniform());
        let v = DVector::from_fn(n, |_, _| rng.uniform());
        let b = &a * v;
        Problem { mass, force, a, b }
    }
}

struct Problem {
    mass: DMatrix<f64>,
    force: DVector<f64>,
    a: DMatrix<f64>,
    b: DVector<f64>,
}

impl Problem {
    /// Row `dst` := `k` · row `src`, with `b` to match (`extra` added to `b_dst`).
    fn copy_row(&mut self, dst: usize, src: usize, k: f64, extra: f64) {
        let row = self.a.row(src) * k;
        self.a.set_row(dst, &row);
        self.b[dst] = k * self.b[src] + extra;
    }

    /// `A'G⁻¹c` by nalgebra's Cholesky of `G = A M⁻¹A'` (full rank).
    fn reference_full_rank(&self) -> DVector<f64> {
        let minv = self.mass.clone().try_inverse().unwrap();
        let g = &self.a * &minv * self.a.transpose();
        let c = &self.b - &self.a * (&minv * &self.force);
        self.a.transpose() * g.cholesky().unwrap().solve(&c)
    }

    /// `A'G⁺c` (the shared reference).
    fn reference(&self) -> DVector<f64> {
        pseudo_inverse_reaction(&self.mass, &self.force, &self.a, &self.b)
    }
}

fn rel(x: &DVector<f64>, y: &DVector<f64>) -> f64 {
    (x - y).norm() / y.norm().max(1e-300)
}

#[test]
fn the_chain_takes_the_band_path() {
    for coupled in [false, true] {
        let chain = Chain::new(coupled);
        assert_eq!(chain.block.bandwidth, 3);
        assert!(takes_band(&chain.block));
        assert!(!takes_band(&chain.dense_block()));
    }
}

/// The band path gives the dense factorization of the same block bit for bit, and the dense
/// solve of all rows and `A'G⁺c` to round-off.
#[test]
fn band_equals_the_dense_block_and_the_dense_solve() {
    let mut rng = Rng(11);
    for coupled in [false, true] {
        let chain = Chain::new(coupled);
        let (mut band, mut block, mut dense) = (chain.solver(), chain.solver(), chain.solver());
        for _ in 0..5 {
            let p = chain.problem(&mut rng);
            let sb =
                band.solve_in_blocks(&[chain.block], ROWS, &p.mass, &p.force, &p.a, &p.b).unwrap();
            let sk = block
                .solve_in_blocks(&[chain.dense_block()], ROWS, &p.mass, &p.force, &p.a, &p.b)
                .unwrap();
            let sd = dense.solve(ROWS, &p.mass, &p.force, &p.a, &p.b).unwrap();
            assert_eq!(sb, sk, "stats");
            assert_eq!((sb.rank, sd.rank), (ROWS, ROWS));
            assert_eq!(band.lambda(), block.lambda(), "λ of the band against the dense block");
            assert_eq!(band.udot(), block.udot(), "u̇");
            let (rb, rd) = (band.reaction().clone_owned(), dense.reaction().clone_owned());
            assert!(rel(&rb, &rd) < 1e-11, "A'λ against the dense solve: {:e}", rel(&rb, &rd));
            let r = rel(&rb, &p.reference_full_rank());
            assert!(r < 1e-11, "A'λ against A'G⁻¹c: {r:e}");
        }
        assert_eq!(band.banded, 5, "solves in band storage");
        assert_eq!(block.banded, 0);
    }
}

/// A redundant row stops the band factorization at its pivot; the block is then solved by the
/// pivoted factorization (and stays there while it is deficient), with the rank and reaction
/// of the dense solve; a full-rank state brings it back to the band.
#[test]
fn a_redundant_row_takes_the_pivoted_factorization() {
    let mut rng = Rng(12);
    for coupled in [false, true] {
        let chain = Chain::new(coupled);
        let (mut band, mut dense) = (chain.solver(), chain.solver());
        for call in 0..3 {
            let mut p = chain.problem(&mut rng);
            p.copy_row(21, 20, -2.0, 0.0);
            let sb =
                band.solve_in_blocks(&[chain.block], ROWS, &p.mass, &p.force, &p.a, &p.b).unwrap();
            let sd = dense.solve(ROWS, &p.mass, &p.force, &p.a, &p.b).unwrap();
            assert_eq!((sb.rank, sd.rank), (ROWS - 1, ROWS - 1), "call {call}");
            assert!(sb.pivoted);
            let rb = band.reaction().clone_owned();
            let r = rel(&rb, &p.reference());
            assert!(r < 1e-9, "A'λ against A'G⁺c: {r:e}");
            assert!(rel(&rb, &dense.reaction().clone_owned()) < 1e-10);
        }
        assert_eq!(band.banded, 0);
        // Full rank again: the pivoted factorization finds it, and the next call is banded.
        for _ in 0..2 {
            let p = chain.problem(&mut rng);
            let sb =
                band.solve_in_blocks(&[chain.block], ROWS, &p.mass, &p.force, &p.a, &p.b).unwrap();
            assert_eq!(sb.rank, ROWS);
            assert!(rel(&band.reaction().clone_owned(), &p.reference_full_rank()) < 1e-11);
        }
        assert_eq!(band.banded, 1);
    }
}

/// A row that repeats another with a different `b` has no solution: the block solve says so
/// as the dense solve does (with its rank and rows).
#[test]
fn a_contradiction_is_inconsistent() {
    let mut rng = Rng(13);
    let chain = Chain::new(true);
    let mut p = chain.problem(&mut rng);
    p.copy_row(41, 40, 1.0, 0.5);
    let eb = chain
        .solver()
        .solve_in_blocks(&[chain.block], ROWS, &p.mass, &p.force, &p.a, &p.b)
        .unwrap_err();
    let ed = chain.solver().solve(ROWS, &p.mass, &p.force, &p.a, &p.b).unwrap_err();
    match (eb, ed) {
        (
            ReactionError::Inconsistent { rank: r1, rows: m1, .. },
            ReactionError::Inconsistent { rank: r2, rows: m2, .. },
        ) => assert_eq!((r1, m1), (r2, m2)),
        other => panic!("both inconsistent: {other:?}"),
    }
}

/// Many blocks of one row each (independent pendulums: a diagonal `M`, two columns a row) and
/// a zero row among them: the division per row against the dense solve and `A'G⁺c`.
#[test]
fn blocks_of_one_row() {
    let mut rng = Rng(14);
    let (rows, n) = (40, 80);
    let blocks: Vec<RowBlock> = (0..rows)
        .map(|i| {
            let columns: &'static [usize] =
                if i == 17 { &[] } else { vec![2 * i, 2 * i + 1].leak() };
            RowBlock::dense(vec![i].leak(), columns)
        })
        .collect();
    let make = || {
        let mut s = ReactionSolver::new(Dyn(n), Dyn(rows), ReactionOptions::default());
        s.diagonal_mass = true;
        s
    };
    let (mut blocked, mut dense) = (make(), make());
    for _ in 0..3 {
        let mass = DMatrix::from_diagonal(&DVector::from_fn(n, |_, _| 1.5 + rng.uniform()));
        let a = DMatrix::from_fn(
            rows,
            n,
            |i, j| {
                if i != 17 && j / 2 == i {
                    rng.uniform()
                } else {
                    0.0
                }
            },
        );
        let force = DVector::from_fn(n, |_, _| rng.uniform());
        let mut b = DVector::from_fn(rows, |_, _| rng.uniform());
        b[17] = 0.0;
        let p = Problem { mass, force, a, b };
        let sb = blocked.solve_in_blocks(&blocks, rows, &p.mass, &p.force, &p.a, &p.b).unwrap();
        let sd = dense.solve(rows, &p.mass, &p.force, &p.a, &p.b).unwrap();
        assert_eq!((sb.rank, sd.rank), (rows - 1, rows - 1));
        let rb = blocked.reaction().clone_owned();
        assert!(rel(&rb, &dense.reaction().clone_owned()) < 1e-13);
        assert!(rel(&rb, &p.reference()) < 1e-12);
    }
}

/// `A` over the row patterns of `blocks`, block after block: what
/// `Model::constraint_accel_packed` writes.
fn pack(blocks: &[RowBlock], a: &DMatrix<f64>) -> Vec<f64> {
    let mut packed = Vec::new();
    for block in blocks {
        for (bi, &i) in block.rows.iter().enumerate() {
            packed.extend(block.row_pattern(bi).iter().map(|&j| a[(i, j)]));
        }
    }
    assert_eq!(packed.len(), blocks.iter().map(|b| b.pattern_len()).sum::<usize>());
    packed
}

/// `solve_from` on the packed forms (`A` over the row patterns, a diagonal `M` as its
/// diagonal) gives what `solve_in_blocks` gives on the matrices, bit for bit: on the band path,
/// on a redundant row (pivoted from the band), and a non-finite or non-positive input is the
/// same error.
#[test]
fn packed_inputs_give_the_matrices_result_bit_for_bit() {
    let mut rng = Rng(15);
    for coupled in [false, true] {
        let chain = Chain::new(coupled);
        let blocks = [chain.block];
        let (mut packed, mut matrices) = (chain.solver(), chain.solver());
        for call in 0..4 {
            let mut p = chain.problem(&mut rng);
            if call == 2 {
                p.copy_row(21, 20, -2.0, 0.0);
            }
            let a = pack(&blocks, &p.a);
            let diag = p.mass.diagonal();
            let mass =
                if coupled { MassInput::Matrix(&p.mass) } else { MassInput::Diagonal(&diag) };
            let sp = packed
                .solve_from(&blocks, ROWS, mass, &p.force, RowsInput::Packed(&a), &p.b)
                .unwrap();
            let sm =
                matrices.solve_in_blocks(&blocks, ROWS, &p.mass, &p.force, &p.a, &p.b).unwrap();
            assert_eq!(sp, sm, "call {call}: stats");
            assert_eq!(sp.rank, if call == 2 { ROWS - 1 } else { ROWS });
            assert_eq!(packed.lambda(), matrices.lambda(), "call {call}: λ");
            assert_eq!(packed.reaction(), matrices.reaction(), "call {call}: A'λ");
            assert_eq!(packed.udot(), matrices.udot(), "call {call}: u̇");
        }
        assert_eq!(packed.banded, matrices.banded);
        assert!(packed.banded >= 2, "the full-rank calls took the band");

        let p = chain.problem(&mut rng);
        let mut a = pack(&blocks, &p.a);
        a[7] = f64::NAN;
        let err = chain
            .solver()
            .solve_from(
                &blocks,
                ROWS,
                MassInput::Matrix(&p.mass),
                &p.force,
                RowsInput::Packed(&a),
                &p.b,
            )
            .unwrap_err();
        assert!(matches!(err, ReactionError::NonFinite { quantity: "A" }), "{err:?}");
    }
    let chain = Chain::new(false);
    let p = chain.problem(&mut rng);
    let a = pack(&[chain.block], &p.a);
    let mut diag = p.mass.diagonal();
    diag[4] = 0.0;
    let err = chain
        .solver()
        .solve_from(
            &[chain.block],
            ROWS,
            MassInput::Diagonal(&diag),
            &p.force,
            RowsInput::Packed(&a),
            &p.b,
        )
        .unwrap_err();
    assert!(matches!(err, ReactionError::MassNotPositiveDefinite), "{err:?}");
}
