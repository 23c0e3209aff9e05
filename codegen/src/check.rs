//! Checks of a model at its initial state, before any code is emitted: the runtime's own
//! consistent initialization and reaction solver run on the interpreted model ([`GraphModel`]),
//! so that a model whose `M` is not positive definite, whose position constraints cannot be
//! satisfied, or whose constraints contradict each other (the paper's (1.3) fails) is rejected
//! at build time with a located error, not at the first step of a simulation; so is a declared
//! invariant that is not finite there, or 0 with a relative tolerance. Also the figures
//! `mechgen check` prints.

use mechgen_runtime::contact::{ForceOptions, ForceSolver};
use mechgen_runtime::init::{consistent_initial_values, InitError};
use mechgen_runtime::nalgebra::{Cholesky, DMatrix, DVector};
use mechgen_runtime::reaction::{ReactionError, ReactionOptions, ReactionSolver};
use mechgen_runtime::Model;

use crate::derive::{Derivatives, ModeRows};
use crate::diag::Diagnostic;
use crate::expr::{Graph, NodeId};
use crate::interp::GraphModel;
use crate::model::ModelDef;

/// What the checks found about one declared mode at the initial state.
#[derive(Clone, Debug)]
pub struct ModeCheck {
    pub name: String,
    pub rows: usize,
    /// Rank of `A` at the consistent initial state; `None` for a mode the initial state does
    /// not satisfy (one the run can enter later) or one the generator added.
    pub rank: Option<usize>,
    /// Structural non-zeros of `A`.
    pub a_nonzeros: usize,
    pub implicit: bool,
    /// Whether the mode has a reaction kernel (`M` diagonal or constant, at most
    /// `KERNEL_MAX_ROWS` rows).
    pub kernel: bool,
    /// The blocks of its rows that `G` does not couple ([`crate::blocks`]): how many, the rows
    /// of the largest, and the bandwidth of the largest that the runtime factors in band
    /// storage (`None`: none does).
    pub blocks: usize,
    pub largest_block: usize,
    pub band: Option<usize>,
}

/// The reaction solver's rank decision for one mode at the consistent initial state.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RankDecision {
    pub rank: usize,
    /// The pivot order the solver remembers (row indices), if it remembers one.
    pub order: Option<Vec<usize>>,
    /// A mode solved block by block: per block, the pivot order (indices into the block's
    /// rows) and rank it remembers, if it remembers one.
    pub blocks: Vec<Option<(Vec<usize>, usize)>>,
}

/// What the initial-state checks found: their diagnostics (empty: the model passes), per mode
/// the rank decision, and per mode with declared reactions how well they produce the
/// constraint force ([`reaction_fits`]).
#[derive(Clone, Debug, Default)]
pub struct InitialChecks {
    pub diagnostics: Vec<Diagnostic>,
    pub decisions: Vec<Option<RankDecision>>,
    pub reactions: Vec<ReactionFit>,
}

