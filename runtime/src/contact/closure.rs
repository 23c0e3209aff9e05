//! What happens when a gap closes (docs/design/variable-structure.md#impacts): which of the
//! contacts at zero gap take part in the impact, the jump of the velocities, and the mode after.
//!
//! The jump is the seed's formula (2.5) at impulse level ([`ImpactSolver`]): the rows `A` of the
//! contacts that take part, and the change `A Δu = dv` they ask for,
//!
//! - a contact held before the impact, or one that closes plastically (`e = 0`, or captured):
//!   all of its constraint velocities 0 after, `dv = −r(u⁻)` on its rows (`r` the velocity form of
//!   the constraints, [`Model::velocity_residual`]);
//! - a contact that bounces (`e > 0`): its normal velocity, the gap rate `ġ = n u + γ`
//!   ([`Model::gap_rates`]), reversed and scaled by `e`, `n Δu = −(1 + e) ġ⁻`, and its other
//!   constraint velocities 0: each of its rows `A_i` with its normal part taken out,
//!   `A_i − k_i n` with `k_i = A_i M⁻¹ n' / (n M⁻¹ n')`, and `dv_i = −(r_i − k_i ġ)(u⁻)`.
//!   `M⁻¹` is the metric in which "normal part" does not depend on the choice of quasi-velocities.
//!
//! The participating set is chosen by enumeration: among the contacts at zero gap (held ones, the
//! closing one, others that touch within the gap margin), every subset is tried, the largest
//! first (then in model order), until one is admissible at impulse level: every participating
//! contact's normal impulse pushes (the minimum-norm impulses, where they are indeterminate), and
//! no contact at zero gap that does not take part approaches after the impact. With `k`
//! candidates that is up to `2^k` solves; [`MAX_IMPACT_CONTACTS`] bounds `k` (a larger count
//! would need Lemke's algorithm for the linear complementarity problem).
//!
//! A closure is *captured*, and then treated as plastic with every contact at zero gap held
//! (whatever the impulse signs), when it approaches slower than the contact's
//! `capture_velocity` (or the run's), or when the contact closes before its gap ever opened
//! beyond the run's noise margin (the rebound before it was too small to resolve): this is what
//! ends a Zeno sequence of bounces.

use super::forces::{at_least, contact_active, ForceSolver};
use super::impact::ImpactSolver;
use super::settings::ContactSettings;
use crate::model::{Model, ModelAllocator, ModelInfo};
use crate::motion::{SimError, StateReport, CONSISTENCY_DRIFT_FACTOR};
use crate::reaction::{ReactionError, ReactionOptions};
use nalgebra::{DMatrix, DVector, DefaultAllocator, Dyn, OMatrix, OVector, U1};

/// The most contacts at zero gap one impact chooses among (`2^12` candidate sets).
pub const MAX_IMPACT_CONTACTS: usize = 12;

/// A normal impulse above `−IMPULSE_TOL_REL · (largest normal impulse of the candidate)` counts
/// as pushing: the solve leaves round-off of about `1e-15` of that, a pulling impulse that
/// matters is of its order.
pub const IMPULSE_TOL_REL: f64 = 1e-9;

