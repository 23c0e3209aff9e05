//! The modes a model can reach by releasing and closing contacts, added to the declared ones.

use super::ir::{ConstraintDef, ContactDef, ModeDef, ReactionDef};
use crate::limits::MAX_MODES;

/// Adds the modes that releases and closures lead to, reusing a declared mode with the same set
/// of constraints: a release removes all constraints of one of the mode's contacts, a closure adds
/// the `closes` constraints of a contact with a gap that has none active in the mode. Then, per
/// mode, its releases, its closures and its active reactions (those whose constraints are exactly
/// the mode's constraints of their contact). An added mode is named after its constraints,
/// `touch2+roll2`, or `free` when there are none.
///
/// Every combination of releases and closures at one instant (an impact that closes one contact
/// and lifts another) is reachable one at a time, so the modes an impact leads to are among them.
///
/// `Err(count)` when they would be more than [`MAX_MODES`] (the closure stops there).
pub(crate) fn close_modes(
    modes: &mut Vec<ModeDef>,
    constraints: &[ConstraintDef],
    contacts: &[ContactDef],
    reactions: &[ReactionDef],
) -> Result<(), usize> {
    // `modes` grows while it is walked, so that the modes added get their own releases and
    // closures too. It ends: a mode is added only for a set of constraints no mode has yet.
    let mut k = 0;
    while k < modes.len() {
        if modes.len() > MAX_MODES {
            return Err(modes.len());
        }
        let mut releases = Vec::new();
        let mut closures = Vec::new();
        for (ci, c) in contacts.iter().enumerate() {
            let active = modes[k].constraints.iter().any(|x| c.constraints.contains(x));
            if active {
                let rest: Vec<usize> = modes[k]
                    .constraints
                    .iter()
                    .copied()
                    .filter(|x| !c.constraints.contains(x))
                    .collect();
                releases.push((ci, mode_with(modes, rest, constraints)));
            } else if c.gap.is_some() {
                let mut more = modes[k].constraints.clone();
                more.extend(c.closes.iter().filter(|x| !modes[k].constraints.contains(x)));
                closures.push((ci, mode_with(modes, more, constraints)));
            }
        }
        modes[k].releases = releases;
        modes[k].closures = closures;
        modes[k].reactions = active_reactions(&modes[k], contacts, reactions);
        k += 1;
    }
    Ok(())
}

fn same_set(a: &[usize], b: &[usize]) -> bool {
    a.len() == b.len() && a.iter().all(|x| b.contains(x))
}

/// The index of the mode whose constraints are `set`: the first such mode, else a new implicit
/// one (its name primed until it is unique).
fn mode_with(modes: &mut Vec<ModeDef>, set: Vec<usize>, constraints: &[ConstraintDef]) -> usize {
    if let Some(t) = modes.iter().position(|m| same_set(&m.constraints, &set)) {
        return t;
    }
    let mut name = if set.is_empty() {
        "free".to_string()
    } else {
        set.iter().map(|&x| constraints[x].name.as_str()).collect::<Vec<_>>().join("+")
    };
    while modes.iter().any(|m| m.name == name) {
        name.push('\'');
    }
    modes.push(ModeDef {
        name,
        constraints: set,
        implicit: true,
        reactions: vec![],
        releases: vec![],
        closures: vec![],
    });
    modes.len() - 1
}

/// The reactions active in `mode`: those whose constraints are exactly the mode's constraints of
/// their contact.
fn active_reactions(
    mode: &ModeDef,
    contacts: &[ContactDef],
    reactions: &[ReactionDef],
) -> Vec<usize> {
    (0..reactions.len())
        .filter(|&r| {
            let c = &contacts[reactions[r].contact];
            let in_mode: Vec<usize> =
                mode.constraints.iter().copied().filter(|x| c.constraints.contains(x)).collect();
            !in_mode.is_empty() && same_set(&in_mode, &reactions[r].constraints)
        })
        .collect()
}
