//! The names a model declares as its expressions see them: what each stands for ([`Name`]) and
//! which of them an expression may use ([`ModelScope`]). The rules a declared name must follow
//! are checked where names are declared (`declarations`).

use std::collections::HashMap;
use std::ops::Range;

use crate::expr::{Graph, NodeId, Scope, Value, Var};

/// What a declared name stands for.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Name {
    Param(usize),
    Coordinate(usize),
    Velocity(usize),
    /// The rate `q̇_i` of coordinate `i`, named in `[coordinates]` when the quasi-velocities are
    /// given by `[quasi_velocities]`; visible only there ([`Allowed::Rates`]).
    Rate(usize),
    Definition,
}

/// What an expression may depend on.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Allowed {
    /// Numbers only (parameter defaults).
    Constant,
    /// Parameters and constants (initial coordinates).
    Params,
    /// `t`, `q`, parameters (no velocities).
    NoVelocity,
    /// Anything.
    All,
    /// `t`, `q`, parameters and the coordinate rates `q̇` (`[quasi_velocities]`). The rates are
    /// read as `Var::U(i)` placeholders: no quasi-velocity is in scope there.
    Rates,
}

/// The declared names as an expression sees them: a name it may not depend on is unknown to it,
/// so that the parser reports it where it is used.
pub(crate) struct ModelScope<'a> {
    pub(crate) names: &'a HashMap<String, (Name, Range<usize>)>,
    pub(crate) defs: &'a HashMap<String, Value>,
    pub(crate) allowed: Allowed,
    /// A name valid in this expression only (a reaction in its own condition).
    pub(crate) extra: Option<(&'a str, Value)>,
}

/// Whether every node of `v` is allowed by `allowed`.
fn value_allowed(g: &Graph, v: &Value, allowed: Allowed) -> bool {
    let nodes: Vec<NodeId> = match v {
        Value::Scalar(s) => vec![*s],
        Value::Vector(xs) => xs.clone(),
        Value::Matrix(rows) => rows.iter().flatten().copied().collect(),
    };
    nodes.iter().all(|&x| {
        let d = g.depends(x);
        match allowed {
            Allowed::Constant => !d.p && !d.t && !d.q && !d.u,
            Allowed::Params => d.params_only(),
            Allowed::NoVelocity | Allowed::Rates => !d.u,
            Allowed::All => true,
        }
    })
}

impl Scope for ModelScope<'_> {
    fn lookup(&mut self, name: &str, g: &mut Graph) -> Option<Value> {
        if name == "t" && self.allowed != Allowed::Constant && self.allowed != Allowed::Params {
            return Some(Value::Scalar(g.var(Var::Time)));
        }
        if self.allowed == Allowed::Constant {
            return None;
        }
        if let Some((n, v)) = &self.extra {
            if *n == name {
                return Some(v.clone());
            }
        }
        let (kind, _) = self.names.get(name)?;
        Some(match *kind {
            Name::Param(i) => Value::Scalar(g.var(Var::Param(i))),
            Name::Coordinate(i) if self.allowed != Allowed::Params => {
                Value::Scalar(g.var(Var::Q(i)))
            }
            Name::Velocity(i) if self.allowed == Allowed::All => Value::Scalar(g.var(Var::U(i))),
            Name::Rate(i) if self.allowed == Allowed::Rates => Value::Scalar(g.var(Var::U(i))),
            Name::Definition => {
                let v = self.defs.get(name)?;
                if !value_allowed(g, v, self.allowed) {
                    return None;
                }
                v.clone()
            }
            _ => return None,
        })
    }

    fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = self.names.keys().cloned().collect();
        v.push("t".into());
        v.sort();
        v
    }

    /// A definition whose expression has errors has no value (`defs` leaves it out).
    fn failed(&self, name: &str) -> bool {
        matches!(self.names.get(name), Some((Name::Definition, _))) && !self.defs.contains_key(name)
    }
}