/// What an impact did; [`Event::impact`](crate::Event) of an event of kind `impact` or
/// `capture`.
#[derive(Clone, Debug, PartialEq)]
pub struct Impact {
    /// The contacts that took part (their constraints imposed by the impulse), model order.
    pub contacts: Vec<&'static str>,
    /// Of those, the ones that bounced (`e > 0`): open after the impact.
    pub bounced: Vec<&'static str>,
    /// The contacts captured, each with the number of bounces it made since it was last held.
    pub captured: Vec<(&'static str, usize)>,
    /// Contacts held before the impact that it lifted off (open after).
    pub lifted: Vec<&'static str>,
    pub u_before: Vec<f64>,
    pub u_after: Vec<f64>,
    /// The generalized impulse `A'Λ = M Δu`.
    pub impulse: Vec<f64>,
    /// Per participating contact with a gap: its normal impulse (`≥ 0` pushes), from the
    /// minimum-norm `Λ`; in units of the gap's conjugate (a force times time for a distance).
    pub normal_impulses: Vec<(&'static str, f64)>,
    /// Per contact at zero gap: the gap rate before and after.
    pub gap_rates: Vec<(&'static str, f64, f64)>,
    /// The declared reactions of the participating contacts, as impulses (minimum-norm where
    /// they are indeterminate): name and components.
    pub reactions: Vec<(&'static str, Vec<f64>)>,
    /// The impulses are indeterminate: the participating contacts' rows are dependent (the split
    /// of `Λ` among them is not unique, `A'Λ` is), or the declared reactions are indeterminate.
    pub indeterminate: bool,
    /// Rank and rows of the impact's `A`.
    pub rank: usize,
    pub rows: usize,
    /// The mode whose constraints the impulse imposed.
    pub impact_mode: usize,
    /// The declared invariants and the output `energy`, where declared: name, value before and
    /// after.
    pub changes: Vec<(&'static str, f64, f64)>,
}

/// The closure being resolved.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Closure {
    pub(crate) t: f64,
    pub(crate) contact: usize,
    /// The gap closed before it had opened beyond its margin since the last segment start.
    pub(crate) unresolved: bool,
}

/// What the run's monitor knows at the closure: per contact, whether its gap is watched and its
/// margin, the approach rate that counts, and the bounces since it was last held.
pub(crate) struct GapState<'a> {
    pub(crate) watched: &'a [bool],
    pub(crate) margin: &'a [f64],
    pub(crate) rate_tol: f64,
    pub(crate) bounces: &'a [usize],
}

/// The outcome: the record, the mode after and `u⁺`.
pub(crate) struct Resolved<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub(crate) impact: Impact,
    pub(crate) mode_after: usize,
    pub(crate) u_after: OVector<f64, M::U>,
}

/// The quantities at the closure that every candidate set uses.
struct AtClosure {
    n: usize,
    mass: DMatrix<f64>,
    minv: DMatrix<f64>,
    /// Per contact: gap, gap rate before, normal row `n` (`∂ġ/∂u`).
    gap: Vec<f64>,
    rate: Vec<f64>,
    normal: DMatrix<f64>,
    /// Per contact: active in the mode before.
    active: Vec<bool>,
    /// Per constraint: its contact.
    owner: Vec<Option<usize>>,
}

/// One candidate set's solve.
struct Candidate {
    impact_mode: usize,
    bouncing: Vec<usize>,
    du: DVector<f64>,
    impulse: DVector<f64>,
    /// Rows of the impact system and the owner of each (`None`: no contact).
    a: DMatrix<f64>,
    row_owner: Vec<Option<usize>>,
    rank: usize,
}

/// Resolves the closure `closure` in `mode` at `(t, q, u⁻)`. `None`: no admissible set was
/// found and some candidate set has no mode in the model (a hand-written [`ModelInfo`] not closed
/// under closures; generated models always are), so the run cannot go on.
#[allow(clippy::too_many_arguments)]
pub(crate) fn resolve<M: Model>(
    model: &M,
    settings: &ContactSettings,
    mode: usize,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
    closure: Closure,
    state: &GapState<'_>,
) -> Result<Option<Resolved<M>>, SimError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let t = closure.t;
    let at = || StateReport::new(model, mode, t, q, u);
    let fail = |reason: String| SimError::Impact {
        contact: info.contacts[closure.contact].name,
        reason,
        at: at(),
    };
    let c =
        at_closure(model, mode, t, q, u).map_err(|error| SimError::Reaction { error, at: at() })?;
    let nk = info.contacts.len();

    // The contacts at zero gap: held, closing, or touching within their margin.
    let candidates: Vec<usize> = (0..nk)
        .filter(|&k| {
            info.contacts[k].has_gap
                && (c.active[k]
                    || k == closure.contact
                    || (state.watched[k] && c.gap[k] <= state.margin[k]))
        })
        .collect();
    if candidates.len() > MAX_IMPACT_CONTACTS {
        return Err(fail(format!(
            "{} contacts at zero gap, more than the {MAX_IMPACT_CONTACTS} the enumeration of participating sets handles",
            candidates.len()
        )));
    }
    let vscale = candidates.iter().fold(0.0f64, |a, &k| a.max(c.rate[k].abs()));
    let rate_tol = state.rate_tol.max(IMPULSE_TOL_REL * vscale);
    let closing = |k: usize| !c.active[k] && c.rate[k] < -rate_tol;
    let capture_velocity =
        |k: usize| info.contacts[k].capture_velocity.or(settings.capture_velocity).unwrap_or(0.0);
    let captured: Vec<usize> = candidates
        .iter()
        .copied()
        .filter(|&k| {
            (k == closure.contact || closing(k))
                && (-c.rate[k] < capture_velocity(k)
                    || (k == closure.contact && closure.unresolved))
        })
        .collect();

    // Candidate sets as bit masks over `candidates`, the largest first, then in model order.
    let all = (1u32 << candidates.len()) - 1;
    let mut masks: Vec<u32> = if captured.is_empty() { (0..=all).collect() } else { vec![all] };
    masks
        .sort_by_key(|&m| (std::cmp::Reverse(m.count_ones()), std::cmp::Reverse(m.reverse_bits())));
    let mut last_reason = None;
    let mut no_mode = false;
    for mask in masks {
        let set: Vec<usize> = (0..candidates.len())
            .filter(|&i| mask & (1 << i) != 0)
            .map(|i| candidates[i])
            .collect();
        let bouncing: Vec<usize> = if captured.is_empty() {
            set.iter()
                .copied()
                .filter(|&k| {
                    (k == closure.contact || closing(k)) && info.contacts[k].restitution > 0.0
                })
                .collect()
        } else {
            Vec::new()
        };
        let cand = match solve_set(model, settings, mode, t, q, u, &c, &candidates, &set, bouncing)
        {
            Ok(cand) => cand,
            Err(SetFailure::NoMode) => {
                no_mode = true;
                continue;
            }
            Err(SetFailure::Rejected(reason)) => {
                last_reason = Some(reason);
                continue;
            }
            Err(SetFailure::Error(error)) => return Err(SimError::Reaction { error, at: at() }),
        };
        let mut u_after = u.clone_owned();
        for j in 0..c.n {
            u_after[j] += cand.du[j];
        }
        let mut rate_after = vec![0.0; nk];
        model.gap_rates(t, q, &u_after, &mut rate_after);
        let normal_impulses = normal_impulses(&c, &cand, &set);
        if captured.is_empty() {
            if let Some(reason) =
                inadmissible(info, &candidates, &set, &normal_impulses, &rate_after, rate_tol)
            {
                last_reason = Some(reason);
                continue;
            }
        }
        let chosen = Finish {
            candidates: &candidates,
            set: &set,
            captured: &captured,
            cand,
            rate_after,
            normal_impulses,
        };
        return finish(model, settings, t, q, u, u_after, &c, state, chosen)
            .map(Some)
            .map_err(fail);
    }
    // A set without a mode might have been the admissible one: the model cannot say.
    match last_reason {
        Some(reason) if !no_mode => Err(fail(reason)),
        _ => Ok(None),
    }
}

/// Gaps, rates, normals and `M` at the closure.
fn at_closure<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
) -> Result<AtClosure, ReactionError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let d = model.dims();
    let (n, nk) = (u.nrows(), info.contacts.len());
    let mut gap = vec![0.0; nk];
    model.gaps(t, q, &mut gap);
    let mut rate = vec![0.0; nk];
    model.gap_rates(t, q, u, &mut rate);
    // `ġ` is affine in `u`: its row `n` from `n + 1` evaluations.
    let mut probe = OVector::<f64, M::U>::zeros_generic(d.u, U1);
    let mut r0 = vec![0.0; nk];
    model.gap_rates(t, q, &probe, &mut r0);
    let mut normal = DMatrix::zeros(nk, n);
    let mut rj = vec![0.0; nk];
    for j in 0..n {
        probe[j] = 1.0;
        model.gap_rates(t, q, &probe, &mut rj);
        probe[j] = 0.0;
        for k in 0..nk {
            normal[(k, j)] = rj[k] - r0[k];
        }
    }
    let mut m = OMatrix::<f64, M::U, M::U>::zeros_generic(d.u, d.u);
    model.mass(t, q, &mut m);
    let mass = DMatrix::from_column_slice(n, n, m.as_slice());
    if !mass.iter().all(|x| x.is_finite()) {
        return Err(ReactionError::NonFinite { quantity: "M" });
    }
    let minv = mass.clone().cholesky().ok_or(ReactionError::MassNotPositiveDefinite)?.inverse();
    let mut owner = vec![None; info.constraints.len()];
    for (k, ct) in info.contacts.iter().enumerate() {
        for &x in ct.constraints {
            owner[x] = Some(k);
        }
    }
    let active = (0..nk).map(|k| contact_active(info, mode, k)).collect();
    Ok(AtClosure { n, mass, minv, gap, rate, normal, active, owner })
}

