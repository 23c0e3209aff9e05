//! `[[constraints]]` and the `[modes]` that select among them.

use std::collections::HashMap;
use std::ops::Range;

use toml::Spanned;

use super::ir::{ConstraintDef, ModeDef};
use super::lowerer::Lowerer;
use super::raw::{Ordered, RawConstraint};
use super::scope::Allowed;
use crate::expr::NodeId;

impl Lowerer<'_> {
    /// The constraints, and per constraint the span of its expression (for errors found later by
    /// evaluating it).
    pub(crate) fn constraints(
        &mut self,
        raw: &[Spanned<RawConstraint>],
    ) -> (Vec<ConstraintDef>, Vec<Range<usize>>) {
        let mut constraints = Vec::new();
        // Constraint names have a namespace of their own: they never appear in expressions.
        let mut constraint_names: HashMap<String, Range<usize>> = HashMap::new();
        let mut constraint_spans: Vec<Range<usize>> = Vec::new();
        for c in raw {
            let c_ref = c.get_ref();
            let cname = c_ref.name.get_ref().clone();
            self.valid_identifier(&cname, c_ref.name.span());
            if let Some(first) = constraint_names.get(&cname) {
                let (line, col) = crate::diag::line_col(self.source, first.start);
                self.error(
                    format!("constraint `{cname}` is declared twice"),
                    c_ref.name.span(),
                    Some(&format!("first declared at line {line}, column {col}")),
                );
            }
            constraint_names.insert(cname.clone(), c_ref.name.span());
            let (rows, position) = self.constraint_rows(c, &cname);
            if rows.as_ref().is_some_and(|r| r.is_empty()) {
                self.error(
                    format!("constraint `{cname}` has no rows"),
                    c.span(),
                    Some("give one expression, or an array of them"),
                );
            }
            constraint_spans.push(
                c_ref.position.as_ref().or(c_ref.velocity.as_ref()).map_or(c.span(), |v| v.span()),
            );
            constraints.push(ConstraintDef {
                name: cname,
                position,
                rows: rows.unwrap_or_default(),
            });
        }
        (constraints, constraint_spans)
    }

    /// The rows of constraint `c` (named `cname`), and whether it is a position constraint.
    fn constraint_rows(
        &mut self,
        c: &Spanned<RawConstraint>,
        cname: &str,
    ) -> (Option<Vec<NodeId>>, bool) {
        let c_ref = c.get_ref();
        match (&c_ref.position, &c_ref.velocity) {
            (Some(p), None) => (self.vector(p, Allowed::NoVelocity, "a position constraint"), true),
            (None, Some(v)) => {
                let rows = self.vector(v, Allowed::All, "a velocity constraint");
                // A row without velocities constrains the coordinates only: a position
                // constraint written at the velocity level.
                if let Some(rows) = &rows {
                    for (i, &r) in rows.iter().enumerate() {
                        if !self.depends_on_u(r) {
                            self.error(
                                format!("row {i} of velocity constraint `{cname}` does not depend on any velocity"),
                                v.span(),
                                Some("a constraint on coordinates only is a position constraint: write `position = ...`"),
                            );
                        }
                    }
                }
                (rows, false)
            }
            _ => {
                self.error(
                    format!("constraint `{cname}` needs exactly one of `position` and `velocity`"),
                    c.span(),
                    None,
                );
                (None, false)
            }
        }
    }

    /// The declared modes, or one mode `all` with every constraint when there are none; and the
    /// index of the default mode (the first one unless `[model] default_mode` names another).
    pub(crate) fn modes(
        &mut self,
        raw: &Ordered<Spanned<Vec<Spanned<String>>>>,
        default_mode: Option<&Spanned<String>>,
        constraints: &[ConstraintDef],
    ) -> (Vec<ModeDef>, usize) {
        let mut modes = Vec::new();
        for (k, list) in &raw.0 {
            self.valid_identifier(k.get_ref(), k.span());
            let idx = self.constraint_list(
                constraints,
                list.get_ref(),
                &format!("mode `{}`", k.get_ref()),
            );
            modes.push(ModeDef {
                name: k.get_ref().clone(),
                constraints: idx,
                implicit: false,
                reactions: vec![],
                releases: vec![],
                closures: vec![],
            });
        }
        if modes.is_empty() {
            modes.push(ModeDef {
                name: "all".into(),
                constraints: (0..constraints.len()).collect(),
                implicit: false,
                reactions: vec![],
                releases: vec![],
                closures: vec![],
            });
        }
        let default_mode = match default_mode {
            None => 0,
            // `auto`: the run picks the starting mode from the initial state; index 0 stands in.
            Some(d) if d.get_ref() == "auto" && !modes.iter().any(|m| m.name == "auto") => 0,
            Some(d) => modes.iter().position(|m| &m.name == d.get_ref()).unwrap_or_else(|| {
                let names: Vec<String> = modes.iter().map(|m| m.name.clone()).collect();
                self.error(
                    format!("default mode `{}` is not a mode", d.get_ref()),
                    d.span(),
                    Some(&format!("the modes are: {}, or `auto`", names.join(", "))),
                );
                0
            }),
        };
        (modes, default_mode)
    }

    /// Indices of the named constraints; unknown or repeated names are errors.
    pub(crate) fn constraint_list(
        &mut self,
        constraints: &[ConstraintDef],
        list: &[Spanned<String>],
        what: &str,
    ) -> Vec<usize> {
        let mut idx = Vec::new();
        for c in list {
            match constraints.iter().position(|d| &d.name == c.get_ref()) {
                Some(i) if idx.contains(&i) => {
                    self.error(format!("{what} lists `{}` twice", c.get_ref()), c.span(), None)
                }
                Some(i) => idx.push(i),
                None => {
                    let names: Vec<String> = constraints.iter().map(|d| d.name.clone()).collect();
                    let hint = crate::expr::suggest::did_you_mean(c.get_ref(), &names)
                        .map(|s| format!("did you mean `{s}`?"))
                        .unwrap_or_else(|| match names.is_empty() {
                            true => "the model declares no [[constraints]]".to_string(),
                            false => format!("the constraints are: {}", names.join(", ")),
                        });
                    self.error(
                        format!("{what} names an unknown constraint `{}`", c.get_ref()),
                        c.span(),
                        Some(&hint),
                    );
                }
            }
        }
        idx
    }
}
