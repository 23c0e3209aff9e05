//! The event functions monitored along a segment, all in one slice:
//! `[conditions (max over modes) | gaps (one per contact) | user events]`, and the direction of
//! crossing each one is watched for in a step.

use crate::events::Direction;
use crate::forces::{ForceError, ForceOptions, ForceSolver};
use crate::model::{Model, ModelAllocator, ModelInfo};
use crate::rhs::ModeRhs;
use crate::state::{split_state, SimError, StateReport};
use nalgebra::{DefaultAllocator, OVector, U1};

/// The event functions of a mode at one state: `[conditions (max over modes) | gaps (one per
/// contact) | user events]`, with the buffers they need.
pub(crate) struct EventFns<M: Model>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    pub(crate) forces: ForceSolver,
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
    pub(crate) fn new(model: &M, options: ForceOptions) -> Self {
        let info = model.info();
        let d = model.dims();
        let nc = info.modes.iter().map(|m| m.conditions.len()).max().unwrap_or(0);
        let gap_off = nc;
        let ev_off = gap_off + info.contacts.len();
        Self {
            forces: ForceSolver::new(model, options),
            q: OVector::zeros_generic(d.q, U1),
            u: OVector::zeros_generic(d.u, U1),
            xdot: OVector::zeros_generic(d.x, U1),
            gap_off,
            ev_off,
            len: ev_off + info.events.len(),
        }
    }

    /// Fills `out` at `(t, x)` in `mode`; returns whether `H` was of full column rank (always
    /// `true` for a mode without conditions). `reaction_current`: `rhs` was last evaluated at
    /// exactly this state (skips the reaction solve).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn eval(
        &mut self,
        model: &M,
        rhs: &mut ModeRhs<'_, M>,
        mode: usize,
        t: f64,
        x: &OVector<f64, M::X>,
        reaction_current: bool,
        out: &mut [f64],
    ) -> Result<bool, SimError> {
        let info = model.info();
        split_state(x, &mut self.q, &mut self.u);
        let nc = info.modes[mode].conditions.len();
        for v in out[..self.gap_off].iter_mut() {
            *v = 0.0;
        }
        let mut determinate = true;
        if nc > 0 {
            if !reaction_current {
                rhs.eval(t, x, &mut self.xdot)?;
            }
            let st = self.forces.solve(model, mode, t, &self.q, &self.u, rhs.reaction()).map_err(|e| {
                SimError::NonFinite {
                    what: match e {
                        ForceError::NonFinite { quantity: "conditions" } => "reaction conditions",
                        ForceError::NonFinite { .. } => "reaction basis H",
                    },
                    at: StateReport::new(model, mode, t, &self.q, &self.u),
                }
            })?;
            determinate = st.determinate;
            out[..nc].copy_from_slice(self.forces.conditions());
        }
        model.gaps(t, &self.q, &mut out[self.gap_off..self.ev_off]);
        model.events(t, &self.q, &self.u, &mut out[self.ev_off..self.len]);
        Ok(determinate)
    }
}

/// Directions of the event functions for a step in `mode`.
pub(crate) fn set_directions(
    info: &ModelInfo,
    mode: usize,
    conditions_checked: bool,
    watched_gaps: &[bool],
    gap_off: usize,
    ev_off: usize,
    dirs: &mut [Direction],
) {
    for d in dirs.iter_mut() {
        *d = Direction::Ignore;
    }
    if conditions_checked {
        for d in dirs[..info.modes[mode].conditions.len()].iter_mut() {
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