enum SetFailure {
    /// No mode has the constraints this set imposes.
    NoMode,
    /// This set cannot be the impact: its rows ask for incompatible velocities.
    Rejected(String),
    Error(ReactionError),
}

/// The constraints the impulse of `set` imposes: the mode's own, without those of the candidates
/// left out, and the `closes` constraints of the set's contacts not active before.
fn impact_constraints(
    info: &ModelInfo,
    mode: usize,
    c: &AtClosure,
    candidates: &[usize],
    set: &[usize],
) -> Vec<usize> {
    let mut cs: Vec<usize> = info.modes[mode]
        .constraints
        .iter()
        .copied()
        .filter(|&x| c.owner[x].is_none_or(|k| !candidates.contains(&k) || set.contains(&k)))
        .collect();
    for &k in set.iter().filter(|&&k| !c.active[k]) {
        for &x in info.contacts[k].closes {
            if !cs.contains(&x) {
                cs.push(x);
            }
        }
    }
    cs
}

/// The mode whose constraints are exactly `set`.
fn mode_with(info: &ModelInfo, set: &[usize]) -> Option<usize> {
    info.modes.iter().position(|m| {
        m.constraints.len() == set.len() && set.iter().all(|x| m.constraints.contains(x))
    })
}

fn constraint_names(info: &ModelInfo, set: &[usize]) -> String {
    let names: Vec<&str> = set.iter().map(|&x| info.constraints[x].name).collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

/// The jump of one candidate set.
#[allow(clippy::too_many_arguments)]
fn solve_set<M: Model>(
    model: &M,
    settings: &ContactSettings,
    mode: usize,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
    c: &AtClosure,
    candidates: &[usize],
    set: &[usize],
    bouncing: Vec<usize>,
) -> Result<Candidate, SetFailure>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let cs = impact_constraints(info, mode, c, candidates, set);
    let impact_mode = mode_with(info, &cs).ok_or(SetFailure::NoMode)?;
    let d = model.dims();
    let mut a_m = OMatrix::<f64, M::C, M::U>::zeros_generic(d.c, d.u);
    let mut b_m = OVector::<f64, M::C>::zeros_generic(d.c, U1);
    let rows = model.constraint_accel(impact_mode, t, q, u, &mut a_m, &mut b_m);
    let mut r_m = OVector::<f64, M::C>::zeros_generic(d.c, U1);
    model.velocity_residual(impact_mode, t, q, u, &mut r_m);
    let n = c.n;
    let total = rows + bouncing.len();
    let mut a = DMatrix::zeros(total.max(1), n);
    let mut dv = DVector::zeros(total.max(1));
    let mut row_owner = Vec::with_capacity(total);
    let mut i = 0;
    for &x in info.modes[impact_mode].constraints {
        let owner = c.owner[x];
        for _ in 0..info.constraints[x].rows {
            let bounce = owner.filter(|k| bouncing.contains(k));
            let mut r = r_m[i];
            for j in 0..n {
                a[(i, j)] = a_m[(i, j)];
            }
            if let Some(k) = bounce {
                // The row without its normal part (in the metric M⁻¹).
                let nk = c.normal.row(k);
                let minv_n = &c.minv * nk.transpose();
                let ki = (a.row(i) * &minv_n)[0] / (nk * &minv_n)[0];
                for j in 0..n {
                    a[(i, j)] -= ki * nk[j];
                }
                r -= ki * c.rate[k];
            }
            dv[i] = -r;
            row_owner.push(owner);
            i += 1;
        }
    }
    for &k in &bouncing {
        for j in 0..n {
            a[(i, j)] = c.normal[(k, j)];
        }
        dv[i] = -(1.0 + info.contacts[k].restitution) * c.rate[k];
        row_owner.push(Some(k));
        i += 1;
    }
    let reaction = ReactionOptions {
        // Redundant held rows agree only up to the drift of the motion, as along it.
        consistency_tol_rel: settings
            .reaction
            .consistency_tol_rel
            .max(CONSISTENCY_DRIFT_FACTOR * settings.rtol),
        ..settings.reaction
    };
    let mut solver = ImpactSolver::<Dyn, Dyn>::new(Dyn(n), Dyn(total.max(1)), reaction);
    let st = match solver.jump_by(total, &c.mass, &a, &dv) {
        Ok(st) => st,
        Err(ReactionError::Inconsistent { relative, .. }) => {
            return Err(SetFailure::Rejected(format!(
                "with {{{}}} the rows ask for incompatible velocities (|Gλ − c|/|c| = {relative:.1e})",
                constraint_names(info, &cs)
            )))
        }
        Err(e) => return Err(SetFailure::Error(e)),
    };
    Ok(Candidate {
        impact_mode,
        bouncing,
        du: DVector::from_column_slice(solver.du().as_slice()),
        impulse: DVector::from_column_slice(solver.impulse().as_slice()),
        a: a.rows(0, total).into_owned(),
        row_owner,
        rank: st.rank,
    })
}