/// Runs the initial-state checks.
pub fn initial_state(def: &ModelDef, derived: &Derivatives, rows: &[ModeRows]) -> InitialChecks {
    let guesses = non_finite_guesses(def);
    if !guesses.is_empty() {
        return InitialChecks {
            diagnostics: guesses,
            decisions: vec![None; def.modes.len()],
            reactions: Vec::new(),
        };
    }
    if let Some(d) = singular_p(def) {
        return InitialChecks {
            diagnostics: vec![d],
            decisions: vec![None; def.modes.len()],
            reactions: Vec::new(),
        };
    }
    let model = GraphModel::new(def, rows);
    let d = model.dims();
    let mut diags: Vec<Diagnostic> = Vec::new();
    let mut ranks = Vec::new();
    let mut mass_reported = false;
    // The consistent initial state of each declared mode that passed its checks.
    let mut states: Vec<Option<(DVector<f64>, DVector<f64>)>> = vec![None; def.modes.len()];
    for (k, mode) in def.modes.iter().enumerate() {
        if mode.implicit {
            ranks.push(None);
            continue;
        }
        let at_mode = def.spans.modes.get(k).cloned().unwrap_or(def.spans.name.clone());
        let init = match consistent_initial_values(&model, k, 0.0, &Default::default()) {
            Ok(init) => init,
            // A mode the run may enter later (the rocking block's other pivot) need not hold at
            // the initial state: only the starting mode must (with `default_mode = "auto"`, some
            // declared mode, checked below).
            Err(InitError::PositionNotConverged { .. })
                if def.default_auto || k != def.default_mode =>
            {
                ranks.push(None);
                continue;
            }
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
        // A diagonal M by structure is positive definite when its diagonal is (no n³ Cholesky).
        let positive = if model.info().mass_diagonal {
            (0..d.u.0).all(|i| mass[(i, i)] > 0.0)
        } else {
            Cholesky::new(mass.clone()).is_some()
        };
        if !mass.iter().all(|x| x.is_finite()) || !positive {
            if !mass_reported {
                diags.push(
                    Diagnostic::new(
                        "the mass matrix M is not positive definite at the initial state",
                        def.spans.mass.clone(),
                    )
                    .with_hint(
                        "M is the matrix of the kinetic energy; every quasi-velocity needs inertia",
                    ),
                );
                mass_reported = true;
            }
            ranks.push(None);
            continue;
        }
        let mut solver = ReactionSolver::for_model(&model, ReactionOptions::default());
        // Block by block where the mode has blocks, as the run solves it (the generic solve and
        // the reaction kernel alike): a kernel expects each block's decision.
        let blocks = model.info().modes[k].blocks;
        match solver.solve_in_blocks(blocks, rows, &mass, &force, &a, &b) {
            Ok(stats) => {
                let order = solver
                    .pivot_memory()
                    .decision()
                    .filter(|(_, rank)| *rank == stats.rank && blocks.is_empty())
                    .map(|(order, _)| order);
                let blocks = (0..blocks.len()).map(|b| solver.block_decision(b)).collect();
                ranks.push(Some(RankDecision { rank: stats.rank, order, blocks }));
                states[k] = Some((q.clone(), u.clone()));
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
                diags.push(Diagnostic::new(
                    format!("mode `{}` at the initial state: {e}", mode.name),
                    at_mode,
                ));
                ranks.push(None);
            }
        }
    }
    if def.default_auto && diags.is_empty() && states.iter().all(Option::is_none) {
        diags.push(
            Diagnostic::new(
                "default_mode = \"auto\", but the initial state satisfies no declared mode",
                def.spans.initial.clone(),
            )
            .with_hint("check the guesses in [initial] q and which coordinates are `fixed`"),
        );
    }
    let (reaction_diags, fits) = reaction_fits(def, &model, &states);
    diags.extend(reaction_diags);
    InitialChecks { diagnostics: diags, decisions: ranks, reactions: fits }
}

/// Declared reactions whose least-squares fit of the constraint force leaves more than this,
/// relative, cannot produce it ([`reaction_fits`]).
pub const REACTION_FIT_TOL: f64 = 1e-8;

/// The λ-based test is made only where the constraint force is at least this fraction of
/// `|F| + |M u̇|` (`A'λ = M u̇ − F`, so the fraction is at most 1): below it `A'λ` is zero
/// physically, or so small that its rounding error (`ε (|F| + |M u̇|)`) would dominate its
/// relative residual. The structural test does not need it.
pub const FORCE_NEGLIGIBLE_REL: f64 = 1e-6;

/// How well the declared reactions of one mode produce its constraint force, at a consistent
/// state ([`reaction_fits`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ReactionFit {
    pub mode: String,
    /// The declared mode whose consistent initial state was used: the mode itself, or, for a mode
    /// added by releases, the first declared mode whose constraints contain its own.
    pub state_of: String,
    /// Whether every constraint of the mode belongs to a contact with a reaction active in it.
    pub covered: bool,
    /// The λ-based test: `|H x − y| / |y|`, `x` the least-squares solution, `y = A'λ` of the
    /// covered rows (all of `A'λ` when the mode is covered); `None` where `y` is negligible
    /// ([`FORCE_NEGLIGIBLE_REL`]).
    pub force: Option<f64>,
    /// The structural test, per contact with reactions active in the mode: the largest relative
    /// residual of the least-squares fit of a column of `A'` (a row of its constraints) by the
    /// columns of `H` of its reactions.
    pub contacts: Vec<(String, f64)>,
}

impl ReactionFit {
    /// The largest residual of both tests.
    pub fn largest(&self) -> f64 {
        self.contacts.iter().map(|c| c.1).chain(self.force).fold(0.0, f64::max)
    }
}

