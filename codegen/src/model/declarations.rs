//! The sections that declare names: `[parameters]`, `[coordinates]`, `[velocities]` and
//! `[definitions]`. Every later section reads its expressions over these names. Also the rules
//! every name in the file must follow (of a declaration, a constraint, a contact, an event...).

use std::ops::Range;

use toml::Spanned;

use super::lowerer::Lowerer;
use super::raw::{Ordered, RawExpr, RawVelocities};
use super::scope::{Allowed, Name};
use crate::expr::Env;

/// Names of the model language itself; a model may not declare them. (Declared names never
/// become identifiers of the generated code except as `Params` fields and the module name, so
/// nothing else can clash.)
const RESERVED: &[&str] = &["t", "PI", "E"];
const FUNCTIONS: &[&str] = &[
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "ln",
    "sqrt", "abs", "powi", "powf", "min", "max", "dot", "cross", "norm", "diag",
];

/// The sections that declare the quasi-velocities (and, with `[quasi_velocities]`, the rate names
/// in `[coordinates]`).
pub(crate) struct Velocities<'a> {
    pub(crate) coordinates: &'a Spanned<Ordered<Spanned<RawExpr>>>,
    pub(crate) velocities: &'a Option<Spanned<RawVelocities>>,
    pub(crate) quasi_velocities: &'a Option<Spanned<Ordered<Spanned<RawExpr>>>>,
}

impl Lowerer<'_> {
    /// `[parameters]`: names with defaults, which are constant expressions (evaluated here).
    pub(crate) fn parameters(&mut self, raw: &Ordered<Spanned<RawExpr>>) -> Vec<(String, f64)> {
        let mut params = Vec::new();
        for (k, v) in &raw.0 {
            let value = self
                .scalar(v, Allowed::Constant, "a parameter")
                .map(|s| self.graph.eval(s, &Env::EMPTY));
            if let Some(x) = value {
                if !x.is_finite() {
                    self.error(
                        format!("parameter `{}` is not finite ({x})", k.get_ref()),
                        v.span(),
                        None,
                    );
                }
            }
            if self.declare(k, Name::Param(params.len())) {
                params.push((k.get_ref().clone(), value.unwrap_or(0.0)));
            }
        }
        params
    }

    /// Declares the coordinates (the keys of `[coordinates]`; their rates are read later).
    pub(crate) fn coordinates(&mut self, raw: &Spanned<Ordered<Spanned<RawExpr>>>) -> Vec<String> {
        let coords = &raw.get_ref().0;
        let mut coordinates = Vec::new();
        for (k, _) in coords {
            if self.declare(k, Name::Coordinate(coordinates.len())) {
                coordinates.push(k.get_ref().clone());
            }
        }
        if coords.is_empty() {
            self.error(
                "a model needs at least one coordinate",
                raw.span(),
                Some("e.g. `x = \"vx\"` under [coordinates]: a coordinate and its rate"),
            );
        }
        coordinates
    }

    /// Declares the quasi-velocities: the list of `[velocities]`, or the keys of
    /// `[quasi_velocities]` (exactly one of the two). In the second form the values of
    /// `[coordinates]` are the names of the coordinate rates, declared here too; they are visible
    /// in `[quasi_velocities]` only.
    pub(crate) fn velocities(&mut self, raw: Velocities) -> Vec<String> {
        // The names to declare, where to report an empty list, and whether to (one error each).
        let (names, span, check_empty): (Vec<&Spanned<String>>, _, bool) = match (
            raw.velocities,
            raw.quasi_velocities,
        ) {
            (Some(v), None) => (v.get_ref().u.iter().collect(), v.span(), true),
            (None, Some(qv)) => (qv.get_ref().0.iter().map(|(k, _)| k).collect(), qv.span(), true),
            (Some(v), Some(qv)) => {
                self.error("[velocities] and [quasi_velocities] both declare the quasi-velocities", qv.span(), Some("keep [velocities] (rates in [coordinates]) or [quasi_velocities] (u = P q̇ + h)"));
                // Read on with [velocities], so that this is the only error.
                (v.get_ref().u.iter().collect(), v.span(), false)
            }
            (None, None) => {
                self.error(
                    "a model needs [velocities] or [quasi_velocities]",
                    raw.coordinates.span(),
                    Some("[velocities] u = [..] with rates in [coordinates], or [quasi_velocities] u_k = \"P_k q̇ + h_k\""),
                );
                return Vec::new();
            }
        };
        let mut velocities = Vec::new();
        for k in names {
            if self.declare(k, Name::Velocity(velocities.len())) {
                velocities.push(k.get_ref().clone());
            }
        }
        if check_empty && velocities.is_empty() {
            self.error("a model needs at least one quasi-velocity", span, None);
        }
        if raw.velocities.is_none() && raw.quasi_velocities.is_some() {
            self.rate_names(raw.coordinates);
        }
        velocities
    }

    /// With `[quasi_velocities]`, the values of `[coordinates]` name the coordinate rates.
    fn rate_names(&mut self, coordinates: &Spanned<Ordered<Spanned<RawExpr>>>) {
        for (i, (c, rate)) in coordinates.get_ref().0.iter().enumerate() {
            match rate.get_ref() {
                RawExpr::Text(name) => {
                    self.declare(&Spanned::new(rate.span(), name.clone()), Name::Rate(i));
                }
                RawExpr::Number(_) => self.error(
                    format!("with [quasi_velocities], the value of coordinate `{}` is the name of its rate", c.get_ref()),
                    rate.span(),
                    Some(&format!("e.g. `{} = \"{}_dot\"`; [quasi_velocities] then defines u = P(t,q) q̇ + h over these names", c.get_ref(), c.get_ref())),
                ),
            }
        }
    }

    /// `[definitions]`, in order: each can use the ones before it. A definition with errors
    /// still gets a value (zero), so that its uses cause no further errors.
    pub(crate) fn definitions(&mut self, raw: &Ordered<Spanned<RawExpr>>) {
        for (k, v) in &raw.0 {
            let value = self.expr(v, Allowed::All);
            // A definition with errors is declared without a value: its uses are error values
            // that report nothing more (`Scope::failed`), not a placeholder scalar whose type
            // would make a vector expression fail again.
            if self.declare(k, Name::Definition) {
                if let Some(value) = value {
                    self.defs.insert(k.get_ref().clone(), value);
                }
            }
        }
    }
}

impl Lowerer<'_> {
    /// Declares `name`, which must be a valid identifier, unique among all declared names.
    /// Returns `false` for a duplicate only: an invalid name is reported and still declared (and
    /// kept in its list), so that it causes no further errors where it is used.
    pub(crate) fn declare(&mut self, name: &Spanned<String>, kind: Name) -> bool {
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
    pub(crate) fn valid_identifier(&mut self, n: &str, span: Range<usize>) -> bool {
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
            self.error(
                format!("`{n}` is reserved"),
                span,
                Some("`t` is time; function names, PI and E cannot be redeclared"),
            );
            return false;
        }
        true
    }
}