/// Per contact of `set`: its normal impulse `n M⁻¹ y_k / (n M⁻¹ n')`, `y_k = A_k'Λ_k` its part of
/// the impulse with the minimum-norm `Λ`.
fn normal_impulses(c: &AtClosure, cand: &Candidate, set: &[usize]) -> Vec<(usize, f64)> {
    if cand.a.nrows() == 0 {
        return set.iter().map(|&k| (k, 0.0)).collect();
    }
    let at = cand.a.transpose();
    let eps = 1e-12 * at.amax().max(f64::MIN_POSITIVE);
    let lambda = match at.clone().pseudo_inverse(eps) {
        Ok(p) => p * &cand.impulse,
        Err(_) => return set.iter().map(|&k| (k, f64::NAN)).collect(),
    };
    set.iter()
        .map(|&k| {
            let mut y = DVector::zeros(c.n);
            for (i, owner) in cand.row_owner.iter().enumerate() {
                if *owner == Some(k) {
                    y += at.column(i) * lambda[i];
                }
            }
            let nk = c.normal.row(k).transpose();
            let minv_n = &c.minv * &nk;
            (k, minv_n.dot(&y) / nk.dot(&minv_n))
        })
        .collect()
}

/// Why `set` is not an admissible impact: a participating contact pulls, or a contact at zero gap
/// left out approaches after.
fn inadmissible(
    info: &ModelInfo,
    candidates: &[usize],
    set: &[usize],
    normal: &[(usize, f64)],
    rate_after: &[f64],
    rate_tol: f64,
) -> Option<String> {
    let pmax = normal.iter().fold(0.0f64, |a, (_, p)| a.max(p.abs()));
    if let Some((k, p)) = normal.iter().find(|(_, p)| !at_least(*p, -IMPULSE_TOL_REL * pmax)) {
        return Some(format!(
            "with {} taking part, the normal impulse of {} would pull ({p:.3e})",
            names(info, set),
            info.contacts[*k].name
        ));
    }
    let approaching =
        candidates.iter().find(|&&k| !set.contains(&k) && !at_least(rate_after[k], -rate_tol));
    approaching.map(|&k| {
        format!(
            "with {} taking part, {} would approach after the impact (gap rate {:.3e})",
            names(info, set),
            info.contacts[k].name,
            rate_after[k]
        )
    })
}

