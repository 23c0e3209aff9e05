//! The event functions monitored along a segment, all in one slice:
//! `[conditions (max over modes) | gaps (one per contact) | user events]`, and the direction of
//! crossing each one is watched for in a step.

use crate::contact::{ContactForces, ForceOptions};
use crate::events::Direction;
use crate::model::{Model, ModelAllocator, ModelInfo};
use crate::motion::{split_state, ModeRhs, SimError};
use crate::reaction::ReactionOptions;
use nalgebra::{DefaultAllocator, OVector, U1};

/// The event functions of a mode at one state: `[conditions (max over modes) | gaps (one per
/// contact) | user events]`, with the buffers they need.
pub(crate) struct EventFns<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub(crate) contact: ContactForces<M>,
    q: OVector<f64, M::Q>,
    u: OVector<f64, M::U>,
    xdot: OVector<f64, M::X>,
    pub(crate) gap_off: usize,
    pub(crate) ev_off: usize,
    pub(crate) len: usize,
}

impl<M: Model> EventFns<M>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub(crate) fn new(model: &M, reaction: ReactionOptions, forces: ForceOptions) -> Self {
        let info = model.info();
        let d = model.dims();
        let nc = info.modes.iter().map(|m| m.conditions.len()).max().unwrap_or(0);
        let gap_off = nc;
        let ev_off = gap_off + info.contacts.len();
        Self {
            contact: ContactForces::new(model, reaction, forces),
            q: OVector::zeros_generic(d.q, U1),
            u: OVector::zeros_generic(d.u, U1),
            xdot: OVector::zeros_generic(d.x, U1),
            gap_off,
            ev_off,
            len: ev_off + info.events.len(),
        }
    }

    /// Fills `out` at `(t, x)` in `mode`. `accepted`: an accepted state (or a segment start),
    /// where `rhs` was last evaluated at exactly this state (no new reaction solve) and the
    /// physical reactions are solved and fitted per contact whenever the mode declares any (the
    /// run checks them, [`ContactForces`]); at the root finder's trial states they are solved
    /// only for the conditions.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn eval(
        &mut self,
        model: &M,
        rhs: &mut ModeRhs<'_, M>,
        mode: usize,
        t: f64,
        x: &OVector<f64, M::X>,
        accepted: bool,
        out: &mut [f64],
    ) -> Result<(), SimError> {
        let info = model.info();
        split_state(x, &mut self.q, &mut self.u);
        let mi = &info.modes[mode];
        let nc = mi.conditions.len();
        for v in out[..self.gap_off].iter_mut() {
            *v = 0.0;
        }
        if nc > 0 || (accepted && mi.reaction_columns > 0) {
            if !accepted {
                rhs.eval(t, x, &mut self.xdot)?;
            }
            self.contact.solve(
                model,
                mode,
                t,
                &self.q,
                &self.u,
                rhs.reaction(),
                rhs.lambda(),
                accepted,
            )?;
            out[..nc].copy_from_slice(self.contact.forces.conditions());
        }
        model.gaps(t, &self.q, &mut out[self.gap_off..self.ev_off]);
        model.events(t, &self.q, &self.u, &mut out[self.ev_off..self.len]);
        Ok(())
    }
}

/// Directions of the event functions for a step in `mode`.
pub(crate) fn set_directions(
    info: &ModelInfo,
    mode: usize,
    checked: &[bool],
    watched_gaps: &[bool],
    gap_off: usize,
    ev_off: usize,
    dirs: &mut [Direction],
) {
    for d in dirs.iter_mut() {
        *d = Direction::Ignore;
    }
    for (d, &c) in dirs[..info.modes[mode].conditions.len()].iter_mut().zip(checked) {
        if c {
            *d = Direction::Falling;
        }
    }
    for (c, &a) in watched_gaps.iter().enumerate() {
        if a {
            dirs[gap_off + c] = Direction::Falling;
        }
    }
    for d in dirs[ev_off..ev_off + info.events.len()].iter_mut() {
        *d = Direction::Either;
    }
}
