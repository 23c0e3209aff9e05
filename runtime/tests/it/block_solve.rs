//! The block solve (`ReactionSolver::solve_in_blocks`) against the dense one and against an
//! independent `A'G⁺c` (eigen-decomposition with a relative cutoff), on structured inputs:
//! rows of three interleaved blocks over interleaved columns of a block-diagonal `M` (dense
//! within a component, and diagonal), full rank, redundant rows within a block, a zero row, a
//! nearly dependent pair, and a contradictory one. Repeated calls exercise each block's
//! remembered decision.

use crate::common::{pseudo_inverse_reaction, Rng};
use mechgen_runtime::nalgebra::{DMatrix, DVector, Dyn};
use mechgen_runtime::reaction::{ReactionError, ReactionOptions, ReactionSolver};
use mechgen_runtime::RowBlock;

const N: usize = 9;
const COMPONENTS: usize = 3;
/// The component of row `i` (`None`: a zero row).
const ROW_COMPONENT: [Option<usize>; 8] =
    [Some(0), Some(1), Some(2), Some(0), Some(1), Some(0), Some(2), None];

fn component(j: usize) -> usize {
    j % COMPONENTS
}

/// The blocks of [`ROW_COMPONENT`], ordered by their first row, as the generator finds them.
fn blocks() -> &'static [RowBlock] {
    let mut out: Vec<(Vec<usize>, Vec<usize>)> = Vec::new();
    let mut seen: Vec<Option<usize>> = vec![None; COMPONENTS];
    for (i, c) in ROW_COMPONENT.iter().enumerate() {
        match c {
            None => out.push((vec![i], vec![])),
            Some(c) => match seen[*c] {
                Some(b) => out[b].0.push(i),
                None => {
                    seen[*c] = Some(out.len());
                    out.push((vec![i], (0..N).filter(|&j| component(j) == *c).collect()));
                }
            },
        }
    }
    let leaked: Vec<RowBlock> =
        out.into_iter().map(|(r, c)| RowBlock::dense(r.leak(), c.leak())).collect();
    leaked.leak()
}

struct Problem {
    mass: DMatrix<f64>,
    force: DVector<f64>,
    a: DMatrix<f64>,
    b: DVector<f64>,
}

/// A random problem; `diagonal` picks a diagonal `M`, else dense within each component.
fn problem(rng: &mut Rng, diagonal: bool) -> Problem {
    let mut mass = DMatrix::zeros(N, N);
    for j in 0..N {
        for l in 0..=j {
            if component(j) == component(l) && (j == l || !diagonal) {
                let x = if j == l { 3.0 + rng.uniform() } else { 0.5 * rng.uniform() };
                mass[(j, l)] = x;
                mass[(l, j)] = x;
            }
        }
    }
    let a = DMatrix::from_fn(ROW_COMPONENT.len(), N, |i, j| match ROW_COMPONENT[i] {
        Some(c) if component(j) == c => rng.uniform(),
        _ => 0.0,
    });
    let force = DVector::from_fn(N, |_, _| rng.uniform());
    // Consistent: b = A v for some v (and so for redundant rows too).
    let v = DVector::from_fn(N, |_, _| rng.uniform());
    let b = &a * v;
    Problem { mass, force, a, b }
}

/// `A'G⁺c`, the shared reference.
fn reference(p: &Problem) -> DVector<f64> {
    pseudo_inverse_reaction(&p.mass, &p.force, &p.a, &p.b)
}

fn solvers(diagonal: bool) -> (ReactionSolver<Dyn, Dyn>, ReactionSolver<Dyn, Dyn>) {
    let make = || {
        let mut s =
            ReactionSolver::new(Dyn(N), Dyn(ROW_COMPONENT.len()), ReactionOptions::default());
        s.diagonal_mass = diagonal;
        s
    };
    (make(), make())
}

fn rel(x: &DVector<f64>, y: &DVector<f64>) -> f64 {
    (x - y).norm() / y.norm().max(1e-300)
}

