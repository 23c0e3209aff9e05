//! Whether a release may continue in the mode without the contact, and if not, which mode it
//! continues in.
//!
//! A unilateral condition fails when a contact's reaction reaches the limit of what the contact
//! can bear (a normal force reaching 0). Removing the contact's constraints there is right only if
//! the contact then really opens. With a frictionless contact it does: the reaction removed is 0,
//! the accelerations are continuous, and the gap opens like `(t − t_r)³`. A rolling contact is
//! different: when its normal force reaches 0 its friction force in general does not, and removing
//! the whole contact removes that friction too. The accelerations jump, and the gap's acceleration
//! in the mode without the contact may be negative: the body would move *into* the support at
//! once. (The seed's sphere in S2: at the release of line 1, `g̈ = −0.66 m/s²` without the
//! contact, and the "free" motion passes 0.56 mm through the line before it leaves it.)
//!
//! So at every release [`choose`] computes the gap's acceleration in the target mode (a central
//! difference on two small RK4 steps of that mode, forward and backward). If the gap does not close
//! (`g̈ ≥ −tol`), the target stands. Otherwise the contact is kept with part of its constraints:
//! each reaction declared for a proper subset of them (the sphere's `mu1`: `touch1` without
//! `roll1`, sliding instead of rolling) names a mode, the current one without the other
//! constraints; the first such compiled mode (largest subset first) whose unilateral conditions
//! hold at the state, with determinate reactions, is taken. Physically: an ideal rolling contact
//! whose normal force vanishes starts to slide (Coulomb's bound `μN` on the friction reaches 0
//! first). If no mode qualifies the release is not admissible and the run fails with
//! [`SimError::InadmissibleRelease`]: no continuation is consistent, and none is guessed.

use super::contact_forces::ContactForces;
use super::settings::ContactSettings;
use crate::model::{Model, ModelAllocator, ModelInfo};
use crate::motion::{split_state, ModeRhs, SimError, StateReport};
use nalgebra::{DefaultAllocator, OVector, U1};
use std::cmp::Ordering;

/// A gap acceleration below `−GAP_ACCEL_TOL · (1 + |u̇|∞)` closes the gap (the central
/// difference's error is about 1e-9 of that scale; a real closing acceleration is O(1)).
pub const GAP_ACCEL_TOL: f64 = 1e-6;

/// The mode a release continues in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ReleaseChoice {
    pub mode: usize,
    /// The gap's acceleration in the mode without the contact (`NaN`: the contact has no gap).
    pub gap_accel: f64,
}

/// The mode in which the release of `contact` from `from` at `(t, x)` continues: `target` (the
/// mode without the contact) if the contact's gap does not close there, else a mode keeping part
/// of the contact, see the module documentation.
#[allow(clippy::too_many_arguments)]
pub(crate) fn choose<M: Model>(
    model: &M,
    settings: &ContactSettings,
    from: usize,
    contact: usize,
    target: usize,
    t: f64,
    x: &OVector<f64, M::X>,
) -> Result<ReleaseChoice, SimError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    if !info.contacts[contact].has_gap {
        return Ok(ReleaseChoice { mode: target, gap_accel: f64::NAN });
    }
    let (gap_accel, scale) = gap_acceleration(model, settings, target, contact, t, x)?;
    if gap_accel.partial_cmp(&(-GAP_ACCEL_TOL * scale)) != Some(Ordering::Less) {
        return Ok(ReleaseChoice { mode: target, gap_accel });
    }
    for mode in partial_releases(info, from, contact) {
        if conditions_hold(model, settings, mode, t, x)? {
            return Ok(ReleaseChoice { mode, gap_accel });
        }
    }
    Err(SimError::InadmissibleRelease {
        contact: info.contacts[contact].name,
        target: info.modes[target].name,
        gap_accel,
        at: StateReport::from_state(model, from, t, x),
    })
}

/// The compiled modes that keep a proper, nonempty subset of `contact`'s constraints for which a
/// reaction is declared (and the rest of `from`), largest subset first.
fn partial_releases(info: &ModelInfo, from: usize, contact: usize) -> Vec<usize> {
    let all = info.contacts[contact].constraints;
    let mut subsets: Vec<&[usize]> = info
        .reactions
        .iter()
        .filter(|r| {
            r.contact == contact && !r.constraints.is_empty() && r.constraints.len() < all.len()
        })
        .map(|r| r.constraints)
        .collect();
    subsets.sort_by_key(|s| std::cmp::Reverse(s.len()));
    subsets.dedup();
    let from_set = info.modes[from].constraints;
    subsets
        .into_iter()
        .filter_map(|keep| {
            let wanted: Vec<usize> =
                from_set.iter().copied().filter(|c| !all.contains(c) || keep.contains(c)).collect();
            info.modes.iter().position(|m| same_set(m.constraints, &wanted))
        })
        .filter(|&m| m != from)
        .collect()
}

fn same_set(a: &[usize], b: &[usize]) -> bool {
    a.len() == b.len() && a.iter().all(|c| b.contains(c))
}

