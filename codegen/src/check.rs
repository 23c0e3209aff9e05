//! Checks of a model at its initial state, before any code is emitted: the runtime's own
//! consistent initialization and reaction solver run on the interpreted model ([`GraphModel`]),
//! so that a model whose `M` is not positive definite, whose position constraints cannot be
//! satisfied, or whose constraints contradict each other (the paper's (1.3) fails) is rejected
//! at build time with a located error, not at the first step of a simulation; so is a declared
//! invariant that is not finite there, or 0 with a relative tolerance. Also the figures
//! `mechgen check` prints.

use mechgen_runtime::nalgebra::{Cholesky, DMatrix, DVector};
use mechgen_runtime::{consistent_initial_values, InitError, Model, ReactionError, ReactionOptions, ReactionSolver};

use crate::derive::Derived;
use crate::diag::Diagnostic;
use crate::expr::{Graph, NodeId};
use crate::interp::GraphModel;
use crate::model::ModelDef;

/// What the checks found about one declared mode at the initial state.
#[derive(Clone, Debug)]
pub struct ModeCheck {
    pub name: String,
    pub rows: usize,
    /// Rank of `A` at the consistent initial state.
    pub rank: usize,
    /// Structural non-zeros of `A`.
    pub a_nonzeros: usize,
    pub implicit: bool,
}

/// The reaction solver's rank decision for one mode at the consistent initial state.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RankDecision {
    pub rank: usize,
    /// The pivot order the solver remembers (row indices), if it remembers one.
    pub order: Option<Vec<usize>>,
}

