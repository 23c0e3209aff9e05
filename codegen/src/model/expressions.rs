//! Reading the expressions of a model file into the graph, with their errors mapped to the
//! bytes of the file they come from.

use std::ops::Range;

use toml::Spanned;

use super::lowerer::Lowerer;
use super::raw::{RawExpr, RawVector};
use super::scope::{Allowed, ModelScope};
use crate::diag::Diagnostic;
use crate::expr::{parse_expr, ExprError, NodeId, Value};

impl Lowerer<'_> {
    /// Parses one expression, mapping its errors into the file.
    pub(crate) fn expr(&mut self, e: &Spanned<RawExpr>, allowed: Allowed) -> Option<Value> {
        let text = e.get_ref().text();
        let mut scope = ModelScope { names: &self.names, defs: &self.defs, allowed, extra: None };
        let within_budget = self.graph.over_budget().is_none();
        let result = parse_expr(&text, &mut self.graph, &mut scope);
        if let (true, Some(over)) = (within_budget, self.graph.over_budget()) {
            self.error(format!("this expression is too large for the generator: it takes the model's expression graph to {}", over.describe()), e.span(), Some(crate::budget::BUDGET_HINT));
            return None;
        }
        let value = self.report(e, &text, allowed, result)?;
        if self.has_non_finite_constant(&value) {
            self.error("this expression has a non-finite constant (a division by zero, or a function outside its domain)", e.span(), Some("e.g. `1.0 / 0.0`, `ln(0.0)`, `sqrt(-1.0)` of constants"));
            return None;
        }
        Some(value)
    }

    /// Whether any constant in `v`'s graph is NaN or infinite.
    fn has_non_finite_constant(&self, v: &Value) -> bool {
        let roots: Vec<NodeId> = match v {
            Value::Scalar(s) => vec![*s],
            Value::Vector(xs) => xs.clone(),
            Value::Matrix(rows) => rows.iter().flatten().copied().collect(),
        };
        self.graph
            .topo_order(&roots)
            .into_iter()
            .any(|id| self.graph.as_const(id).is_some_and(|c| !c.is_finite()))
    }

    /// A unilateral condition `a <= b` as `g ≥ 0`, with `extra` naming the reaction itself.
    pub(crate) fn condition(
        &mut self,
        e: &Spanned<RawExpr>,
        extra: (&str, Value),
    ) -> Option<NodeId> {
        let text = e.get_ref().text();
        let mut scope = ModelScope {
            names: &self.names,
            defs: &self.defs,
            allowed: Allowed::All,
            extra: Some(extra),
        };
        let result = crate::expr::parse_condition(&text, &mut self.graph, &mut scope);
        self.report(e, &text, Allowed::All, result)
    }

    /// Maps the errors of parsing `e` (whose text is `text`) into the file.
    fn report<T>(
        &mut self,
        e: &Spanned<RawExpr>,
        text: &str,
        allowed: Allowed,
        result: Result<T, Vec<ExprError>>,
    ) -> Option<T> {
        let errs = match result {
            Ok(v) => return Some(v),
            Err(errs) => errs,
        };
        for er in errs {
            let span = self.inner_span(e.span(), text, er.pos.line, er.pos.column, er.pos.len);
            let mut message = er.message;
            let mut hint = er.hint;
            if let Some(name) = message
                .strip_prefix("unknown name `")
                .and_then(|m| m.strip_suffix('`'))
                .map(str::to_string)
            {
                if self.names.contains_key(&name) || name == "t" {
                    // Declared, but not allowed in this expression (the scope hides it).
                    message = format!("`{name}` cannot be used here");
                    hint = Some(why_not_here(allowed).into());
                } else if hint.is_none() {
                    hint = Some(where_to_declare(allowed).into());
                }
            }
            self.diags.push(Diagnostic { message, span, hint });
        }
        None
    }

    /// An expression that must be a scalar; `what` names it in the error.
    pub(crate) fn scalar(
        &mut self,
        e: &Spanned<RawExpr>,
        allowed: Allowed,
        what: &str,
    ) -> Option<NodeId> {
        match self.expr(e, allowed)? {
            Value::Scalar(s) => Some(s),
            other => {
                self.error(
                    format!("{what} must be a scalar, found {}", other.describe()),
                    e.span(),
                    None,
                );
                None
            }
        }
    }

    /// The byte span in the file of a position inside an expression string. Exact when the TOML
    /// string has no escapes (the usual case); otherwise the whole string.
    fn inner_span(
        &self,
        outer: Range<usize>,
        text: &str,
        line: usize,
        column: usize,
        len: usize,
    ) -> Range<usize> {
        let raw = &self.source[outer.clone()];
        // The text between the delimiters, as written: `"..."`, `'...'`, or a multi-line
        // `"""..."""` / `'''...'''` (whose newline right after the opening is not part of it).
        let (open, close) =
            if raw.starts_with("\"\"\"") || raw.starts_with("'''") { (3, 3) } else { (1, 1) };
        let mut start = open;
        if open == 3 && raw[start..].starts_with('\n') {
            start += 1;
        } else if open == 3 && raw[start..].starts_with("\r\n") {
            start += 2;
        }
        let quoted = raw.len() >= start + close
            && raw.is_char_boundary(start)
            && &raw[start..raw.len() - close] == text;
        if !quoted {
            return outer;
        }
        let text_start = outer.start + start;
        let mut offset = 0;
        for (i, l) in text.split('\n').enumerate() {
            if i + 1 == line {
                let start = l.char_indices().nth(column).map_or(l.len(), |(b, _)| b);
                let end = l.char_indices().nth(column + len).map_or(l.len(), |(b, _)| b);
                let base = text_start + offset;
                return base + start..base + end.max(start + 1).min(l.len().max(start + 1));
            }
            offset += l.len() + 1;
        }
        outer
    }

    /// A vector given as one expression or an array of them; vector items are spliced in, so
    /// `[x, v]` with `v` a 2-vector has three entries. `what` names it in errors.
    pub(crate) fn vector(
        &mut self,
        v: &Spanned<RawVector>,
        allowed: Allowed,
        what: &str,
    ) -> Option<Vec<NodeId>> {
        let items: Vec<Spanned<RawExpr>> = match v.get_ref() {
            RawVector::One(e) => vec![Spanned::new(v.span(), e.clone())],
            RawVector::Many(items) => items.clone(),
        };
        let mut out = Vec::new();
        // Every item is read even after a bad one, so that all their errors are reported.
        let mut ok = true;
        for e in &items {
            match self.expr(e, allowed) {
                Some(val) => match val.flatten() {
                    Some(xs) => out.extend(xs),
                    None => {
                        self.error(
                            format!(
                                "{what}: expected scalars or vectors, found {}",
                                val.describe()
                            ),
                            e.span(),
                            None,
                        );
                        ok = false;
                    }
                },
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    pub(crate) fn depends_on_u(&self, id: NodeId) -> bool {
        self.graph.depends(id).u
    }
}

/// The hint for a declared name that an expression of kind `allowed` may not use.
fn why_not_here(allowed: Allowed) -> &'static str {
    match allowed {
        Allowed::Constant => "parameter defaults are numbers or constant expressions; derived quantities go in [definitions]",
        Allowed::Params => "initial coordinates may use parameters only",
        Allowed::NoVelocity => "this expression may not depend on velocities (M, position constraints, gaps)",
        Allowed::All => "a definition can use only the names declared before it; coordinate rates are visible in [quasi_velocities] only",
        Allowed::Rates => "[quasi_velocities] are defined over t, the coordinates, their rates and parameters (definitions without velocities)",
    }
}

/// The hint for a name that is not declared at all (when the parser has no better one).
fn where_to_declare(allowed: Allowed) -> &'static str {
    match allowed {
        Allowed::Constant => "parameter defaults are numbers or constant expressions; derived quantities go in [definitions]",
        _ => "declare it in [parameters], [coordinates], [velocities] or [definitions] (a definition can use only earlier ones)",
    }
}