/// `g̈` of `contact`'s gap at `(t, x)` moving in `mode`, and the scale `1 + |u̇|∞` of the
/// accelerations there: `(g(t+h) − 2 g(t) + g(t−h)) / h²` on one RK4 step each way.
fn gap_acceleration<M: Model>(
    model: &M,
    settings: &ContactSettings,
    mode: usize,
    contact: usize,
    t: f64,
    x: &OVector<f64, M::X>,
) -> Result<(f64, f64), SimError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let d = model.dims();
    let mut rhs = rhs_at(model, settings, mode, t, x)?;
    let scale = 1.0 + rhs.udot().iter().fold(0.0f64, |a, v| a.max(v.abs()));
    // A step short against the motion's own time scale (the run's span), so that the O(h²) error
    // of the difference is far below the tolerance.
    let h = (1e-4 * settings.span).clamp(1e-7, 1e-3);
    let mut gaps = vec![0.0; model.info().contacts.len()];
    let mut q = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
    let mut u = OVector::<f64, M::U>::zeros_generic(d.u, U1);
    let mut gap_at = |x: &OVector<f64, M::X>, t: f64| {
        split_state(x, &mut q, &mut u);
        model.gaps(t, &q, &mut gaps);
        gaps[contact]
    };
    let g0 = gap_at(x, t);
    let forward = rk4_step(&mut rhs, t, x, h)?;
    let backward = rk4_step(&mut rhs, t, x, -h)?;
    let g_plus = gap_at(&forward, t + h);
    let g_minus = gap_at(&backward, t - h);
    Ok(((g_plus - 2.0 * g0 + g_minus) / (h * h), scale))
}

/// The right-hand side of `mode`, evaluated at `(t, x)` (its `u̇` and reaction are that state's).
fn rhs_at<'m, M: Model>(
    model: &'m M,
    settings: &ContactSettings,
    mode: usize,
    t: f64,
    x: &OVector<f64, M::X>,
) -> Result<ModeRhs<'m, M>, SimError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let mut rhs = ModeRhs::new(model, mode, settings.reaction);
    let mut xdot = OVector::<f64, M::X>::zeros_generic(model.dims().x, U1);
    rhs.eval(t, x, &mut xdot)?;
    Ok(rhs)
}

/// One classical RK4 step of `rhs` from `(t, x)` by `h` (either sign).
fn rk4_step<M: Model>(
    rhs: &mut ModeRhs<'_, M>,
    t: f64,
    x: &OVector<f64, M::X>,
    h: f64,
) -> Result<OVector<f64, M::X>, SimError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let mut k1 = x.clone();
    rhs.eval(t, x, &mut k1)?;
    let mut k2 = x.clone();
    rhs.eval(t + h / 2.0, &(x + &k1 * (h / 2.0)), &mut k2)?;
    let mut k3 = x.clone();
    rhs.eval(t + h / 2.0, &(x + &k2 * (h / 2.0)), &mut k3)?;
    let mut k4 = x.clone();
    rhs.eval(t + h, &(x + &k3 * h), &mut k4)?;
    Ok(x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0))
}

/// Whether `mode`'s unilateral conditions hold at `(t, x)` (beyond round-off, as at a segment
/// start), each of them checkable ([`ForceSolver::checkable`]); a mode without conditions
/// qualifies.
///
/// [`ForceSolver::checkable`]: crate::contact::ForceSolver::checkable
fn conditions_hold<M: Model>(
    model: &M,
    settings: &ContactSettings,
    mode: usize,
    t: f64,
    x: &OVector<f64, M::X>,
) -> Result<bool, SimError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let d = model.dims();
    let rhs = rhs_at(model, settings, mode, t, x)?;
    if model.info().modes[mode].conditions.is_empty() {
        return Ok(true);
    }
    let mut q = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
    let mut u = OVector::<f64, M::U>::zeros_generic(d.u, U1);
    split_state(x, &mut q, &mut u);
    let mut contact = ContactForces::new(model, settings.reaction, settings.forces);
    let Ok(st) = contact.solve(model, mode, t, &q, &u, rhs.reaction(), rhs.lambda(), false) else {
        return Ok(false);
    };
    let forces = &contact.forces;
    let scale = 1.0 + forces.x().iter().fold(0.0f64, |a, v| a.max(v.abs()));
    Ok(st.unchecked == 0
        && forces.conditions().iter().all(|&g| g >= -settings.condition_tol * scale))
}

/// The target mode of releasing the contact of condition `cond` of `mode`, as
/// `(reaction, contact, target)`.
pub(crate) fn release_of(
    info: &ModelInfo,
    mode: usize,
    cond: usize,
) -> Result<(usize, usize, usize), SimError> {
    let mi = &info.modes[mode];
    let reaction = mi.conditions[cond];
    let contact = info.reactions[reaction].contact;
    let target =
        mi.releases.iter().find(|(c, _)| *c == contact).map(|&(_, m)| m).ok_or_else(|| {
            SimError::InvalidInput(format!(
                "mode '{}' has no release for contact '{}'",
                mi.name,
                info.contacts.get(contact).map_or("?", |c| c.name)
            ))
        })?;
    Ok((reaction, contact, target))
}
