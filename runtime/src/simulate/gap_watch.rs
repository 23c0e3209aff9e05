//! Which gaps of the contacts not active in a mode may close ([`GapWatch`]): their margin
//! against the run's own noise, when they are armed, and the grazes that are no closure.

use crate::contact::contact_active;
use crate::model::ModelInfo;

/// The noise of a run that a gap must rise above before its return to 0 counts as a closure:
/// a multiple of the largest constraint drift seen (and of `atol`), see [`GapWatch`].
pub(crate) const GAP_NOISE_FACTOR: f64 = 100.0;

/// The gaps of contacts not active in a mode, watched for closure.
///
/// Why not simply a sign change of the gap: at a release where the normal reaction passes through
/// zero, the gap opens only like `(t − t_r)³`, and for a while it is smaller than the run's own
/// constraint drift (its value and rate at the release are the drift of the released constraint,
/// of either sign). A sign change there is noise, not a closure (the seed's S2 at `g = 9.87` had a
/// "re-contact" 9e-5 s after the release). So:
///
/// - **Margin.** At the segment start each watched gap gets a margin `ε = max(gap_tol,
///   100 · max(drift, atol))`, `drift` the largest position residual of the run so far.
/// - **Armed.** A gap is *armed* once it exceeds `ε`; an armed gap's fall through 0 is a closure
///   only if it really approaches, `dg/dt < −100 · max(velocity drift, atol)` at the crossing;
///   otherwise it is a *graze* (it touched 0 within round-off of the noise): counted, and the gap
///   is watched as below again until it opens beyond `ε` once more.
/// - **Not yet armed.** The gap is watched as `g + ε`: a fall below `−ε` (a penetration beyond the
///   noise) is a closure too, so a contact that closes before it ever opened is never missed.
/// - **Penetration.** A watched gap below `−ε` that no closure took (at a segment start, or
///   after a step without a crossing) is a contact passing through where it should act: the run
///   fails ([`SimError::Penetration`](crate::SimError::Penetration)).
pub(crate) struct GapWatch {
    /// Per contact: the gap is watched in this mode (declared, contact not active).
    pub(crate) watched: Vec<bool>,
    /// Per contact: opened beyond its margin since the segment start (or the last graze).
    pub(crate) armed: Vec<bool>,
    /// Per contact: `ε`.
    pub(crate) margin: Vec<f64>,
    /// Approach rate a closure must exceed.
    pub(crate) rate_tol: f64,
    /// Grazes counted over the run.
    pub(crate) grazes: usize,
    /// Raw gap values at a trial state.
    pub(crate) values: Vec<f64>,
}

#[allow(clippy::needless_range_loop)] // index loops over the per-contact buffers and `g` together
impl GapWatch {
    pub(crate) fn new(contacts: usize) -> Self {
        Self {
            watched: vec![false; contacts],
            armed: vec![false; contacts],
            margin: vec![0.0; contacts],
            rate_tol: 0.0,
            grazes: 0,
            values: vec![0.0; contacts],
        }
    }

    /// Segment start in `mode` with raw gaps `g` (shifted in place by the margins of the gaps
    /// not yet open beyond them).
    pub(crate) fn start(
        &mut self,
        info: &ModelInfo,
        mode: usize,
        margin: f64,
        rate_tol: f64,
        g: &mut [f64],
    ) {
        self.rate_tol = rate_tol;
        for c in 0..self.watched.len() {
            self.watched[c] = info.contacts[c].has_gap && !contact_active(info, mode, c);
            self.margin[c] = margin;
            self.armed[c] = self.watched[c] && g[c] > margin;
        }
        self.shift(g);
    }

    /// Adds the margins of the watched gaps that are not armed to the raw gaps `g`.
    pub(crate) fn shift(&self, g: &mut [f64]) {
        for c in 0..g.len() {
            if self.watched[c] && !self.armed[c] {
                g[c] += self.margin[c];
            }
        }
    }

    /// After a step: arms the gaps that opened beyond their margin (`g` shifted: its value loses
    /// the margin as the gap is armed).
    pub(crate) fn arm_opened(&mut self, g: &mut [f64]) {
        for c in 0..g.len() {
            if self.watched[c] && !self.armed[c] && g[c] - self.margin[c] > self.margin[c] {
                self.armed[c] = true;
                g[c] -= self.margin[c];
            }
        }
    }

    /// The first watched contact whose gap is below `−ε` in the shifted values `g`: one that
    /// penetrates without a closure (it started so, or no crossing was found as it went there),
    /// with its raw gap.
    pub(crate) fn penetrating(&self, g: &[f64]) -> Option<(usize, f64)> {
        (0..g.len()).filter(|&c| self.watched[c]).find_map(|c| {
            let raw = if self.armed[c] { g[c] } else { g[c] - self.margin[c] };
            (raw < -self.margin[c]).then_some((c, raw))
        })
    }

    pub(crate) fn graze(&mut self, c: usize) {
        self.armed[c] = false;
        self.grazes += 1;
    }
}
