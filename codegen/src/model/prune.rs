//! A scene's coordinates that nothing depends on are not integrated: after the scene has selected
//! its modes, outputs and reactions, the coordinates that no kept part of the model reads (directly,
//! or through the rate of a coordinate that is read) are removed, and the others renumbered.
//!
//! Only scenes are pruned so: a model file keeps all its coordinates, which its CSV and JSON
//! output list.

use std::collections::{BTreeSet, HashMap};

use super::ir::ModelDef;
use crate::expr::{Graph, Node, NodeId, Var};

/// Removes the coordinates of `model` that nothing it keeps depends on and records their names in
/// `model.pruned.coordinates` (and, in `model.pruned.constraints`, the constraints no mode, contact
/// or reaction uses that read one of them, removed with them).
///
/// A coordinate is needed when the mass matrix, the force, a constraint used by a mode, a contact
/// or a reaction, a contact's gap, a reaction (`at`, `direction`, `condition`), an event, an
/// invariant, an output or an initial velocity depends on it, or the rate of a needed coordinate does (a fixed
/// point). A model has at least one coordinate: when none is needed, the first is kept.
pub(crate) fn prune_coordinates(model: &mut ModelDef) {
    let nq = model.coordinates.len();
    let used = used_constraints(model);
    let mut roots: Vec<NodeId> = model.mass.iter().flatten().chain(&model.force).copied().collect();
    for (k, c) in model.constraints.iter().enumerate() {
        if used[k] {
            roots.extend(&c.rows);
        }
    }
    roots.extend(model.contacts.iter().filter_map(|c| c.gap));
    for r in &model.reactions {
        roots.extend(&r.at);
        roots.extend(r.direction.iter().flatten());
        roots.extend(r.condition);
    }
    roots.extend(model.events.iter().map(|e| e.expr));
    roots.extend(model.invariants.iter().map(|i| i.expr));
    roots.extend(model.outputs.iter().map(|(_, e)| *e));
    roots.extend(&model.initial_u);

    // The fixed point: what the rates of the needed coordinates read is needed too.
    let mut needed = coordinates_of(&model.graph, &roots);
    if needed.is_empty() {
        needed.insert(0);
    }
    let mut todo: Vec<usize> = needed.iter().copied().collect();
    while let Some(j) = todo.pop() {
        for i in coordinates_of(&model.graph, &[model.rates[j]]) {
            if needed.insert(i) {
                todo.push(i);
            }
        }
    }
    if needed.len() == nq {
        return;
    }

    // Constraints that nothing uses stay (renumbered) unless they read a dropped coordinate.
    let keep_constraint: Vec<bool> = model
        .constraints
        .iter()
        .enumerate()
        .map(|(k, c)| used[k] || coordinates_of(&model.graph, &c.rows).is_subset(&needed))
        .collect();
    drop_constraints(model, &keep_constraint);

    // Old index -> new index, for the coordinates kept.
    let renumber: HashMap<Var, NodeId> = {
        let g = &mut model.graph;
        needed
            .iter()
            .enumerate()
            .filter(|&(new, &old)| new != old)
            .map(|(new, &old)| (Var::Q(old), g.var(Var::Q(new))))
            .collect()
    };
    let keep = |i: usize| needed.contains(&i);
    model.pruned.coordinates =
        (0..nq).filter(|&i| !keep(i)).map(|i| model.coordinates[i].clone()).collect();
    retain_indexed(&mut model.coordinates, keep);
    retain_indexed(&mut model.rates, keep);
    retain_indexed(&mut model.initial_q, keep);
    retain_indexed(&mut model.spans.initial_q, keep);
    retain_indexed(&mut model.fixed, keep);
    if !renumber.is_empty() {
        renumber_nodes(model, &renumber);
    }
    debug_assert!(
        coordinates_of(&model.graph, &all_nodes(model))
            .iter()
            .all(|&i| i < model.coordinates.len()),
        "a kept node reads a dropped coordinate"
    );
}

/// The indices `i` of the `Var::Q(i)` that the expressions `roots` read.
fn coordinates_of(g: &Graph, roots: &[NodeId]) -> BTreeSet<usize> {
    g.topo_order(roots)
        .into_iter()
        .filter_map(|id| match g.node(id) {
            Node::Var(Var::Q(i)) => Some(*i),
            _ => None,
        })
        .collect()
}