/// Whether the declared reactions can produce the constraint force, in every mode that has
/// reactions. A mode declared in the file is checked at its own consistent initial state; a mode
/// added for releases at the consistent initial state of the first declared mode whose
/// constraints contain its own, which satisfies its constraints too. In each mode, at that
/// state:
///
/// 1. **λ-based**: `y = A'λ` from the reaction solver (`M`, `F`, `A`, `b` of the mode), and the
///    least-squares `x` of `H x = y` ([`ForceSolver::decompose`]), as the runtime solves it after
///    every step: `|H x − y| / |y|`, when `y` is not negligible ([`FORCE_NEGLIGIBLE_REL`]).
/// 2. **Structural**, independent of the current λ (which is zero at a state of rest, and may be
///    zero in a friction direction at the initial state only): for each contact with reactions
///    active in the mode, every column of `A'` for the rows of that contact's active constraints
///    must lie in the range of that contact's columns of `H`, to a relative residual of its
///    least-squares fit of [`REACTION_FIT_TOL`]. This is what the declaration promises: whatever
///    `λ` the motion brings, the contact's reactions can produce its constraint force
///    `A_c'λ_c`. (Test 2 implies test 1; test 1 is the runtime's own figure.)
///
/// **Modes not covered by reactions.** A constraint is covered in a mode when it belongs to a
/// contact that has a reaction active in the mode (such a reaction's constraints are exactly the
/// contact's constraints in the mode). A mode may also have uncovered constraints: bilateral
/// ones in no contact, or those of a contact with no reaction declared for that set. Their part
/// of `A'λ` is no business of the declared reactions, so `H x = A'λ` cannot be expected for the
/// total; both tests compare only what the reactions are declared for: test 2 takes the columns
/// of `A'` of the covered rows only (it is per contact anyway), and test 1 takes
/// `y = Σ A_i'λ_i` over the covered rows `i`. Where covered and uncovered rows are redundant
/// together, the split of `λ` between them is not unique, but every split gives a `y` in the
/// range of the covered rows' `A'`, which test 2 has shown to be in `range(H)`; so neither test
/// rejects a correct declaration for it.
///
/// A residual above [`REACTION_FIT_TOL`] in either test is an error at the contact's first
/// active reaction (its `direction`, else its `at`), once per set of reactions. Not detectable,
/// and not an error: an `at` that names the wrong point but gives the same `H` — a point whose
/// velocity has the same partial derivatives `∂v_P/∂u` (a point of the same body on the line of
/// action of a force along `direction`, or any velocity that differs from the right one by
/// terms free of `u`); the forces it reports are then the same.
pub fn reaction_fits(
    def: &ModelDef,
    model: &GraphModel,
    states: &[Option<(DVector<f64>, DVector<f64>)>],
) -> (Vec<Diagnostic>, Vec<ReactionFit>) {
    let mut diags = Vec::new();
    let mut fits = Vec::new();
    let max_columns = model.info().max_reaction_columns;
    if max_columns == 0 {
        return (diags, fits);
    }
    let dims = model.dims();
    let n = dims.u.0;
    let mut fs = ForceSolver::with_sizes(n, max_columns, 0, ForceOptions::default());
    let mut h = DMatrix::zeros(n, max_columns);
    // Sets of reactions already reported, so that one mistake is reported once.
    let mut reported: Vec<Vec<usize>> = Vec::new();
    let t = 0.0;
    for (k, mode) in def.modes.iter().enumerate() {
        if mode.reactions.is_empty() {
            continue;
        }
        let source = if mode.implicit {
            (0..def.modes.len()).find(|&j| {
                !def.modes[j].implicit
                    && states[j].is_some()
                    && mode.constraints.iter().all(|c| def.modes[j].constraints.contains(c))
            })
        } else {
            states[k].as_ref().map(|_| k)
        };
        let Some(j) = source else { continue };
        let Some((q, u)) = states[j].as_ref() else { continue };
        let mut mass = DMatrix::zeros(n, n);
        model.mass(t, q, &mut mass);
        let mut force = DVector::zeros(n);
        model.force(t, q, u, &mut force);
        let mut a = DMatrix::zeros(dims.c.0, n);
        let mut b = DVector::zeros(dims.c.0);
        let rows = model.constraint_accel(k, t, q, u, &mut a, &mut b);
        let mut solver = ReactionSolver::for_model(model, ReactionOptions::default());
        let blocks = model.info().modes[k].blocks;
        if solver.solve_in_blocks(blocks, rows, &mass, &force, &a, &b).is_err() {
            continue; // the mode's own checks (or the run) report it
        }
        let cols = model.reaction_basis(k, t, q, u, &mut h);
        // The columns of each active reaction, the rows of each constraint.
        let mut col_of = Vec::new();
        let mut c0 = 0;
        for &r in &mode.reactions {
            let w = def.reactions[r].columns();
            col_of.push((r, c0..c0 + w));
            c0 += w;
        }
        let mut row_of = Vec::new();
        let mut r0 = 0;
        for &c in &mode.constraints {
            let w = def.constraints[c].rows.len();
            row_of.push((c, r0..r0 + w));
            r0 += w;
        }
        debug_assert_eq!((c0, r0), (cols, rows), "columns of H and rows of A per mode");
        let mut contacts: Vec<usize> = Vec::new();
        for &r in &mode.reactions {
            if !contacts.contains(&def.reactions[r].contact) {
                contacts.push(def.reactions[r].contact);
            }
        }
        let covered =
            |c: usize| contacts.iter().any(|&ct| def.contacts[ct].constraints.contains(&c));
        let all_covered = mode.constraints.iter().all(|&c| covered(c));

        // 1. λ-based: y = A'λ of the covered rows.
        let lambda = solver.lambda();
        let y: DVector<f64> = if all_covered {
            solver.reaction().clone()
        } else {
            let mut y = DVector::zeros(n);
            for (c, range) in &row_of {
                if covered(*c) {
                    for i in range.clone() {
                        for jj in 0..n {
                            y[jj] += a[(i, jj)] * lambda[i];
                        }
                    }
                }
            }
            y
        };
        let scale = force.norm() + (&mass * solver.udot()).norm();
        let y_norm = y.norm();
        let force_fit = if y_norm > 0.0 && y_norm > FORCE_NEGLIGIBLE_REL * scale {
            fs.basis_mut().columns_mut(0, cols).copy_from(&h.columns(0, cols));
            fs.decompose(cols, y.as_slice()).ok().map(|st| st.residual_rel)
        } else {
            None
        };

        // 2. Structural, per contact.
        let mut per_contact = Vec::new();
        for &ct in &contacts {
            let mine: Vec<usize> = mode
                .reactions
                .iter()
                .copied()
                .filter(|&r| def.reactions[r].contact == ct)
                .collect();
            let mut kc = 0;
            for (r, range) in &col_of {
                if mine.contains(r) {
                    for c in range.clone() {
                        fs.basis_mut().set_column(kc, &h.column(c));
                        kc += 1;
                    }
                }
            }
            let mut worst = 0.0f64;
            for (c, range) in &row_of {
                if !def.contacts[ct].constraints.contains(c) {
                    continue;
                }
                for i in range.clone() {
                    let column: Vec<f64> = (0..n).map(|jj| a[(i, jj)]).collect();
                    if column.iter().all(|&x| x == 0.0) {
                        continue;
                    }
                    match fs.decompose(kc, &column) {
                        Ok(st) => worst = worst.max(st.residual_rel),
                        Err(_) => worst = f64::NAN,
                    }
                }
            }
            per_contact.push((ct, mine, worst));
        }

        let in_mode = if mode.implicit {
            format!(
                "mode `{}` (reached by releases or closures; at the initial state of `{}`)",
                mode.name, def.modes[j].name
            )
        } else {
            format!("mode `{}`", mode.name)
        };
        let hint = "`at` is the velocity of the point the force acts at (a contact point, `v + cross(w, rho)`, not the centre's `v`), and a contact's reactions must be able to produce every force its constraints exert";
        let mut any = false;
        for (ct, mine, worst) in &per_contact {
            // NaN (a non-finite H or A at the state) is left to the other checks and the run.
            if worst.partial_cmp(&REACTION_FIT_TOL) != Some(std::cmp::Ordering::Greater)
                || reported.contains(mine)
            {
                continue;
            }
            any = true;
            reported.push(mine.clone());
            diags.push(
                Diagnostic::new(
                    format!("the declared reactions of contact `{}` cannot produce the constraint force in {in_mode}: residual {worst:.1e} (relative); check `at` and `direction`", def.contacts[*ct].name),
                    def.spans.reactions.get(mine[0]).cloned().unwrap_or(def.spans.name.clone()),
                )
                .with_hint(hint),
            );
        }
        if let Some(r) = force_fit.filter(|&r| r > REACTION_FIT_TOL) {
            if !any && !reported.contains(&mode.reactions) {
                reported.push(mode.reactions.clone());
                let names: Vec<String> =
                    contacts.iter().map(|&c| format!("`{}`", def.contacts[c].name)).collect();
                diags.push(
                    Diagnostic::new(
                        format!("the declared reactions of contact{} {} cannot produce the constraint force in {in_mode}: residual {r:.1e} (relative); check `at` and `direction`", if names.len() == 1 { "" } else { "s" }, names.join(", ")),
                        def.spans.reactions.get(mode.reactions[0]).cloned().unwrap_or(def.spans.name.clone()),
                    )
                    .with_hint(hint),
                );
            }
        }
        fits.push(ReactionFit {
            mode: mode.name.clone(),
            state_of: def.modes[j].name.clone(),
            covered: all_covered,
            force: force_fit,
            contacts: per_contact
                .into_iter()
                .map(|(ct, _, w)| (def.contacts[ct].name.clone(), w))
                .collect(),
        });
    }
    (diags, fits)
}

