//! The runtime's description of a derived model ([`ModelInfo`]) for the interpreted backends
//! ([`crate::GraphModel`], [`crate::TapeModel`]), interned.
//!
//! Why `'static`: [`mechgen_runtime::Model::info`] returns a `&'static ModelInfo`, and the
//! runtime's run reports (the events, impacts and captures of a run, the state at a failure) carry
//! the model's names as `&'static str` taken from it, so that a report outlives the model value
//! that made it. A compiled model's description is a static of its generated code; an interpreted
//! model's is made at run time, so it has to be leaked.
//!
//! Why interned: leaked anew at every load, a program that loads models again and again (one that
//! re-reads a file it watches, a test suite, a server) would grow by a description per load. Each
//! part of a description is leaked once per distinct content instead, through one process-wide
//! table keyed by that content: memory is bounded by the distinct models loaded, not by the loads,
//! and loading the same model again gives the same `&'static ModelInfo`.

use std::any::{Any, TypeId};
use std::collections::HashMap;
use std::fmt::Debug;
use std::sync::{Mutex, OnceLock, PoisonError};

use mechgen_runtime::{
    ConstraintInfo, ConstraintKind, ContactInfo, EventInfo, InvariantInfo, ModeInfo, ModelInfo,
    ParamInfo, ReactionInfo, ReactionKind, RowBlock,
};

use crate::derive::ModeRows;
use crate::model::ModelDef;

/// Every value leaked so far, by its type and its content (its `Debug` text, see [`intern`]).
type Table = HashMap<(TypeId, String), &'static (dyn Any + Send + Sync)>;

fn table() -> &'static Mutex<Table> {
    static TABLE: OnceLock<Mutex<Table>> = OnceLock::new();
    TABLE.get_or_init(Mutex::default)
}

/// `value`, leaked, or the value of the same content leaked before. The content is the `Debug`
/// text: the runtime's description types derive `Debug` but not `Eq` or `Hash` (they hold `f64`s),
/// and their `Debug` text shows every field, through the references, with floats written so that
/// they read back as the same number.
fn intern<T: Debug + Send + Sync + 'static>(value: T) -> &'static T {
    let key = (TypeId::of::<T>(), format!("{value:?}"));
    // A panic elsewhere while the table was locked leaves it as valid as before: every entry is
    // inserted whole.
    let mut table = table().lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(found) = table.get(&key).copied().and_then(|v| v.downcast_ref::<T>()) {
        return found;
    }
    let leaked: &'static T = Box::leak(Box::new(value));
    table.insert(key, leaked);
    leaked
}

/// A name or a doc text, interned.
fn text(s: &str) -> &'static str {
    intern(s.to_string()).as_str()
}

/// A list, interned.
fn list<T: Debug + Send + Sync + 'static>(items: Vec<T>) -> &'static [T] {
    intern(items).as_slice()
}

/// The [`ModelInfo`] of a model and its modes' rows, interned: the same description (of the same
/// model loaded again) is the same `&'static ModelInfo`.
pub(crate) fn model_info(def: &ModelDef, modes: &[ModeRows]) -> &'static ModelInfo {
    let info = ModelInfo {
        name: text(&def.name),
        doc: text(&def.doc),
        coordinates: list(def.coordinates.iter().map(|s| text(s)).collect()),
        velocities: list(def.velocities.iter().map(|s| text(s)).collect()),
        parameters: list(
            def.params.iter().map(|(n, v)| ParamInfo { name: text(n), default: *v }).collect(),
        ),
        constraints: list(
            def.constraints
                .iter()
                .map(|c| ConstraintInfo {
                    name: text(&c.name),
                    kind: if c.position {
                        ConstraintKind::Position
                    } else {
                        ConstraintKind::Velocity
                    },
                    rows: c.rows.len(),
                })
                .collect(),
        ),
        modes: list(
            def.modes
                .iter()
                .zip(modes)
                .map(|(m, r)| ModeInfo {
                    name: text(&m.name),
                    constraints: list(m.constraints.clone()),
                    rows: r.b.len(),
                    position_rows: r.phi.len(),
                    reactions: list(m.reactions.clone()),
                    reaction_columns: r.h.first().map_or(0, |row| row.len()),
                    conditions: list(r.conditions.iter().map(|c| c.0).collect()),
                    releases: list(m.releases.clone()),
                    closures: list(m.closures.clone()),
                    implicit: m.implicit,
                    kernel: false,
                    blocks: list(
                        r.solved_blocks()
                            .iter()
                            .map(|b| RowBlock {
                                rows: list(b.rows.clone()),
                                columns: list(b.columns.clone()),
                                row_starts: list(b.row_starts.clone()),
                                row_columns: list(b.row_columns.clone()),
                                bandwidth: b.bandwidth,
                            })
                            .collect(),
                    ),
                })
                .collect(),
        ),
        default_mode: def.default_mode,
        default_mode_auto: def.default_auto,
        outputs: list(def.outputs.iter().map(|(n, _)| text(n)).collect()),
        fixed_coordinates: list(def.fixed.clone()),
        reactions: list(
            def.reactions
                .iter()
                .map(|r| ReactionInfo {
                    name: text(&r.name),
                    contact: r.contact,
                    kind: if r.direction.is_some() {
                        ReactionKind::Direction
                    } else {
                        ReactionKind::Free
                    },
                    columns: r.columns(),
                    constraints: list(r.constraints.clone()),
                    has_condition: r.condition.is_some(),
                })
                .collect(),
        ),
        contacts: list(
            def.contacts
                .iter()
                .map(|c| ContactInfo {
                    name: text(&c.name),
                    constraints: list(c.constraints.clone()),
                    has_gap: c.gap.is_some(),
                    restitution: c.restitution,
                    closes: list(c.closes.clone()),
                    capture_velocity: c.capture_velocity,
                })
                .collect(),
        ),
        events: list(
            def.events.iter().map(|e| EventInfo { name: text(&e.name), stop: e.stop }).collect(),
        ),
        invariants: list(
            def.invariants
                .iter()
                .map(|i| InvariantInfo {
                    name: text(&i.name),
                    tolerance: i.tolerance,
                    absolute: i.absolute,
                })
                .collect(),
        ),
        max_reaction_columns: modes
            .iter()
            .map(|m| m.h.first().map_or(0, |r| r.len()))
            .max()
            .unwrap_or(0),
        mass_diagonal: def.mass_is_diagonal(),
    };
    intern(info)
}
