//! The sections that declare names: `[parameters]`, `[coordinates]`, `[velocities]` and
//! `[definitions]`. Every later section reads its expressions over these names.

use toml::Spanned;

use super::lower::Lowerer;
use super::raw::{Ordered, RawExpr, RawVelocities};
use super::scope::{Allowed, Name};
use crate::expr::{Env, Value};

impl Lowerer<'_> {
    /// `[parameters]`: names with defaults, which are constant expressions (evaluated here).
    pub(super) fn parameters(&mut self, raw: &Ordered<Spanned<RawExpr>>) -> Vec<(String, f64)> {
        let mut params = Vec::new();
        for (k, v) in &raw.0 {
            let value = self.scalar(v, Allowed::Constant, "a parameter").map(|s| self.graph.eval(s, &Env::EMPTY));
            if let Some(x) = value {
                if !x.is_finite() {
                    self.error(format!("parameter `{}` is not finite ({x})", k.get_ref()), v.span(), None);
                }
            }
            if self.declare(k, Name::Param(params.len())) {
                params.push((k.get_ref().clone(), value.unwrap_or(0.0)));
            }
        }
        params
    }

    /// Declares the coordinates (the keys of `[coordinates]`; their rates are read later).
    pub(super) fn coordinates(&mut self, raw: &Spanned<Ordered<Spanned<RawExpr>>>) -> Vec<String> {
        let coords = &raw.get_ref().0;
        let mut coordinates = Vec::new();
        for (k, _) in coords {
            if self.declare(k, Name::Coordinate(coordinates.len())) {
                coordinates.push(k.get_ref().clone());
            }
        }
        if coords.is_empty() {
            self.error("a model needs at least one coordinate", raw.span(), Some("e.g. `x = \"vx\"` under [coordinates]: a coordinate and its rate"));
        }
        coordinates
    }

    /// Declares the quasi-velocities of `[velocities]`.
    pub(super) fn velocities(&mut self, raw: &Spanned<RawVelocities>) -> Vec<String> {
        let mut velocities = Vec::new();
        for k in &raw.get_ref().u {
            if self.declare(k, Name::Velocity(velocities.len())) {
                velocities.push(k.get_ref().clone());
            }
        }
        if velocities.is_empty() {
            self.error("a model needs at least one quasi-velocity", raw.span(), None);
        }
        velocities
    }

    /// `[definitions]`, in order: each can use the ones before it. A definition with errors
    /// still gets a value (zero), so that its uses cause no further errors.
    pub(super) fn definitions(&mut self, raw: &Ordered<Spanned<RawExpr>>) {
        for (k, v) in &raw.0 {
            let value = self.expr(v, Allowed::All);
            if self.declare(k, Name::Definition) {
                let zero = self.graph.zero();
                self.defs.insert(k.get_ref().clone(), value.unwrap_or(Value::Scalar(zero)));
            }
        }
    }
}
