//! What the contact stages read of a run's settings ([`ContactSettings`]): the release and the
//! impact law sit below the simulation, so they take these few values instead of its options.

use super::forces::ForceOptions;
use crate::reaction::ReactionOptions;

/// The settings of a run that a release ([`choose`](super::release::choose)) and an impact
/// ([`resolve`](super::closure::resolve)) read; `SimOptions::contact_settings` gives them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ContactSettings {
    /// The reaction solve's options.
    pub(crate) reaction: ReactionOptions,
    /// The physical reactions' options.
    pub(crate) forces: ForceOptions,
    /// The run's relative tolerance: redundant rows held through an impact agree only up to
    /// the drift it allows.
    pub(crate) rtol: f64,
    /// A condition below `−condition_tol · (1 + max_j |x_j|)` does not hold (as at a segment
    /// start).
    pub(crate) condition_tol: f64,
    /// The run's capture velocity (a contact's own takes precedence).
    pub(crate) capture_velocity: Option<f64>,
    /// `t_end − t0`: the time scale of the short steps a release takes to tell whether the gap
    /// opens.
    pub(crate) span: f64,
}
