//! The accuracy study run: every family over its parameter grid, each input through (2.6), (2.4),
//! the double-double reference and the runtime's [`ReactionSolver`] (default options and the
//! pseudo-inverse forced), one [`ConditioningRow`] per input; where the runtime's rank decision
//! switches inside a grid, the switch is bracketed by bisection and both values added as rows.

use mechgen_runtime::reaction::{ReactionError, ReactionMethod, ReactionOptions, ReactionSolver};
use nalgebra::Dyn;

use super::families::{
    four_bar, four_bar_rotated, light_coupler, light_differential, redundant_levers, Problem,
};
use super::formulas::{formula_24, formula_26, prepare, relative_error, to_f64s, B_RANK_TOL};
use crate::report::double_double::Dd;
use crate::report::linalg::{gram, smallest_pivot_ratio, squared_condition, unit_columns};

/// What `mechgen_runtime::reaction::ReactionSolver` did with one input.
#[derive(Clone, Debug, PartialEq)]
pub struct RuntimeOutcome {
    /// The rank it decided (`None` if it failed before deciding).
    pub rank: Option<usize>,
    /// `|G λ − c| / |c|`, also when it reported the inconsistency as an error.
    pub residual_rel: Option<f64>,
    /// The error it returned, if any (an `Inconsistent` error still has a rank and residual).
    pub error: Option<String>,
    /// `|A'λ − ref| / |ref|` when it returned a reaction.
    pub rel_error: Option<f64>,
}

fn run_runtime(p: &Problem, method: ReactionMethod, reference: &[f64]) -> RuntimeOutcome {
    let (m, n) = p.a.shape();
    let options = ReactionOptions { method, ..ReactionOptions::default() };
    let mut solver = ReactionSolver::new(Dyn(n), Dyn(m), options);
    solver.diagonal_mass = p.diagonal_mass;
    match solver.solve(m, &p.mass, &p.force, &p.a, &p.b) {
        Ok(stats) => RuntimeOutcome {
            rank: Some(stats.rank),
            residual_rel: Some(stats.residual_rel()),
            error: None,
            rel_error: Some(relative_error(solver.reaction().as_slice(), reference)),
        },
        Err(e @ ReactionError::Inconsistent { relative, rank, .. }) => RuntimeOutcome {
            rank: Some(rank),
            residual_rel: Some(relative),
            error: Some(e.to_string()),
            rel_error: None,
        },
        Err(e) => RuntimeOutcome {
            rank: None,
            residual_rel: None,
            error: Some(e.to_string()),
            rel_error: None,
        },
    }
}

/// The rank the runtime (default options) decides, whether or not it then reports an error.
fn runtime_rank(p: &Problem) -> Option<usize> {
    let (m, n) = p.a.shape();
    let mut solver = ReactionSolver::new(Dyn(n), Dyn(m), ReactionOptions::default());
    solver.diagonal_mass = p.diagonal_mass;
    match solver.solve(m, &p.mass, &p.force, &p.a, &p.b) {
        Ok(stats) => Some(stats.rank),
        Err(ReactionError::Inconsistent { rank, .. }) => Some(rank),
        Err(_) => None,
    }
}

/// One input of one family and what each formula made of it.
#[derive(Clone, Debug, PartialEq)]
pub struct ConditioningRow {
    pub family: &'static str,
    /// Name of the family's parameter (`δ`, `ε`, `μ`).
    pub parameter_name: &'static str,
    pub parameter: f64,
    /// Found by bisection: one of the two values bracketing the runtime's rank switch.
    pub at_switch: bool,
    /// Rows of `A`.
    pub rows: usize,
    /// Rows of `A` exactly dependent (by construction, in real arithmetic on the `f64` inputs).
    pub exactly_redundant: bool,
    /// `cond₂(G) = (σ_max(B) / σ_min(B))²` (singular values in double-double), infinite when
    /// exactly redundant.
    pub cond_g: f64,
    /// `cond₂(Ĝ)` of the equilibrated `Ĝ = D^{-1/2} G D^{-1/2}`, `D = diag G` (unit diagonal):
    /// what bounds the error of a Cholesky of `G`, which does not see a scaling of the rows.
    pub cond_g_scaled: f64,
    /// Exact smallest pivot of the pivoted Cholesky of `G` over `max G_ii` (0 when exactly
    /// redundant): what the runtime's pivoted factorization compares with `rank_tol_rel`.
    pub pivot_ratio: f64,
    /// The same for the pivots in the natural row order: what the runtime's first attempt
    /// ([`ReactionMethod::Auto`] with no decision remembered) compares with `rank_tol_rel`.
    pub pivot_ratio_natural: f64,
    /// Error of (2.6); `None` when the Cholesky of `G` broke down.
    pub err_26: Option<f64>,
    /// Error of (2.4).
    pub err_24: f64,
    /// Rank decided by (2.4).
    pub rank_24: usize,
    /// The runtime with default options ([`ReactionMethod::Auto`]).
    pub auto: RuntimeOutcome,
    /// The runtime with [`ReactionMethod::PseudoInverse`].
    pub pinv: RuntimeOutcome,
    /// `|ref(2.6 in Dd) − ref(2.4 in Dd)| / |ref|`: how far the reference can be trusted.
    pub reference_check: f64,
    /// The reference `A'λ`, rounded.
    pub reference: Vec<f64>,
}

