//! The model file as written: TOML read with serde, every value that can be wrong kept with its
//! byte span so that errors point at it. Nothing here is checked beyond TOML's types; meaning is
//! given (and checked) by [`super::lower`].

use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use toml::Spanned;

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawFile {
    pub model: Spanned<RawModel>,
    #[serde(default)]
    pub parameters: Ordered<Spanned<RawExpr>>,
    /// Each coordinate with its rate `q̇ = W u + w` — or, with `[quasi_velocities]`, with the
    /// name of its rate.
    pub coordinates: Spanned<Ordered<Spanned<RawExpr>>>,
    /// The quasi-velocities by name (with rates in `[coordinates]`) ...
    pub velocities: Option<Spanned<RawVelocities>>,
    /// ... or each defined as `u_k = P_k(t,q) q̇ + h_k(t,q)` (the paper's form).
    pub quasi_velocities: Option<Spanned<Ordered<Spanned<RawExpr>>>>,
    #[serde(default)]
    pub definitions: Ordered<Spanned<RawExpr>>,
    pub dynamics: Spanned<RawDynamics>,
    #[serde(default)]
    pub constraints: Vec<Spanned<RawConstraint>>,
    #[serde(default)]
    pub modes: Ordered<Spanned<Vec<Spanned<String>>>>,
    #[serde(default)]
    pub contacts: Vec<Spanned<RawContact>>,
    #[serde(default)]
    pub reactions: Vec<Spanned<RawReaction>>,
    #[serde(default)]
    pub events: Vec<Spanned<RawEvent>>,
    #[serde(default)]
    pub invariants: Vec<Spanned<RawInvariant>>,
    pub initial: Option<Spanned<RawInitial>>,
    pub scene: Option<Spanned<RawScene>>,
    #[serde(default)]
    pub outputs: Ordered<Spanned<RawExpr>>,
}

/// Constraints that hold or release together.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawContact {
    pub name: Spanned<String>,
    pub constraints: Vec<Spanned<String>>,
    /// `> 0` when apart.
    pub gap: Option<Spanned<RawExpr>>,
    /// Newton's coefficient of restitution at a closure, `0 ≤ e ≤ 1` (default 0, plastic).
    pub restitution: Option<Spanned<f64>>,
    /// The constraints imposed when the contact closes (default: all of its constraints).
    pub closes: Option<Spanned<Vec<Spanned<String>>>>,
    /// A closure slower than this is captured: plastic, whatever `restitution` says.
    pub capture_velocity: Option<Spanned<f64>>,
}

/// A physical reaction force (docs/model-format.md#reactions).
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawReaction {
    pub name: Spanned<String>,
    pub contact: Spanned<String>,
    /// The constraints of the contact whose reaction this is.
    pub constraints: Vec<Spanned<String>>,
    /// Velocity of the point of application (angular velocity, for a couple).
    pub at: Spanned<RawExpr>,
    /// `R = μ d`; without it the components are free.
    pub direction: Option<Spanned<RawExpr>>,
    /// Unilateral condition, `a <= b` or `a >= b`.
    pub holds: Option<Spanned<RawExpr>>,
}

/// A scene file: a model file it refers to, under a new name, and what the scene needs.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawSceneFile {
    /// The name of the generated module.
    pub name: Spanned<String>,
    /// The model file, relative to the scene file.
    pub model: Spanned<String>,
    #[serde(default)]
    pub doc: String,
    pub scene: Spanned<RawScene>,
}

/// What a scene needs; the generated code contains only that.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawScene {
    /// The modes to generate (and those their releases lead to); default: all.
    pub modes: Option<Vec<Spanned<String>>>,
    /// The outputs to generate; default: all.
    pub outputs: Option<Vec<Spanned<String>>>,
    /// The invariants to generate; default: all.
    pub invariants: Option<Vec<Spanned<String>>>,
    /// Whether physical reactions are decomposed and unilateral conditions checked; default true.
    pub reactions: Option<bool>,
}

/// A user-declared event: a zero of `expr`.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawEvent {
    pub name: Spanned<String>,
    pub expr: Spanned<RawExpr>,
    #[serde(default)]
    pub stop: bool,
}

