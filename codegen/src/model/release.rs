//! The modes a model can reach by releasing contacts, added to the declared ones.

use super::lower::{ConstraintDef, ContactDef, ModeDef, ReactionDef};

/// Adds the modes that releases lead to (a mode minus all constraints of one of its contacts),
/// reusing a declared mode with the same set of constraints; then, per mode, its releases and its
/// active reactions (those whose constraints are exactly the mode's constraints of their contact).
/// An added mode is named after its constraints, `touch2+roll2`, or `free` when there are none.
pub(super) fn close_under_release(
    modes: &mut Vec<ModeDef>,
    constraints: &[ConstraintDef],
    contacts: &[ContactDef],
    reactions: &[ReactionDef],
) {
    // `modes` grows while it is walked, so that the modes added by releases get their own
    // releases too. It ends: a mode is added only for a set of constraints no mode has yet.
    let mut k = 0;
    while k < modes.len() {
        let mut releases = Vec::new();
        for (ci, c) in contacts.iter().enumerate() {
            if !modes[k].constraints.iter().any(|x| c.constraints.contains(x)) {
                continue;
            }
            let rest: Vec<usize> = modes[k]
                .constraints
                .iter()
                .copied()
                .filter(|x| !c.constraints.contains(x))
                .collect();
            releases.push((ci, mode_with(modes, rest, constraints)));
        }
        modes[k].releases = releases;
        modes[k].reactions = active_reactions(&modes[k], contacts, reactions);
        k += 1;
    }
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
