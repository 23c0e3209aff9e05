//! The checked, symbolic model that lowering produces ([`ModelDef`]) and its parts: every
//! quantity of the model file is a node of the model's expression graph. The stages after
//! lowering (derivation, the checks, emission, the interpreters) read only these types.

use std::ops::Range;

use super::energy::WSolve;
use super::quasi_velocities::PForm;
use crate::expr::{Graph, NodeId};

/// A constraint of the model file, as symbolic rows.
#[derive(Clone, Debug)]
pub struct ConstraintDef {
    pub name: String,
    /// `true`: `φ(t,q) = 0`; `false`: `a(t,q,u) = 0`.
    pub position: bool,
    pub rows: Vec<NodeId>,
}

#[derive(Clone, Debug)]
pub struct ModeDef {
    pub name: String,
    /// Indices into [`ModelDef::constraints`].
    pub constraints: Vec<usize>,
    /// Added by the generator: a release leads here.
    pub implicit: bool,
    /// Active reactions (indices into [`ModelDef::reactions`]), in column order.
    pub reactions: Vec<usize>,
    /// `(contact, mode)`: releasing `contact` leads to `mode`.
    pub releases: Vec<(usize, usize)>,
    /// `(contact, mode)`: closing `contact` (open in this mode, with a gap) leads to `mode`.
    pub closures: Vec<(usize, usize)>,
}

/// Constraints that hold or release together.
#[derive(Clone, Debug)]
pub struct ContactDef {
    pub name: String,
    pub constraints: Vec<usize>,
    pub gap: Option<NodeId>,
    /// `dg/dt = (∂g/∂q) q̇ + ∂g/∂t`, set by `derive` (the normal velocity of an impact).
    pub gap_rate: Option<NodeId>,
    /// Newton's `e`, in `[0, 1]`.
    pub restitution: f64,
    /// The constraints imposed at a closure (a non-empty subset of `constraints`).
    pub closes: Vec<usize>,
    /// Closures slower than this are captured (plastic); `None`: the run's setting.
    pub capture_velocity: Option<f64>,
}

/// A physical reaction force acting where the velocity is `at` (docs/design/reactions.md#physical-reactions).
#[derive(Clone, Debug)]
pub struct ReactionDef {
    pub name: String,
    pub contact: usize,
    pub constraints: Vec<usize>,
    /// `v_P(t,q,u)`.
    pub at: Vec<NodeId>,
    /// `R = μ d`; `None`: free components.
    pub direction: Option<Vec<NodeId>>,
    /// `g ≥ 0` while the unilateral condition holds, over `Var::Reaction(j)` for its components.
    pub condition: Option<NodeId>,
}

impl ReactionDef {
    /// Unknown components.
    pub fn columns(&self) -> usize {
        if self.direction.is_some() {
            1
        } else {
            self.at.len()
        }
    }
}

/// A user-declared event: a zero of `expr`.
#[derive(Clone, Debug)]
pub struct EventDef {
    pub name: String,
    pub expr: NodeId,
    pub stop: bool,
}

/// A declared invariant: `expr` stays within `tolerance` of its initial value (relative to the
/// initial magnitude unless `absolute`).
#[derive(Clone, Debug)]
pub struct InvariantDef {
    pub name: String,
    pub expr: NodeId,
    /// Finite and `> 0`.
    pub tolerance: f64,
    pub absolute: bool,
    /// The expression in the file (for errors found at the initial state).
    pub span: Range<usize>,
}

/// A checked model: everything is a node of `graph`.
pub struct ModelDef {
    pub name: String,
    pub doc: String,
    /// The file it came from (for messages and the generated header).
    pub path: String,
    pub graph: Graph,
    pub params: Vec<(String, f64)>,
    pub coordinates: Vec<String>,
    pub velocities: Vec<String>,
    /// `q̇ = W u + w`, one expression per coordinate.
    pub rates: Vec<NodeId>,
    /// `M`, `n × n`, symmetric.
    pub mass: Vec<Vec<NodeId>>,
    /// `F`, length `n`.
    pub force: Vec<NodeId>,
    pub constraints: Vec<ConstraintDef>,
    pub modes: Vec<ModeDef>,
    pub default_mode: usize,
    /// `default_mode = "auto"`: the run selects the starting mode from the initial state
    /// (`default_mode` is then only the first mode).
    pub default_auto: bool,
    pub contacts: Vec<ContactDef>,
    pub reactions: Vec<ReactionDef>,
    pub events: Vec<EventDef>,
    pub invariants: Vec<InvariantDef>,
    /// Initial coordinates (over parameters), and which of them are prescribed.
    pub initial_q: Vec<NodeId>,
    pub fixed: Vec<bool>,
    /// Initial velocities (over `t`, `q`, parameters).
    pub initial_u: Vec<NodeId>,
    pub outputs: Vec<(String, NodeId)>,
    /// Where things are in the file, for errors found by evaluating the model.
    pub spans: Spans,
    /// What the `[scene]` left out.
    pub pruned: Pruned,
    /// Energy form: how `W' y = p` was solved; `None`: explicit `mass` and `force`.
    pub energy: Option<WSolve>,
    /// `[quasi_velocities]` (`u = P q̇ + h`): the structure and pivots of `P`; `None`: rates in
    /// `[coordinates]`.
    pub p_form: Option<PForm>,
}

impl ModelDef {
    /// Whether `M` is diagonal by structure: every off-diagonal entry is symbolically zero.
    pub fn mass_is_diagonal(&self) -> bool {
        crate::kernel::is_diagonal(&self.graph, &self.mass)
    }
}

/// Byte spans of the parts of a model file that checks at the initial state point at.
#[derive(Clone, Debug, Default)]
pub struct Spans {
    pub name: Range<usize>,
    pub mass: Range<usize>,
    pub force: Range<usize>,
    /// `[initial]`, or `[coordinates]` when there is none.
    pub initial: Range<usize>,
    /// Per coordinate: its expression in `[initial] q`, if it has one.
    pub initial_q: Vec<Option<Range<usize>>>,
    /// Per declared mode: its name in `[modes]` (the model's name for the default mode `all`).
    pub modes: Vec<Range<usize>>,
    /// Per constraint: its `position` or `velocity` expression.
    pub constraints: Vec<Range<usize>>,
    /// Per reaction (in [`ModelDef::reactions`] order): its `direction` if it has one, else its
    /// `at`, what a reaction that cannot produce the constraint force points at.
    pub reactions: Vec<Range<usize>>,
}

/// What a scene left out, for `mechgen check`.
#[derive(Clone, Debug, Default)]
pub struct Pruned {
    pub modes: Vec<String>,
    pub outputs: Vec<String>,
    /// Invariants left out (`[scene] invariants`).
    pub invariants: Vec<String>,
    /// Physical reactions, contacts (and so releases) left out.
    pub reactions: bool,
    /// Coordinates that nothing kept depends on: not integrated.
    pub coordinates: Vec<String>,
    /// Constraints that no kept mode, contact or reaction uses and that read a coordinate left
    /// out.
    pub constraints: Vec<String>,
}