/// A quantity that must hold along the motion: `expr` may deviate from its initial value by at
/// most `tolerance` (relative to its initial magnitude, or absolute).
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawInvariant {
    pub name: Spanned<String>,
    pub expr: Spanned<RawExpr>,
    pub tolerance: Spanned<f64>,
    #[serde(default)]
    pub absolute: Option<Spanned<bool>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawModel {
    pub name: Spanned<String>,
    #[serde(default)]
    pub doc: String,
    pub default_mode: Option<Spanned<String>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawVelocities {
    /// The ordered quasi-velocities.
    pub u: Vec<Spanned<String>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawDynamics {
    /// Explicit form: `mass` and `force`.
    pub mass: Option<Spanned<RawMatrix>>,
    pub force: Option<Spanned<RawVector>>,
    /// Energy form: `T*(t,q,u)`, optional `V(t,q)` and generalized forces.
    pub kinetic_energy: Option<Spanned<RawExpr>>,
    pub potential: Option<Spanned<RawExpr>>,
    /// Generalized forces per quasi-velocity (`Q*`).
    pub forces: Option<Spanned<RawVector>>,
    /// Generalized forces per coordinate (`Q^q`), mapped by `W'`.
    pub coordinate_forces: Option<Spanned<RawVector>>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct RawConstraint {
    pub name: Spanned<String>,
    pub position: Option<Spanned<RawVector>>,
    pub velocity: Option<Spanned<RawVector>>,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub struct RawInitial {
    /// Coordinates whose initial value is prescribed; the others are guesses.
    #[serde(default)]
    pub fixed: Vec<Spanned<String>>,
    #[serde(default)]
    pub q: Ordered<Spanned<RawExpr>>,
    #[serde(default)]
    pub u: Ordered<Spanned<RawExpr>>,
}

/// An expression: a string in Rust expression syntax, or a plain TOML number.
#[derive(Debug, Clone)]
pub enum RawExpr {
    Text(String),
    Number(f64),
}

impl RawExpr {
    pub fn text(&self) -> String {
        match self {
            RawExpr::Text(s) => s.clone(),
            RawExpr::Number(x) => format!("{x:?}"),
        }
    }
}

impl<'de> Deserialize<'de> for RawExpr {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawExpr;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an expression (a string such as \"m * g\") or a number")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<RawExpr, E> {
                Ok(RawExpr::Text(s.to_string()))
            }
            fn visit_string<E: de::Error>(self, s: String) -> Result<RawExpr, E> {
                Ok(RawExpr::Text(s))
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> Result<RawExpr, E> {
                Ok(RawExpr::Number(x))
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> Result<RawExpr, E> {
                Ok(RawExpr::Number(x as f64))
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> Result<RawExpr, E> {
                Ok(RawExpr::Number(x as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// One expression (which may itself be a vector) or an array of them, concatenated.
#[derive(Debug)]
pub enum RawVector {
    One(RawExpr),
    Many(Vec<Spanned<RawExpr>>),
}

impl<'de> Deserialize<'de> for RawVector {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawVector;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an expression or an array of expressions")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<RawVector, E> {
                Ok(RawVector::One(RawExpr::Text(s.to_string())))
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> Result<RawVector, E> {
                Ok(RawVector::One(RawExpr::Number(x)))
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> Result<RawVector, E> {
                Ok(RawVector::One(RawExpr::Number(x as f64)))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawVector, A::Error> {
                let mut items = Vec::new();
                while let Some(x) = seq.next_element()? {
                    items.push(x);
                }
                Ok(RawVector::Many(items))
            }
        }
        d.deserialize_any(V)
    }
}

/// A matrix: one expression (`"diag(m, m)"`, `"[[a, b], [b, c]]"`) or an array of rows.
#[derive(Debug)]
pub enum RawMatrix {
    One(RawExpr),
    Rows(Vec<Spanned<RawVector>>),
}

impl<'de> Deserialize<'de> for RawMatrix {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawMatrix;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a matrix expression such as \"diag(m, m)\" or an array of rows")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<RawMatrix, E> {
                Ok(RawMatrix::One(RawExpr::Text(s.to_string())))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawMatrix, A::Error> {
                let mut rows = Vec::new();
                while let Some(x) = seq.next_element()? {
                    rows.push(x);
                }
                Ok(RawMatrix::Rows(rows))
            }
        }
        d.deserialize_any(V)
    }
}

/// A TOML table read in document order, keys with their spans.
#[derive(Debug)]
pub struct Ordered<V>(pub Vec<(Spanned<String>, V)>);

impl<V> Default for Ordered<V> {
    fn default() -> Self {
        Ordered(Vec::new())
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for Ordered<V> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Vis<V>(PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for Vis<V> {
            type Value = Ordered<V>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Ordered<V>, A::Error> {
                let mut items = Vec::new();
                while let Some((k, v)) = map.next_entry()? {
                    items.push((k, v));
                }
                Ok(Ordered(items))
            }
        }
        d.deserialize_map(Vis(PhantomData))
    }
}

/// Whether `source` is a scene file (its top-level `model` is a string naming a model file, not
/// the `[model]` table of a model file).
pub fn is_scene_file(source: &str) -> bool {
    source.parse::<toml::Table>().is_ok_and(|t| t.get("model").is_some_and(|m| m.is_str()))
}

/// Parses the TOML text; the error carries the span TOML reports.
pub fn parse(source: &str) -> Result<RawFile, (String, Option<std::ops::Range<usize>>)> {
    toml::from_str::<RawFile>(source).map_err(|e| (e.message().to_string(), e.span()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_keep_document_order_and_spans() {
        let src = "[model]\nname = \"m\"\n[coordinates]\nz = \"u1\"\na = 2\n[velocities]\nu = [\"u1\"]\n[dynamics]\nmass = \"diag(1)\"\nforce = [\"0\"]\n";
        let f = parse(src).unwrap();
        let names: Vec<&str> =
            f.coordinates.get_ref().0.iter().map(|(k, _)| k.get_ref().as_str()).collect();
        assert_eq!(names, ["z", "a"]);
        let (k, v) = &f.coordinates.get_ref().0[0];
        assert_eq!(&src[k.span()], "z");
        assert_eq!(&src[v.span()], "\"u1\"");
    }
}