/// The declared invariants at the consistent initial state of the default mode (default
/// parameters): each must be finite there, and a relative one must not be 0 there (its tolerance
/// would be relative to 0). Other parameters or initial states are only known at run time, where
/// `InvariantCheck` reports the same.
fn invariants_at_start(
    def: &ModelDef,
    model: &GraphModel,
    q: &DVector<f64>,
    u: &DVector<f64>,
) -> Vec<Diagnostic> {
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
    let q = def
        .graph
        .eval_many(&def.initial_q, &crate::expr::Env { t: 0.0, q: &[], u: &[], p: &p, r: &[] });
    (p, q)
}

/// The initial coordinates of `[initial] q` that are not finite with the parameters' defaults
/// (`"0.0 / 0.0"` of parameters, `sqrt(-a)`), each at its entry: nothing else can start from them,
/// and every later check would fail on them far from the cause.
fn non_finite_guesses(def: &ModelDef) -> Vec<Diagnostic> {
    let (_, q) = initial_guess(def);
    q.iter()
        .enumerate()
        .filter(|(_, x)| !x.is_finite())
        .map(|(i, x)| {
            let span = def.spans.initial_q.get(i).cloned().flatten().unwrap_or(def.spans.initial.clone());
            Diagnostic::new(format!("the initial value of coordinate `{}` is not finite ({x}) with the parameters' defaults", def.coordinates[i]), span)
                .with_hint("an initial coordinate is evaluated from the parameter defaults: a division by zero, or sqrt or ln of a negative number, gives NaN")
        })
        .collect()
}