/// Solves `p` densely and by blocks (twice: the second call takes each block's remembered
/// decision) and compares them with each other and with the reference; the rank.
fn compare(p: &Problem, diagonal: bool, tol: f64) -> usize {
    let (mut dense, mut blocked) = solvers(diagonal);
    let m = ROW_COMPONENT.len();
    let sd = dense.solve(m, &p.mass, &p.force, &p.a, &p.b).unwrap();
    for _ in 0..2 {
        let sb = blocked.solve_in_blocks(blocks(), m, &p.mass, &p.force, &p.a, &p.b).unwrap();
        assert_eq!(sb.rank, sd.rank, "rank");
        let (rd, rb) = (dense.reaction().clone_owned(), blocked.reaction().clone_owned());
        assert!(rel(&rb, &rd) < tol, "A'λ: blocks {rb} against dense {rd}");
        let (ud, ub) = (dense.udot().clone_owned(), blocked.udot().clone_owned());
        assert!(rel(&ub, &ud) < tol, "u̇: blocks {ub} against dense {ud}");
        let (bd, bb) = (sd.backward.squared().sqrt(), sb.backward.squared().sqrt());
        assert!(bd < 1e-12 && bb < 1e-12, "backward errors {bd:e} (dense), {bb:e} (blocks)");
        let r = rel(&rb, &reference(p));
        assert!(r < tol.max(1e-9), "A'λ against A'G⁺c: {r:e}");
    }
    sd.rank
}

#[test]
fn blocks_give_the_dense_reaction_at_full_rank() {
    let mut rng = Rng(5);
    for diagonal in [false, true] {
        for _ in 0..20 {
            let p = problem(&mut rng, diagonal);
            // Seven independent rows and the zero one.
            assert_eq!(compare(&p, diagonal, 1e-12), 7);
        }
    }
}

#[test]
fn blocks_give_the_dense_reaction_with_redundant_rows() {
    let mut rng = Rng(6);
    for diagonal in [false, true] {
        for _ in 0..20 {
            let mut p = problem(&mut rng, diagonal);
            // Row 3 = 2 · row 0 and row 5 = row 0 − row 3 / 4 (block 0, all three rows on one
            // direction), row 6 = −row 2 (block 2); b with them, so consistent.
            for (dst, comb) in
                [(3, [(0, 2.0)].as_slice()), (5, &[(0, 1.0), (3, -0.25)]), (6, &[(2, -1.0)])]
            {
                let row = comb
                    .iter()
                    .fold(DMatrix::zeros(1, N), |acc, &(src, k)| acc + p.a.rows(src, 1) * k);
                p.a.set_row(dst, &row.row(0));
                p.b[dst] = comb.iter().map(|&(src, k)| p.b[src] * k).sum();
            }
            assert_eq!(compare(&p, diagonal, 1e-11), 4);
        }
    }
}

#[test]
fn nearly_dependent_rows_and_contradictions_are_told_as_in_the_dense_solve() {
    let mut rng = Rng(7);
    let m = ROW_COMPONENT.len();
    for diagonal in [false, true] {
        // Row 3 = row 0 + 1e-4 · e within block 0: independent, ill-conditioned (pivot ~1e-8).
        let mut p = problem(&mut rng, diagonal);
        let mut row = p.a.row(0).clone_owned();
        row[3] += 1e-4;
        p.a.set_row(3, &row);
        p.b[3] = p.b[0] + 1e-4 * rng.uniform();
        assert_eq!(compare(&p, diagonal, 1e-6), 7);
        // Row 3 = 2 · row 0 with b_3 ≠ 2 b_0: no λ exists; both say so.
        let mut p = problem(&mut rng, diagonal);
        let row = p.a.row(0) * 2.0;
        p.a.set_row(3, &row);
        p.b[3] = 2.0 * p.b[0] + 0.5;
        let (mut dense, mut blocked) = solvers(diagonal);
        let ed = dense.solve(m, &p.mass, &p.force, &p.a, &p.b).unwrap_err();
        let eb = blocked.solve_in_blocks(blocks(), m, &p.mass, &p.force, &p.a, &p.b).unwrap_err();
        match (ed, eb) {
            (
                ReactionError::Inconsistent { rank: r1, rows: m1, .. },
                ReactionError::Inconsistent { rank: r2, rows: m2, .. },
            ) => assert_eq!((r1, m1), (r2, m2)),
            other => panic!("both inconsistent: {other:?}"),
        }
        // A NaN in a block's entry of A is told as in the dense solve.
        let mut p = problem(&mut rng, diagonal);
        p.a[(4, 1)] = f64::NAN;
        let (mut dense, mut blocked) = solvers(diagonal);
        let ed = dense.solve(m, &p.mass, &p.force, &p.a, &p.b).unwrap_err();
        let eb = blocked.solve_in_blocks(blocks(), m, &p.mass, &p.force, &p.a, &p.b).unwrap_err();
        assert_eq!(ed, eb);
    }
}
