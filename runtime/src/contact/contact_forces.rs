//! The physical reactions of a mode at a state as a run uses and certifies them: which part of
//! `A'λ` the declared reactions must produce, how well each contact's reactions produce its
//! part, and which unilateral conditions can be checked.
//!
//! - **Covered constraints.** A contact's declared reactions stand for the forces of the
//!   contact's constraints. A mode may also have constraints of no contact with a declared
//!   reaction (a bilateral joint nobody asked the force of); their force is not the declared
//!   reactions' to produce. So `x` solves `H x = y` with `y = Σ A_i' λ_i` over the rows `i` of the
//!   *covered* constraints (those of a contact with a reaction active in the mode), which is the
//!   whole `A'λ` when every constraint is covered (the common case: then no extra solve is made).
//! - **Fit per contact** ([`ContactForces::residual`]). Contact `c`'s reactions must produce
//!   `y_c = Σ A_i' λ_i` over the rows of its own constraints: `|H_c x_c − y_c| / |y_c|`, minimized
//!   over `x_c`, is 0 up to round-off when the declaration is right (`at` the velocity of the point
//!   the force acts at, a `direction` that can balance the constraint force), and of order 1 when
//!   it is not. It does not depend on how `λ` is split between redundant rows: each `y_c` lies in
//!   the span of `A_c'`, and a right declaration spans it. The build checks the same at the
//!   initial state of every mode (`mechgen check`); the run checks it at every accepted state, so
//!   that other parameters, other initial states and other configurations are covered too.
//! - **Checkable conditions** ([`ForceSolver::checkable`]): with `rank H < columns` the reactions
//!   are indeterminate; a condition is still checked when it does not change along `null(H)`.
//!
//! What cannot be detected: a wrong `at` whose velocity has the same `∂/∂u` as the right point's
//! (the same `H`; for example a point on the line of action of a force along a fixed direction)
//! gives the same generalized force, so no check at the level of `H x = A'λ` can tell them apart;
//! and a direction that is wrong only where the contact carries no force.

#![allow(clippy::needless_range_loop)] // index loops over rows and columns of several buffers

use super::forces::{ForceError, ForceOptions, ForceSolver, ForceStats};
use crate::model::{Model, ModelAllocator, ModelInfo};
use crate::motion::{SimError, StateReport};
use crate::reaction::{ReactionOptions, ReactionSolver};
use nalgebra::{DefaultAllocator, OMatrix, OVector, U1};

/// Where a mode's contacts sit in `A` (rows) and `H` (columns).
#[derive(Clone, Debug, Default)]
struct ModeLayout {
    /// Every constraint of the mode belongs to a contact with a reaction active in the mode.
    all_covered: bool,
    /// The rows of `A` of covered constraints.
    covered_rows: Vec<usize>,
    /// Per contact with a reaction active in the mode: the contact, its columns of `H`, its rows
    /// of `A`.
    contacts: Vec<(usize, Vec<usize>, Vec<usize>)>,
}

impl ModeLayout {
    fn new(info: &ModelInfo, mode: usize) -> Self {
        let mi = &info.modes[mode];
        let mut contacts: Vec<(usize, Vec<usize>, Vec<usize>)> = Vec::new();
        let mut col = 0;
        for &r in mi.reactions {
            let ri = &info.reactions[r];
            let cols = col..col + ri.columns;
            col += ri.columns;
            match contacts.iter_mut().find(|c| c.0 == ri.contact) {
                Some(c) => c.1.extend(cols),
                None => contacts.push((ri.contact, cols.collect(), Vec::new())),
            }
        }
        let mut covered_rows = Vec::new();
        let mut row = 0;
        let mut all_covered = true;
        for &c in mi.constraints {
            let rows = row..row + info.constraints[c].rows;
            row += info.constraints[c].rows;
            let owner = contacts
                .iter_mut()
                .find(|ct| info.contacts.get(ct.0).is_some_and(|ci| ci.constraints.contains(&c)));
            match owner {
                Some(ct) => {
                    ct.2.extend(rows.clone());
                    covered_rows.extend(rows);
                }
                None => all_covered = false,
            }
        }
        Self { all_covered, covered_rows, contacts }
    }

    /// `λ` is needed: for the covered part of `A'λ`, or (`fit`) to split it between contacts.
    fn needs_lambda(&self, fit: bool) -> bool {
        !self.all_covered || (fit && self.contacts.len() > 1)
    }
}