/// Per constraint: whether a mode, a contact or a reaction uses it.
fn used_constraints(model: &ModelDef) -> Vec<bool> {
    let mut used = vec![false; model.constraints.len()];
    let uses = model
        .modes
        .iter()
        .flat_map(|m| &m.constraints)
        .chain(model.contacts.iter().flat_map(|c| &c.constraints))
        .chain(model.reactions.iter().flat_map(|r| &r.constraints));
    for &c in uses {
        used[c] = true;
    }
    used
}

/// Removes the constraints not in `keep` (which nothing uses) and renumbers the references to the
/// others.
fn drop_constraints(model: &mut ModelDef, keep: &[bool]) {
    if keep.iter().all(|&k| k) {
        return;
    }
    let mut new_index = vec![usize::MAX; keep.len()];
    let mut next = 0;
    for (k, &kept) in keep.iter().enumerate() {
        if kept {
            new_index[k] = next;
            next += 1;
        } else {
            model.pruned.constraints.push(model.constraints[k].name.clone());
        }
    }
    let keep_k = |k: usize| keep[k];
    retain_indexed(&mut model.constraints, keep_k);
    retain_indexed(&mut model.spans.constraints, keep_k);
    let refs = model.modes.iter_mut().flat_map(|m| m.constraints.iter_mut());
    let refs = refs.chain(model.contacts.iter_mut().flat_map(|c| c.constraints.iter_mut()));
    for c in refs.chain(model.reactions.iter_mut().flat_map(|r| r.constraints.iter_mut())) {
        debug_assert!(keep[*c], "a used constraint is kept");
        *c = new_index[*c];
    }
}

/// Rewrites every node the model keeps with `map` (old coordinates to new ones).
fn renumber_nodes(model: &mut ModelDef, map: &HashMap<Var, NodeId>) {
    let g = &mut model.graph;
    let mut sub = |x: &mut NodeId| *x = g.substitute(*x, map);
    model.rates.iter_mut().for_each(&mut sub);
    model.mass.iter_mut().flatten().for_each(&mut sub);
    model.force.iter_mut().for_each(&mut sub);
    model.constraints.iter_mut().flat_map(|c| c.rows.iter_mut()).for_each(&mut sub);
    model.contacts.iter_mut().filter_map(|c| c.gap.as_mut()).for_each(&mut sub);
    for r in &mut model.reactions {
        r.at.iter_mut().for_each(&mut sub);
        r.direction.iter_mut().flatten().for_each(&mut sub);
        r.condition.iter_mut().for_each(&mut sub);
    }
    model.events.iter_mut().map(|e| &mut e.expr).for_each(&mut sub);
    model.invariants.iter_mut().map(|i| &mut i.expr).for_each(&mut sub);
    model.initial_q.iter_mut().for_each(&mut sub);
    model.initial_u.iter_mut().for_each(&mut sub);
    model.outputs.iter_mut().map(|(_, e)| e).for_each(&mut sub);
}

/// Every node the model keeps (for the check that none reads a dropped coordinate).
fn all_nodes(model: &ModelDef) -> Vec<NodeId> {
    let mut v: Vec<NodeId> = model
        .rates
        .iter()
        .chain(model.mass.iter().flatten())
        .chain(&model.force)
        .copied()
        .collect();
    v.extend(model.constraints.iter().flat_map(|c| c.rows.iter().copied()));
    v.extend(model.contacts.iter().filter_map(|c| c.gap));
    for r in &model.reactions {
        v.extend(&r.at);
        v.extend(r.direction.iter().flatten());
        v.extend(r.condition);
    }
    v.extend(model.events.iter().map(|e| e.expr));
    v.extend(model.invariants.iter().map(|i| i.expr));
    v.extend(model.initial_q.iter().chain(&model.initial_u));
    v.extend(model.outputs.iter().map(|(_, e)| *e));
    v
}

/// Keeps the items of `v` whose index passes `keep`.
fn retain_indexed<T>(v: &mut Vec<T>, keep: impl Fn(usize) -> bool) {
    let mut i = 0;
    v.retain(|_| {
        i += 1;
        keep(i - 1)
    });
}