fn names(info: &ModelInfo, set: &[usize]) -> String {
    if set.is_empty() {
        return "no contact".into();
    }
    set.iter().map(|&k| info.contacts[k].name).collect::<Vec<_>>().join(", ")
}

/// The chosen set's solve and checks, for [`finish`].
struct Finish<'a> {
    candidates: &'a [usize],
    set: &'a [usize],
    captured: &'a [usize],
    cand: Candidate,
    rate_after: Vec<f64>,
    normal_impulses: Vec<(usize, f64)>,
}

/// The mode after, the declared reactions as impulses, and the record.
#[allow(clippy::too_many_arguments)]
fn finish<M: Model>(
    model: &M,
    settings: &ContactSettings,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
    u_after: OVector<f64, M::U>,
    c: &AtClosure,
    state: &GapState<'_>,
    f: Finish<'_>,
) -> Result<Resolved<M>, String>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let cand = &f.cand;
    let after: Vec<usize> = info.modes[cand.impact_mode]
        .constraints
        .iter()
        .copied()
        .filter(|&x| c.owner[x].is_none_or(|k| !cand.bouncing.contains(&k)))
        .collect();
    let mode_after = mode_with(info, &after).ok_or_else(|| {
        format!(
            "no mode has the constraints {{{}}} that hold after the bounce",
            constraint_names(info, &after)
        )
    })?;
    let mut y = u.clone_owned();
    y.copy_from_slice(cand.impulse.as_slice());

    // The declared reactions of the impact mode, as impulses.
    let mut reactions = Vec::new();
    let mut reactions_indeterminate = false;
    let mi = &info.modes[cand.impact_mode];
    if !mi.reactions.is_empty() {
        let mut solver = ForceSolver::new(model, settings.forces);
        if let Ok(st) = solver.solve(model, cand.impact_mode, t, q, u, &y) {
            reactions_indeterminate = !st.determinate;
            let mut off = 0;
            for &r in mi.reactions {
                let cols = info.reactions[r].columns;
                reactions.push((info.reactions[r].name, solver.x()[off..off + cols].to_vec()));
                off += cols;
            }
        }
    }
    let changes = changes(model, t, q, u, &u_after);
    let name = |k: usize| info.contacts[k].name;
    let impact = Impact {
        contacts: f.set.iter().map(|&k| name(k)).collect(),
        bounced: cand.bouncing.iter().map(|&k| name(k)).collect(),
        captured: f.captured.iter().map(|&k| (name(k), state.bounces[k])).collect(),
        lifted: f
            .candidates
            .iter()
            .copied()
            .filter(|&k| c.active[k] && !f.set.contains(&k))
            .map(name)
            .collect(),
        u_before: u.iter().copied().collect(),
        u_after: u_after.iter().copied().collect(),
        impulse: cand.impulse.iter().copied().collect(),
        normal_impulses: f.normal_impulses.iter().map(|&(k, p)| (name(k), p)).collect(),
        gap_rates: f.candidates.iter().map(|&k| (name(k), c.rate[k], f.rate_after[k])).collect(),
        reactions,
        // A bouncing contact's rows without their normal part and its normal row are dependent
        // by construction (one dependency each); only a dependency beyond those is redundancy.
        indeterminate: cand.rank + cand.bouncing.len() < cand.a.nrows() || reactions_indeterminate,
        rank: cand.rank,
        rows: cand.a.nrows(),
        impact_mode: cand.impact_mode,
        changes,
    };
    Ok(Resolved { impact, mode_after, u_after })
}

/// The declared invariants and the output `energy` before and after the jump.
fn changes<M: Model>(
    model: &M,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
    u_after: &OVector<f64, M::U>,
) -> Vec<(&'static str, f64, f64)>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let ni = info.invariants.len();
    let (mut before, mut after) = (vec![0.0; ni], vec![0.0; ni]);
    model.invariants(t, q, u, &mut before);
    model.invariants(t, q, u_after, &mut after);
    let mut out: Vec<(&'static str, f64, f64)> = info
        .invariants
        .iter()
        .zip(before.iter().zip(&after))
        .map(|(i, (&b, &a))| (i.name, b, a))
        .collect();
    if let Some(e) = info.outputs.iter().position(|&o| o == "energy") {
        if !out.iter().any(|(n, _, _)| *n == "energy") {
            let no = info.outputs.len();
            let (mut ob, mut oa) = (vec![0.0; no], vec![0.0; no]);
            model.outputs(t, q, u, &mut ob);
            model.outputs(t, q, u_after, &mut oa);
            out.push(("energy", ob[e], oa[e]));
        }
    }
    out
}
