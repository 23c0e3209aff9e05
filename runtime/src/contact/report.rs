//! The physical reactions, conditions and gaps at one state as a report ([`ForcesReport`],
//! [`evaluate_forces`]): what a front end prints or writes, not what a run checks along the way
//! (that is [`ContactForces`](super::ContactForces) at every accepted state).

use super::contact_forces::ContactForces;
use super::forces::{contact_active, ForceOptions};
use crate::model::{Model, ModelAllocator};
use crate::motion::{SimError, StateReport};
use crate::reaction::{ReactionOptions, ReactionSolver};
use nalgebra::{DMatrix, DVector, DefaultAllocator, Dim, OMatrix, OVector, U1};

/// One declared reaction with its solved components.
#[derive(Clone, Debug, PartialEq)]
pub struct ReactionValue {
    pub name: &'static str,
    /// The contact it belongs to.
    pub contact: &'static str,
    /// 3 components for a free reaction, the multiplier `μ` for one along a direction.
    pub values: Vec<f64>,
}

/// One unilateral condition at the state.
#[derive(Clone, Debug, PartialEq)]
pub struct ConditionValue {
    /// The reaction whose `holds` it is.
    pub reaction: &'static str,
    pub contact: &'static str,
    /// `≥ 0` while it holds.
    pub value: f64,
    /// Whether it can be checked: it does not change along `null(H)`
    /// ([`ForceSolver::checkable`](super::ForceSolver::checkable)).
    pub checkable: bool,
}

/// The gap of one contact that declares a gap function.
#[derive(Clone, Debug, PartialEq)]
pub struct GapValue {
    pub contact: &'static str,
    /// `> 0` apart.
    pub value: f64,
    /// Whether the contact's constraints are active in the mode.
    pub active: bool,
}

/// Physical reactions at one state (allocates; for outputs and reports).
#[derive(Clone, Debug, PartialEq)]
pub struct ForcesReport {
    pub mode: &'static str,
    /// The mode's active reactions, in [`ModeInfo::reactions`](crate::ModeInfo) order.
    pub reactions: Vec<ReactionValue>,
    /// All components `x` in column order (the minimum-norm solution).
    pub x: Vec<f64>,
    /// `H` (`n × columns`).
    pub basis: DMatrix<f64>,
    /// `A'λ`.
    pub generalized: DVector<f64>,
    /// The rank of `A` (of `G`) in the reaction solve.
    pub constraint_rank: usize,
    pub rank: usize,
    pub columns: usize,
    pub determinate: bool,
    /// Orthonormal basis of `null(H)`: `x + Σ c_i n_i` solves `H x = A'λ` too.
    pub null_space: Vec<Vec<f64>>,
    /// `|H x − y|` and relative to `|y|`, `y` the part of `A'λ` the declared reactions stand for
    /// (all of it when every constraint of the mode belongs to a contact with a declared reaction;
    /// see [`contact_forces`](crate::contact::ContactForces)).
    pub residual: f64,
    pub residual_rel: f64,
    /// Per contact with a reaction active: the fit of its reactions to its own constraint force
    /// ([`ContactForces::residual`](crate::contact::ContactForces::residual)).
    pub contact_residuals: Vec<(&'static str, f64)>,
    pub conditions: Vec<ConditionValue>,
    pub gaps: Vec<GapValue>,
}

/// The physical reactions, conditions and gaps at `(t, q, u)` in `mode`, with default options.
pub fn evaluate_forces<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
) -> Result<ForcesReport, SimError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    evaluate_forces_with(
        model,
        mode,
        t,
        q,
        u,
        &ReactionOptions::default(),
        &ForceOptions::default(),
    )
}

/// [`evaluate_forces`] with explicit options.
pub fn evaluate_forces_with<M: Model>(
    model: &M,
    mode: usize,
    t: f64,
    q: &OVector<f64, M::Q>,
    u: &OVector<f64, M::U>,
    reaction: &ReactionOptions,
    forces: &ForceOptions,
) -> Result<ForcesReport, SimError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let mi = info.modes.get(mode).ok_or_else(|| {
        SimError::InvalidInput(format!(
            "mode index {mode} out of range ({} modes)",
            info.modes.len()
        ))
    })?;
    let d = model.dims();
    let at = || StateReport::new(model, mode, t, q, u);
    let mut mass = OMatrix::<f64, M::U, M::U>::zeros_generic(d.u, d.u);
    let mut force = OVector::<f64, M::U>::zeros_generic(d.u, U1);
    let mut a = OMatrix::<f64, M::C, M::U>::zeros_generic(d.c, d.u);
    let mut b = OVector::<f64, M::C>::zeros_generic(d.c, U1);
    model.mass(t, q, &mut mass);
    model.force(t, q, u, &mut force);
    let m = model.constraint_accel(mode, t, q, u, &mut a, &mut b);
    let mut rs = ReactionSolver::for_model(model, *reaction);
    let constraint_rank = rs
        .solve(m, &mass, &force, &a, &b)
        .map_err(|error| SimError::Reaction { error, at: at() })?
        .rank;
    let mut contact = ContactForces::new(model, *reaction, *forces);
    let st = contact.solve(
        model,
        mode,
        t,
        q,
        u,
        rs.reaction(),
        Some(&rs.lambda().as_slice()[..m]),
        true,
    )?;
    let fs = &contact.forces;
    let x = fs.x().to_vec();
    let mut reactions = Vec::new();
    let mut col = 0;
    for &r in mi.reactions {
        let ri = &info.reactions[r];
        let values = x[col.min(x.len())..(col + ri.columns).min(x.len())].to_vec();
        col += ri.columns;
        reactions.push(ReactionValue {
            name: ri.name,
            contact: info.contacts.get(ri.contact).map_or("?", |c| c.name),
            values,
        });
    }
    let conditions = mi
        .conditions
        .iter()
        .zip(fs.conditions().iter().zip(fs.checkable()))
        .map(|(&r, (&value, &checkable))| {
            let ri = &info.reactions[r];
            ConditionValue {
                reaction: ri.name,
                contact: info.contacts.get(ri.contact).map_or("?", |c| c.name),
                value,
                checkable,
            }
        })
        .collect();
    let mut gap_values = vec![f64::NAN; info.contacts.len()];
    model.gaps(t, q, &mut gap_values);
    let gaps = info
        .contacts
        .iter()
        .enumerate()
        .filter(|(_, c)| c.has_gap)
        .map(|(i, c)| GapValue {
            contact: c.name,
            value: gap_values[i],
            active: contact_active(info, mode, i),
        })
        .collect();
    let n = d.u.value();
    Ok(ForcesReport {
        mode: mi.name,
        reactions,
        x,
        basis: fs.basis().columns(0, st.columns).into_owned(),
        generalized: DVector::from_fn(n, |i, _| rs.reaction()[i]),
        constraint_rank,
        rank: st.rank,
        columns: st.columns,
        determinate: st.determinate,
        null_space: fs.null_space(),
        residual: st.residual,
        residual_rel: st.residual_rel,
        contact_residuals: (0..info.contacts.len())
            .filter(|&c| !contact.residual(c).is_nan())
            .map(|c| (info.contacts[c].name, contact.residual(c)))
            .collect(),
        conditions,
        gaps,
    })
}