/// A family of inputs: a parameter grid, in the order in which the inputs get worse.
struct Family {
    name: &'static str,
    parameter: &'static str,
    grid: Vec<f64>,
    build: fn(f64) -> Problem,
}

fn decades(from: i32, to: i32, step: i32) -> Vec<f64> {
    (0..).map(|k| from - k * step).take_while(|&e| e >= to).map(|e| 10f64.powi(e)).collect()
}

fn families() -> Vec<Family> {
    let mut eps = decades(-2, -14, 1);
    eps.push(0.0);
    vec![
        Family { name: "four-bar", parameter: "δ", grid: decades(-1, -8, 1), build: four_bar },
        Family {
            name: "four-bar, rotated closure",
            parameter: "δ",
            grid: decades(-1, -8, 1),
            build: four_bar_rotated,
        },
        Family { name: "redundant levers", parameter: "ε", grid: eps, build: redundant_levers },
        // 1 … 1e-12 as asked, and on to 1e-16 to see the runtime's rank decision change.
        Family {
            name: "light coupler",
            parameter: "μ",
            grid: decades(0, -16, 2),
            build: light_coupler,
        },
        Family {
            name: "light differential",
            parameter: "μ",
            grid: decades(0, -16, 2),
            build: light_differential,
        },
    ]
}

fn evaluate(family: &Family, parameter: f64, at_switch: bool) -> ConditioningRow {
    let problem = (family.build)(parameter);
    let m = problem.rows();
    let all: Vec<usize> = (0..m).collect();
    let exactly_redundant = problem.independent_rows.is_some();
    let reference_rows = problem.independent_rows.clone().unwrap_or_else(|| all.clone());

    let dd = prepare::<Dd>(&problem, &reference_rows).expect("M is positive definite");
    let reference = to_f64s(&formula_26(&dd).expect("the reference rows have full rank"));
    let (check, _) = formula_24(&dd, 0.0);
    let reference_check = relative_error(&to_f64s(&check), &reference);
    // Condition numbers and pivots of the G of all rows, in double-double (for exactly
    // redundant inputs they are infinite and zero by construction).
    let (cond_g, cond_g_scaled, pivot_ratio, pivot_ratio_natural) = if exactly_redundant {
        (f64::INFINITY, f64::INFINITY, 0.0, 0.0)
    } else {
        let g = gram(&dd.bt);
        (
            squared_condition(&dd.bt),
            squared_condition(&unit_columns(&dd.bt)),
            smallest_pivot_ratio(&g, true),
            smallest_pivot_ratio(&g, false),
        )
    };

    let single = prepare::<f64>(&problem, &all).expect("M is positive definite");
    let err_26 = formula_26(&single).map(|x| relative_error(x.as_slice(), &reference));
    let (x24, rank_24) = formula_24(&single, B_RANK_TOL);

    ConditioningRow {
        family: family.name,
        parameter_name: family.parameter,
        parameter,
        at_switch,
        rows: m,
        exactly_redundant,
        cond_g,
        cond_g_scaled,
        pivot_ratio,
        pivot_ratio_natural,
        err_26,
        err_24: relative_error(x24.as_slice(), &reference),
        rank_24,
        auto: run_runtime(&problem, ReactionMethod::Auto, &reference),
        pinv: run_runtime(&problem, ReactionMethod::PseudoInverse, &reference),
        reference_check,
        reference,
    }
}

/// Bisection (on a log scale) of the parameter where the runtime stops deciding full rank,
/// between `full` (full rank) and `deficient`; returns the bracket `(full, deficient)`, 0.1 % wide.
fn bisect_switch(build: fn(f64) -> Problem, mut full: f64, mut deficient: f64) -> (f64, f64) {
    for _ in 0..100 {
        if (full / deficient).ln().abs() < 1e-3 {
            break;
        }
        let mid = (full * deficient).sqrt();
        let p = build(mid);
        if runtime_rank(&p) == Some(p.rows()) {
            full = mid;
        } else {
            deficient = mid;
        }
    }
    (full, deficient)
}

/// Runs every family over its grid (and the bisection of the runtime's rank switch).
pub fn study() -> Vec<ConditioningRow> {
    let mut rows = Vec::new();
    for family in families() {
        let grid: Vec<ConditioningRow> =
            family.grid.iter().map(|&p| evaluate(&family, p, false)).collect();
        let full = |r: &ConditioningRow| r.auto.rank == Some(r.rows);
        let switch =
            grid.windows(2).position(|w| full(&w[0]) && !full(&w[1]) && w[1].parameter > 0.0);
        for (i, row) in grid.iter().enumerate() {
            rows.push(row.clone());
            if Some(i) == switch {
                let (hi, lo) = bisect_switch(family.build, row.parameter, grid[i + 1].parameter);
                rows.push(evaluate(&family, hi, true));
                rows.push(evaluate(&family, lo, true));
            }
        }
    }
    rows
}