/// Runs the initial-state checks; returns their diagnostics and, per mode, the rank decision
/// found.
pub fn initial_state(def: &ModelDef, derived: &Derived) -> (Vec<Diagnostic>, Vec<Option<RankDecision>>) {
    if let Some(d) = singular_p(def) {
        return (vec![d], vec![None; def.modes.len()]);
    }
    let model = GraphModel::new(def, derived);
    let d = model.dims();
    let mut diags: Vec<Diagnostic> = Vec::new();
    let mut ranks = Vec::new();
    let mut mass_reported = false;
    for (k, mode) in def.modes.iter().enumerate() {
        if mode.implicit {
            ranks.push(None);
            continue;
        }
        let at_mode = def.spans.modes.get(k).cloned().unwrap_or(def.spans.name.clone());
        let init = match consistent_initial_values(&model, k, 0.0, &Default::default()) {
            Ok(init) => init,
            Err(e) => {
                let (span, message, hint) = match e {
                    InitError::PositionNotConverged { residual, iterations } => (
                        def.spans.initial.clone(),
                        format!("mode `{}`: the position constraints cannot be satisfied from the initial coordinates (|φ| = {residual:.3e} after {iterations} Gauss–Newton iterations)", mode.name),
                        "check the guesses in [initial] q and which coordinates are `fixed`",
                    ),
                    InitError::Projection(ReactionError::MassNotPositiveDefinite) => {
                        mass_reported = true;
                        (def.spans.mass.clone(), "the mass matrix M is not positive definite at the initial state".into(), "M is the matrix of the kinetic energy; every quasi-velocity needs inertia")
                    }
                    InitError::Projection(ReactionError::Inconsistent { relative, .. }) => (
                        at_mode,
                        format!("the velocity constraints of mode `{}` are inconsistent at the initial state (|Gλ − c|/|c| = {relative:.3e})", mode.name),
                        "two constraints demand different velocities",
                    ),
                    InitError::NonFinite { quantity } | InitError::Projection(ReactionError::NonFinite { quantity }) => (
                        span_of(def, derived, k, quantity, &at_mode),
                        format!("mode `{}`: {quantity} is not finite at the initial state", mode.name),
                        "an expression is evaluated outside its domain there (a division by zero, sqrt or ln of a negative number)",
                    ),
                    other => (def.spans.initial.clone(), format!("mode `{}`: {other}", mode.name), "check [initial] and the constraints"),
                };
                diags.push(Diagnostic::new(message, span).with_hint(hint));
                ranks.push(None);
                continue;
            }
        };
        let (t, q, u) = (0.0, &init.q, &init.u);
        if k == def.default_mode {
            diags.extend(invariants_at_start(def, &model, q, u));
        }
        let mut mass = DMatrix::zeros(d.u.0, d.u.0);
        model.mass(t, q, &mut mass);
        let mut force = DVector::zeros(d.u.0);
        model.force(t, q, u, &mut force);
        let mut a = DMatrix::zeros(d.c.0, d.u.0);
        let mut b = DVector::zeros(d.c.0);
        let rows = model.constraint_accel(k, t, q, u, &mut a, &mut b);
        if !mass.iter().all(|x| x.is_finite()) || Cholesky::new(mass.clone()).is_none() {
            if !mass_reported {
                diags.push(
                    Diagnostic::new("the mass matrix M is not positive definite at the initial state", def.spans.mass.clone())
                        .with_hint("M is the matrix of the kinetic energy; every quasi-velocity needs inertia"),
                );
                mass_reported = true;
            }
            ranks.push(None);
            continue;
        }
        let mut solver = ReactionSolver::for_model(&model, ReactionOptions::default());
        match solver.solve(rows, &mass, &force, &a, &b) {
            Ok(stats) => {
                let order = solver.pivot_memory().decision().filter(|(_, rank)| *rank == stats.rank).map(|(order, _)| order);
                ranks.push(Some(RankDecision { rank: stats.rank, order }));
            }
            Err(ReactionError::Inconsistent { relative, rank, rows, .. }) => {
                diags.push(
                    Diagnostic::new(
                        format!("the constraints of mode `{}` are inconsistent at the initial state: |Gλ − c|/|c| = {relative:.3e} (rank {rank} of {rows} rows; the paper's (1.3) fails)", mode.name),
                        at_mode,
                    )
                    .with_hint("two constraints demand different accelerations; check their expressions"),
                );
                ranks.push(None);
            }
            Err(ReactionError::NonFinite { quantity }) => {
                diags.push(
                    Diagnostic::new(format!("mode `{}`: {quantity} is not finite at the initial state", mode.name), span_of(def, derived, k, quantity, &at_mode))
                        .with_hint("an expression is evaluated outside its domain there (a division by zero, sqrt or ln of a negative number)"),
                );
                ranks.push(None);
            }
            Err(e) => {
                diags.push(Diagnostic::new(format!("mode `{}` at the initial state: {e}", mode.name), at_mode));
                ranks.push(None);
            }
        }
    }
    (diags, ranks)
}

/// The declared invariants at the consistent initial state of the default mode (default
/// parameters): each must be finite there, and a relative one must not be 0 there (its tolerance
/// would be relative to 0). Other parameters or initial states are only known at run time, where
/// `InvariantCheck` reports the same.
fn invariants_at_start(def: &ModelDef, model: &GraphModel, q: &DVector<f64>, u: &DVector<f64>) -> Vec<Diagnostic> {
    let mut values = vec![0.0; def.invariants.len()];
    model.invariants(0.0, q, u, &mut values);
    let mut diags = Vec::new();
    for (inv, v) in def.invariants.iter().zip(values) {
        if !v.is_finite() {
            diags.push(
                Diagnostic::new(format!("invariant `{}` is not finite at the initial state ({v})", inv.name), inv.span.clone())
                    .with_hint("an expression is evaluated outside its domain there (a division by zero, sqrt or ln of a negative number)"),
            );
        } else if !inv.absolute && v.abs() < f64::MIN_POSITIVE {
            diags.push(
                Diagnostic::new(format!("invariant `{}` is 0 at the initial state, so a relative tolerance means nothing", inv.name), inv.span.clone())
                    .with_hint("declare `absolute = true` (the tolerance is then in the invariant's own units)"),
            );
        }
    }
    diags
}