/// The physical reactions of any mode of a model at a state, with the buffers they need.
/// Construct once; [`solve`](Self::solve) does not allocate.
pub struct ContactForces<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    layouts: Vec<ModeLayout>,
    /// `H x = y` for all the mode's reactions, and `H_c x_c = y_c` per contact.
    pub forces: ForceSolver,
    fit: ForceSolver,
    /// `λ`, `A` of the state, when the mode needs them (not every mode does).
    solver: ReactionSolver<M::U, M::C>,
    mass: OMatrix<f64, M::U, M::U>,
    force: OVector<f64, M::U>,
    a: OMatrix<f64, M::C, M::U>,
    b: OVector<f64, M::C>,
    /// `λ` of the state: given, or solved for.
    lambda: OVector<f64, M::C>,
    /// The covered part of `A'λ`, and one contact's part.
    y: OVector<f64, M::U>,
    y_contact: Vec<f64>,
    /// Per contact of the model: the fit of its reactions at the last fitted state; `NaN` where
    /// the contact has no reaction active in the mode.
    residuals: Vec<f64>,
}

impl<M: Model> ContactForces<M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    /// Buffers for every mode of `model`. The consistency of `G λ = c` is not checked here (the
    /// run checks it on the right-hand side's own solve, against the drift tolerance): `λ` is
    /// only split between the contacts.
    pub fn new(model: &M, reaction: ReactionOptions, forces: ForceOptions) -> Self {
        let info = model.info();
        let d = model.dims();
        let reaction = ReactionOptions { consistency_tol_rel: f64::INFINITY, ..reaction };
        Self {
            layouts: (0..info.modes.len()).map(|m| ModeLayout::new(info, m)).collect(),
            forces: ForceSolver::new(model, forces),
            fit: ForceSolver::new(model, forces),
            solver: ReactionSolver::for_model(model, reaction),
            mass: OMatrix::zeros_generic(d.u, d.u),
            force: OVector::zeros_generic(d.u, U1),
            a: OMatrix::zeros_generic(d.c, d.u),
            b: OVector::zeros_generic(d.c, U1),
            lambda: OVector::zeros_generic(d.c, U1),
            y: OVector::zeros_generic(d.u, U1),
            y_contact: vec![0.0; nalgebra::Dim::value(&d.u)],
            residuals: vec![f64::NAN; info.contacts.len()],
        }
    }

    /// The reactions `x` of `mode` at `(t, q, u)` from `H x = y` (`y` the covered part of
    /// `reaction`, the `A'λ` of the same state), then its conditions and which can be checked;
    /// with `fit`, also the fit of each contact's reactions ([`residual`](Self::residual)).
    /// `lambda`: the `λ` of the solve that gave `reaction`, where the caller has it (the run's
    /// right-hand side at an accepted state), so that it is not solved for again; `None`: solved
    /// here when the split between the contacts needs it.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        model: &M,
        mode: usize,
        t: f64,
        q: &OVector<f64, M::Q>,
        u: &OVector<f64, M::U>,
        reaction: &OVector<f64, M::U>,
        lambda: Option<&[f64]>,
        fit: bool,
    ) -> Result<ForceStats, SimError> {
        let at = || StateReport::new(model, mode, t, q, u);
        let layout = &self.layouts[mode];
        if layout.needs_lambda(fit) {
            let m = model.constraint_accel(mode, t, q, u, &mut self.a, &mut self.b);
            match lambda.filter(|l| l.len() == m) {
                // The right-hand side's own solve at this state: `A` is needed, not `λ` again.
                Some(l) => self.lambda.as_mut_slice()[..m].copy_from_slice(l),
                None => {
                    model.mass(t, q, &mut self.mass);
                    model.force(t, q, u, &mut self.force);
                    let blocks = model.info().modes[mode].blocks;
                    self.solver
                        .solve_in_blocks(blocks, m, &self.mass, &self.force, &self.a, &self.b)
                        .map_err(|error| SimError::Reaction { error, at: at() })?;
                    self.lambda.copy_from(self.solver.lambda());
                }
            }
        }
        if layout.all_covered {
            self.y.copy_from(reaction);
        } else {
            let n = self.y.nrows();
            self.y.fill(0.0);
            let lambda = &self.lambda;
            for &i in &layout.covered_rows {
                for j in 0..n {
                    self.y[j] += self.a[(i, j)] * lambda[i];
                }
            }
        }
        let stats =
            self.forces.solve(model, mode, t, q, u, &self.y).map_err(|e| non_finite(e, at()))?;
        if fit {
            self.fit_contacts(mode, stats).map_err(|e| non_finite(e, at()))?;
        }
        Ok(stats)
    }

    /// `residuals` for the contacts of `mode`, after `forces` solved at the state.
    fn fit_contacts(&mut self, mode: usize, joint: ForceStats) -> Result<(), ForceError> {
        for r in self.residuals.iter_mut() {
            *r = f64::NAN;
        }
        let layout = &self.layouts[mode];
        if layout.contacts.len() == 1 && layout.all_covered {
            // One contact produces all of `A'λ`: its fit is the joint one.
            self.residuals[layout.contacts[0].0] = joint.residual_rel;
            return Ok(());
        }
        let n = self.y.nrows();
        let lambda = &self.lambda;
        for (contact, cols, rows) in &layout.contacts {
            for j in 0..n {
                self.y_contact[j] = rows.iter().map(|&i| self.a[(i, j)] * lambda[i]).sum();
            }
            let h = self.forces.basis();
            for (k, &c) in cols.iter().enumerate() {
                for i in 0..n {
                    self.fit.basis_mut()[(i, k)] = h[(i, c)];
                }
            }
            self.residuals[*contact] =
                self.fit.decompose(cols.len(), &self.y_contact)?.residual_rel;
        }
        Ok(())
    }

    /// The fit `|H_c x_c − y_c| / |y_c|` of contact `c`'s reactions at the last state solved with
    /// `fit` (0 when the contact carries no force); `NaN` when the contact had no reaction active.
    pub fn residual(&self, contact: usize) -> f64 {
        self.residuals[contact]
    }

    /// The largest fit over the contacts at that state, and its contact; `None` when no contact
    /// had a reaction active.
    pub fn worst_residual(&self) -> Option<(usize, f64)> {
        let fitted = self.residuals.iter().copied().enumerate().filter(|(_, r)| !r.is_nan());
        fitted.max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

fn non_finite(e: ForceError, at: StateReport) -> SimError {
    SimError::NonFinite {
        what: match e {
            ForceError::NonFinite { quantity: "conditions" } => "reaction conditions",
            ForceError::NonFinite { .. } => "reaction basis H",
        },
        at,
    }
}

/// What a run records of the declared reactions at its checked states (segment starts and
/// accepted states): the largest fits, whether they were indeterminate, which conditions could
/// not be checked.
#[derive(Clone, Debug)]
pub(crate) struct ReactionRecord {
    /// A contact's fit above this fails the run ([`ForceOptions::fit_tol_rel`]).
    pub(crate) tol_rel: f64,
    /// Largest `|H x − y| / |y|` (all the mode's reactions together).
    pub(crate) max_residual: f64,
    /// Per contact: the largest fit; `NaN` while the contact never had a reaction active.
    pub(crate) contacts: Vec<f64>,
    /// `rank H < columns` at some checked state.
    pub(crate) indeterminate: bool,
    /// Per reaction of the model: its condition could not be checked at some checked state.
    pub(crate) unchecked: Vec<bool>,
}

impl ReactionRecord {
    pub(crate) fn new(info: &ModelInfo, tol_rel: f64) -> Self {
        Self {
            tol_rel,
            max_residual: 0.0,
            contacts: vec![f64::NAN; info.contacts.len()],
            indeterminate: false,
            unchecked: vec![false; info.reactions.len()],
        }
    }

    /// Records the state `forces` was last solved at (with `fit`) in `mode`; returns the contact
    /// whose fit exceeds the tolerance, with the fit, if one does.
    pub(crate) fn record<M: Model>(
        &mut self,
        info: &ModelInfo,
        mode: usize,
        forces: &ContactForces<M>,
    ) -> Option<(usize, f64)>
    where
        DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
    {
        let mi = &info.modes[mode];
        if mi.reaction_columns == 0 {
            return None;
        }
        let st = forces.forces.stats();
        self.max_residual = self.max_residual.max(st.residual_rel);
        if !st.determinate {
            self.indeterminate = true;
        }
        for (&r, &c) in mi.conditions.iter().zip(forces.forces.checkable()) {
            if !c {
                self.unchecked[r] = true;
            }
        }
        for (c, max) in self.contacts.iter_mut().enumerate() {
            let r = forces.residual(c);
            if !r.is_nan() {
                *max = if max.is_nan() { r } else { max.max(r) };
            }
        }
        forces.worst_residual().filter(|&(_, r)| r > self.tol_rel)
    }
}
