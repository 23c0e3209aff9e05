//! What a run reports, independent of the model: [`RunReport`], the runtime's figures of the run
//! with the model's names, the settings asked for, the states with their names and outputs, and
//! the CSV written; and when its answer cannot be trusted ([`RunReport::failure`]).

use mechgen_driver::text::h;
use mechgen_runtime::RunFigures;

/// A named value (coordinate, velocity, parameter or output).
pub type Named = Vec<(&'static str, f64)>;

/// One state with its outputs.
#[derive(Clone, Debug)]
pub struct StateValues {
    pub t: f64,
    pub q: Named,
    pub u: Named,
    pub outputs: Named,
}

/// Everything a run reports, independent of the model type: the runtime's figures of the run
/// ([`RunFigures`]), and what the command adds to them: the model's names, the settings asked for,
/// the states with their names and outputs, the CSV written.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub model: &'static str,
    pub doc: &'static str,
    /// The starting mode was selected by `auto`.
    pub mode_auto: bool,
    /// The names of the quasi-velocities (of an impact's `u` before and after).
    pub velocities: &'static [&'static str],
    /// Constraints of the mode, and its rows of `A u̇ = b`.
    pub mode_constraints: Vec<&'static str>,
    pub mode_rows: usize,
    pub backend: &'static str,
    pub no_switch: bool,
    pub rtol: f64,
    pub atol: f64,
    pub dt: Option<f64>,
    pub sample: Option<f64>,
    pub t0: f64,
    pub t_end: f64,
    pub params: Named,
    pub initial: StateValues,
    pub final_state: StateValues,
    /// The CSV written, and its data rows.
    pub csv: Option<(String, usize)>,
    /// The run's events, with the names of their modes and coordinates.
    pub events: Vec<EventReport>,
    /// The model declares reactions (the reaction fit means something), and conditions.
    pub has_reactions: bool,
    pub has_conditions: bool,
    /// The fit above which a contact's declared reactions fail the run.
    pub reaction_fit_tol: f64,
    /// Where and why the run ended before `t_end` (`None`: it reached `t_end`), as said to the
    /// user.
    pub stopped_early: Option<StopReport>,
    /// The runtime's figures of the run: steps, evaluations, drift, ranks, consistency,
    /// reactions, invariants, initial values.
    pub run: RunFigures,
}

/// The end of a run before `t_end`.
#[derive(Clone, Debug)]
pub struct StopReport {
    pub t: f64,
    pub reason: String,
    /// Asked for (`--no-switch`, a user event with `stop = true`): not a failure.
    pub requested: bool,
    /// The run failed there: the class of the failure (`drift`, `step_size_underflow`, …,
    /// `SimError::class`), and `reason` is its message.
    pub failure: Option<&'static str>,
}

impl RunReport {
    /// Why the run's answer cannot be trusted, if it cannot: a stop before `t_end` that was not
    /// asked for, a declared invariant that failed. The command prints the report, then exits 1
    /// with this message.
    pub fn failure(&self) -> Option<String> {
        if let Some(stop) = self.stopped_early.as_ref().filter(|s| s.failure.is_some()) {
            return Some(stop.reason.clone());
        }
        let mut why = Vec::new();
        if let Some(stop) = self.stopped_early.as_ref().filter(|s| !s.requested) {
            why.push(format!(
                "the run stopped at t = {} before t_end = {}: {}",
                h(stop.t),
                h(self.t_end),
                stop.reason
            ));
        }
        why.extend(self.run.invariants.iter().filter(|i| !i.ok).map(|i| format!("invariant {i}")));
        (!why.is_empty()).then(|| why.join("; "))
    }

    /// `completed` (at `t_end`, or stopped where asked), `stopped` (before `t_end`, not asked
    /// for), `failed` (the run failed), or `invariant_failed`.
    pub fn status(&self) -> &'static str {
        match &self.stopped_early {
            Some(s) if s.failure.is_some() => "failed",
            Some(s) if !s.requested => "stopped",
            _ if self.run.invariants.iter().any(|i| !i.ok) => "invariant_failed",
            _ => "completed",
        }
    }
}

/// One event of the run (`events` of docs/cli.md).
#[derive(Clone, Debug)]
pub struct EventReport {
    pub t: f64,
    pub kind: &'static str,
    /// The contact (release, re-contact) or the user event.
    pub name: &'static str,
    /// For a release: the reaction whose condition failed.
    pub reaction: Option<&'static str>,
    pub from_mode: &'static str,
    pub to_mode: &'static str,
    pub q: Named,
    /// For a rank change: the rank of `A` before and after.
    pub ranks: Option<(usize, usize)>,
    /// For an impact or a capture: what it did (velocities in the order of
    /// `ModelInfo::velocities`).
    pub impact: Option<Box<mechgen_runtime::contact::Impact>>,
    /// The impact mode's name (the constraints the impulse imposed).
    pub impact_mode: Option<&'static str>,
}
