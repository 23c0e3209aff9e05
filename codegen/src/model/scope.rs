//! The names a model declares: what each stands for, which of them an expression may use
//! ([`ModelScope`]), and the rules a declared name must follow.

use std::collections::HashMap;
use std::ops::Range;

use toml::Spanned;

use super::lower::Lowerer;
use crate::expr::{Graph, NodeId, Scope, Value, Var};

/// Names of the model language itself; a model may not declare them. (Declared names never
/// become identifiers of the generated code except as `Params` fields and the module name, so
/// nothing else can clash.)
const RESERVED: &[&str] = &["t", "PI", "E"];
const FUNCTIONS: &[&str] = &[
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "ln",
    "sqrt", "abs", "powi", "powf", "min", "max", "dot", "cross", "norm", "diag",
];

/// What a declared name stands for.
#[derive(Clone, Copy, Debug)]
pub(super) enum Name {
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
pub(super) enum Allowed {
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
pub(super) struct ModelScope<'a> {
    pub(super) names: &'a HashMap<String, (Name, Range<usize>)>,
    pub(super) defs: &'a HashMap<String, Value>,
    pub(super) allowed: Allowed,
    /// A name valid in this expression only (a reaction in its own condition).
    pub(super) extra: Option<(&'a str, Value)>,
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

impl Lowerer<'_> {
    /// Declares `name`, which must be a valid identifier, unique among all declared names.
    /// Returns `false` for a duplicate only: an invalid name is reported and still declared (and
    /// kept in its list), so that it causes no further errors where it is used.
    pub(super) fn declare(&mut self, name: &Spanned<String>, kind: Name) -> bool {
        let span = name.span();
        let n = name.get_ref();
        self.valid_identifier(n, span.clone());
        if let Some((_, first)) = self.names.get(n) {
            let (line, col) = crate::diag::line_col(self.source, first.start);
            self.error(
                format!("`{n}` is declared twice"),
                span,
                Some(&format!("first declared at line {line}, column {col}")),
            );
            return false;
        }
        self.names.insert(n.clone(), (kind, span));
        true
    }

    /// Checks that `n` can be a name: a plain ASCII identifier, not a Rust keyword (names become
    /// identifiers of the generated code), and not a name of the model language.
    pub(super) fn valid_identifier(&mut self, n: &str, span: Range<usize>) -> bool {
        let plain = !n.is_empty()
            && n.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !plain {
            self.error(
                format!("`{n}` is not a plain identifier"),
                span,
                Some("use ASCII letters, digits and `_`, starting with a letter"),
            );
            return false;
        }
        if syn::parse_str::<syn::Ident>(n).is_err() || n == "_" {
            self.error(
                format!("`{n}` is a Rust keyword"),
                span,
                Some(&format!("choose another name, e.g. with a suffix: `{n}_`")),
            );
            return false;
        }
        if RESERVED.contains(&n) || FUNCTIONS.contains(&n) || n.starts_with("__") {
            self.error(format!("`{n}` is reserved"), span, Some("`t` is time; function names, PI and E cannot be redeclared"));
            return false;
        }
        true
    }
}
