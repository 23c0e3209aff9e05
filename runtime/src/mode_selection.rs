//! The starting mode that the initial state selects (`--mode auto`, `default_mode = "auto"`):
//! docs/design/variable-structure.md#the-starting-mode.
//!
//! The declared modes are tried from the most constrained (most rows of `A u̇ = b`; in declaration
//! order among equals) to the least. A mode qualifies at `t0` when
//!
//! 1. its consistent initial values exist
//!    ([`consistent_initial_values`](crate::init::consistent_initial_values)) and they leave the
//!    model file's initial coordinates where they are, to [`AUTO_POSITION_TOL`] relative: the
//!    mode's contacts are closed at the initial state as given, not after moving a guess onto them
//!    (a ball placed above the floor is not resting on it);
//! 2. its unilateral conditions hold there (those that can be checked, beyond
//!    [`SimOptions::condition_tol`](crate::SimOptions) of round-off);
//! 3. no contact it leaves open has a negative gap (penetration beyond
//!    [`SimOptions::gap_tol`](crate::SimOptions)) or, at zero gap, approaches.
//!
//! The first that qualifies is the starting mode: where several would do (a block at rest on two
//! corners qualifies for each corner alone too), the most constrained one is preferred.

use crate::contact::{at_least, contact_active, evaluate_forces};
use crate::init::{consistent_initial_values_with, InitOptions, InitialOverrides};
use crate::model::{Model, ModelAllocator};
use crate::motion::SimError;
use nalgebra::{DefaultAllocator, OVector, U1};

/// Largest move of an initial coordinate, relative to `1 + max |q|`, that consistent
/// initialization may make in a mode `auto` selects.
pub const AUTO_POSITION_TOL: f64 = 1e-6;

/// Why a declared mode was not selected.
#[derive(Clone, Debug, PartialEq)]
pub struct ModeRejection {
    pub mode: &'static str,
    pub reason: String,
}

/// The selected mode, and why the more constrained ones were not.
#[derive(Clone, Debug, PartialEq)]
pub struct ModeSelection {
    pub mode: usize,
    pub rejected: Vec<ModeRejection>,
}

/// Selects the starting mode at `t0` (see the module's rule). An error when no declared mode
/// qualifies, with each one's reason.
pub fn select_mode<M: Model>(
    model: &M,
    t0: f64,
    init: &InitOptions,
    condition_tol: f64,
    gap_tol: f64,
) -> Result<ModeSelection, SimError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    select_mode_with(model, t0, init, InitialOverrides::default(), condition_tol, gap_tol)
}

/// [`select_mode`] from the model's initial values with `overrides` in place of some of them
/// (a case of a sweep).
pub fn select_mode_with<M: Model>(
    model: &M,
    t0: f64,
    init: &InitOptions,
    overrides: InitialOverrides<'_>,
    condition_tol: f64,
    gap_tol: f64,
) -> Result<ModeSelection, SimError>
where
    DefaultAllocator: ModelAllocator<M::Q, M::U, M::C, M::X>,
{
    let info = model.info();
    let d = model.dims();
    let mut order: Vec<usize> =
        (0..info.modes.len()).filter(|&k| !info.modes[k].implicit).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(info.modes[k].rows));
    let mut q_file = OVector::<f64, M::Q>::zeros_generic(d.q, U1);
    model.initial_coordinates(&mut q_file);
    for &(j, v) in overrides.q {
        q_file[j] = v;
    }
    let scale = 1.0 + q_file.amax();
    let nk = info.contacts.len();
    let mut rejected = Vec::new();
    for k in order {
        let reject = |reason: String| ModeRejection { mode: info.modes[k].name, reason };
        let iv = match consistent_initial_values_with(model, k, t0, init, overrides) {
            Ok(iv) => iv,
            Err(e) => {
                rejected.push(reject(format!("no consistent initial state ({e})")));
                continue;
            }
        };
        let moved = (&iv.q - &q_file).amax();
        if !at_least(AUTO_POSITION_TOL * scale, moved) {
            rejected.push(reject(format!(
                "its constraints hold only after moving the initial coordinates by {moved:.3e}"
            )));
            continue;
        }
        let forces = match evaluate_forces(model, k, t0, &iv.q, &iv.u) {
            Ok(f) => f,
            Err(e) => {
                rejected.push(reject(format!("its reactions cannot be evaluated ({e})")));
                continue;
            }
        };
        let xscale = 1.0 + forces.x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if let Some(c) = forces
            .conditions
            .iter()
            .find(|c| c.checkable && !at_least(c.value, -condition_tol * xscale))
        {
            rejected.push(reject(format!(
                "the condition of {} fails there ({:.3e})",
                c.reaction, c.value
            )));
            continue;
        }
        let (mut gaps, mut rates) = (vec![0.0; nk], vec![0.0; nk]);
        model.gaps(t0, &iv.q, &mut gaps);
        model.gap_rates(t0, &iv.q, &iv.u, &mut rates);
        // A rate within round-off of the velocities counts as 0 (a contact at rest, touching).
        let rate_tol = 1e-9 * (1.0 + iv.u.amax());
        let open = (0..nk).filter(|&c| info.contacts[c].has_gap && !contact_active(info, k, c));
        let bad = open.into_iter().find(|&c| {
            !at_least(gaps[c], -gap_tol) || (gaps[c] <= gap_tol && !at_least(rates[c], -rate_tol))
        });
        if let Some(c) = bad {
            rejected.push(reject(format!(
                "contact {} would be open with gap {:.3e} and gap rate {:.3e}",
                info.contacts[c].name, gaps[c], rates[c]
            )));
            continue;
        }
        return Ok(ModeSelection { mode: k, rejected });
    }
    let reasons: Vec<String> =
        rejected.iter().map(|r| format!("{}: {}", r.mode, r.reason)).collect();
    Err(SimError::InvalidInput(format!(
        "no declared mode fits the initial state ({})",
        reasons.join("; ")
    )))
}