/// `[quasi_velocities]`: `P = ∂u/∂q̇` must be invertible at the initial coordinates (as given:
/// `W = P⁻¹` is needed before consistent initialization can even start). A pivot of the symbolic
/// elimination that vanishes there, relative to the largest, makes it singular.
fn singular_p(def: &ModelDef) -> Option<Diagnostic> {
    let pf = def.p_form.as_ref()?;
    let (p, q) = initial_guess(def);
    let pivots =
        def.graph.eval_many(&pf.pivots, &crate::expr::Env { t: 0.0, q: &q, u: &[], p: &p, r: &[] });
    let scale = pivots.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (k, bad) = pivots.iter().enumerate().find(|(_, x)| {
        x.abs().partial_cmp(&(1e-12 * scale)) != Some(std::cmp::Ordering::Greater)
    })?;
    Some(
        Diagnostic::new(format!("P = ∂u/∂q̇ is singular at the initial state (denominator {k} of W = P⁻¹ is {bad:.3e} there)"), pf.span.clone())
            .with_hint("the quasi-velocities must determine every coordinate rate there: change the initial coordinates or the definition of u"),
    )
}

/// Where in the file a quantity named by the runtime (`"M"`, `"F"`, `"φ"`, …) that is not
/// finite at the initial guess is declared: for constraint quantities, the first constraint of
/// the mode whose expressions are not finite there.
fn span_of(
    def: &ModelDef,
    derived: &Derivatives,
    mode: usize,
    quantity: &str,
    fallback: &std::ops::Range<usize>,
) -> std::ops::Range<usize> {
    match quantity {
        "M" => return def.spans.mass.clone(),
        "F" => return def.spans.force.clone(),
        _ => {}
    }
    let (p, q) = initial_guess(def);
    let u = def
        .graph
        .eval_many(&def.initial_u, &crate::expr::Env { t: 0.0, q: &q, u: &[], p: &p, r: &[] });
    let env = crate::expr::Env { t: 0.0, q: &q, u: &u, p: &p, r: &[] };
    for &c in &def.modes[mode].constraints {
        let d = &derived.constraints[c];
        let roots: Vec<NodeId> = d
            .phi
            .iter()
            .chain(&d.velocity_form)
            .chain(&d.b)
            .chain(d.a.iter().flatten())
            .copied()
            .collect();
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
        let v =
            g.children(id).iter().fold(g.op_count(id) as u128, |s, c| s.saturating_add(memo[c]));
        memo.insert(id, v);
    }
    roots.iter().fold(0u128, |s, r| s.saturating_add(memo[r]))
}

/// Operations to evaluate `roots` with every distinct subexpression computed once.
pub fn ops_with_sharing(g: &Graph, roots: &[NodeId]) -> usize {
    g.topo_order(roots).into_iter().map(|id| g.op_count(id)).sum()
}