/// The parameter defaults and the initial coordinates of `[initial]` (guesses, before
/// consistent initialization), at `t = 0`.
fn initial_guess(def: &ModelDef) -> (Vec<f64>, Vec<f64>) {
    let p: Vec<f64> = def.params.iter().map(|p| p.1).collect();
    let q = def.graph.eval_many(&def.initial_q, &crate::expr::Env { t: 0.0, q: &[], u: &[], p: &p, r: &[] });
    (p, q)
}

/// `[quasi_velocities]`: `P = ∂u/∂q̇` must be invertible at the initial coordinates (as given:
/// `W = P⁻¹` is needed before consistent initialization can even start). A pivot of the symbolic
/// elimination that vanishes there, relative to the largest, makes it singular.
fn singular_p(def: &ModelDef) -> Option<Diagnostic> {
    let pf = def.p_form.as_ref()?;
    let (p, q) = initial_guess(def);
    let pivots = def.graph.eval_many(&pf.pivots, &crate::expr::Env { t: 0.0, q: &q, u: &[], p: &p, r: &[] });
    let scale = pivots.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (k, bad) = pivots.iter().enumerate().find(|(_, x)| x.abs().partial_cmp(&(1e-12 * scale)) != Some(std::cmp::Ordering::Greater))?;
    Some(
        Diagnostic::new(format!("P = ∂u/∂q̇ is singular at the initial state (denominator {k} of W = P⁻¹ is {bad:.3e} there)"), pf.span.clone())
            .with_hint("the quasi-velocities must determine every coordinate rate there: change the initial coordinates or the definition of u"),
    )
}

/// Where in the file a quantity named by the runtime (`"M"`, `"F"`, `"φ"`, …) that is not
/// finite at the initial guess is declared: for constraint quantities, the first constraint of
/// the mode whose expressions are not finite there.
fn span_of(def: &ModelDef, derived: &Derived, mode: usize, quantity: &str, fallback: &std::ops::Range<usize>) -> std::ops::Range<usize> {
    match quantity {
        "M" => return def.spans.mass.clone(),
        "F" => return def.spans.force.clone(),
        _ => {}
    }
    let (p, q) = initial_guess(def);
    let u = def.graph.eval_many(&def.initial_u, &crate::expr::Env { t: 0.0, q: &q, u: &[], p: &p, r: &[] });
    let env = crate::expr::Env { t: 0.0, q: &q, u: &u, p: &p, r: &[] };
    for &c in &def.modes[mode].constraints {
        let d = &derived.constraints[c];
        let roots: Vec<NodeId> = d.phi.iter().chain(&d.velocity_form).chain(&d.b).chain(d.a.iter().flatten()).copied().collect();
        if def.graph.eval_many(&roots, &env).iter().any(|x| !x.is_finite()) {
            return def.spans.constraints[c].clone();
        }
    }
    fallback.clone()
}

/// Operations to evaluate `roots` as trees, every shared subexpression recomputed where it is
/// used (what a generator without sharing would emit), saturating.
pub fn ops_without_sharing(g: &Graph, roots: &[NodeId]) -> u128 {
    let mut memo: std::collections::HashMap<NodeId, u128> = std::collections::HashMap::new();
    for id in g.topo_order(roots) {
        let v = g.children(id).iter().fold(g.op_count(id) as u128, |s, c| s.saturating_add(memo[c]));
        memo.insert(id, v);
    }
    roots.iter().fold(0u128, |s, r| s.saturating_add(memo[r]))
}

/// Operations to evaluate `roots` with every distinct subexpression computed once.
pub fn ops_with_sharing(g: &Graph, roots: &[NodeId]) -> usize {
    g.topo_order(roots).into_iter().map(|id| g.op_count(id)).sum()
}
