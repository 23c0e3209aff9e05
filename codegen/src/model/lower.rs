//! From the raw model file to a checked symbolic model: names resolved and validated,
//! expressions parsed into the graph, sizes and dependencies checked. All errors of a file are
//! collected and reported together.

use std::collections::HashMap;
use std::ops::Range;

use toml::Spanned;

use super::raw::{self, RawExpr, RawMatrix, RawVector};
use crate::diag::{Diagnostic, FileErrors};
use crate::expr::{parse_expr, Env, Graph, NodeId, Scope, Value, Var};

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
}

/// Constraints that hold or release together.
#[derive(Clone, Debug)]
pub struct ContactDef {
    pub name: String,
    pub constraints: Vec<usize>,
    pub gap: Option<NodeId>,
}

/// A physical reaction force acting where the velocity is `at` (SPEC §5).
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
    pub contacts: Vec<ContactDef>,
    pub reactions: Vec<ReactionDef>,
    pub events: Vec<EventDef>,
    /// Initial coordinates (over parameters), and which of them are prescribed.
    pub initial_q: Vec<NodeId>,
    pub fixed: Vec<bool>,
    /// Initial velocities (over `t`, `q`, parameters).
    pub initial_u: Vec<NodeId>,
    pub outputs: Vec<(String, NodeId)>,
    /// Where things are in the file, for errors found by evaluating the model.
    pub spans: Spans,
}

/// Byte spans of the parts of a model file that checks at the initial state point at.
#[derive(Clone, Debug, Default)]
pub struct Spans {
    pub name: Range<usize>,
    pub mass: Range<usize>,
    pub force: Range<usize>,
    /// `[initial]`, or `[coordinates]` when there is none.
    pub initial: Range<usize>,
    /// Per declared mode: its name in `[modes]` (the model's name for the default mode `all`).
    pub modes: Vec<Range<usize>>,
    /// Per constraint: its `position` or `velocity` expression.
    pub constraints: Vec<Range<usize>>,
}

/// Names of the model language itself; a model may not declare them. (Declared names never
/// become identifiers of the generated code except as `Params` fields and the module name, so
/// nothing else can clash.)
const RESERVED: &[&str] = &["t", "PI", "E", "MODELS", "visit_model"];
const FUNCTIONS: &[&str] = &[
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "ln", "sqrt", "abs", "powi", "powf", "min",
    "max", "dot", "cross", "norm", "diag",
];

/// Reads, parses and checks the model file at `path`.
pub fn load_model(path: &str, source: &str) -> Result<ModelDef, FileErrors> {
    let errors = |diagnostics| FileErrors { path: path.to_string(), source: source.to_string(), diagnostics };
    let raw = match raw::parse(source) {
        Ok(r) => r,
        Err((message, span)) => {
            let span = span.unwrap_or(0..0);
            let hint = toml_hint(&message);
            let mut d = Diagnostic::new(format!("model file: {message}"), span);
            d.hint = hint;
            return Err(errors(vec![d]));
        }
    };
    let mut l = Lowerer { source, graph: Graph::new(), names: HashMap::new(), defs: HashMap::new(), diags: Vec::new() };
    let model = l.lower(raw, path);
    if l.diags.is_empty() {
        Ok(model.expect("a model without errors"))
    } else {
        l.diags.sort_by_key(|d| d.span.start);
        Err(errors(l.diags))
    }
}

fn toml_hint(message: &str) -> Option<String> {
    if message.contains("unknown field") && message.contains("`model`") {
        // An unknown top-level section (the message lists the known ones).
        Some("the sections are [model] [parameters] [coordinates] [velocities] [definitions] [dynamics] [[constraints]] [modes] [[contacts]] [[reactions]] [[events]] [initial] [outputs]".into())
    } else if message.contains("missing field") {
        Some("see the README's model format for the required keys".into())
    } else {
        None
    }
}

/// What a declared name stands for.
#[derive(Clone, Copy, Debug)]
enum Name {
    Param(usize),
    Coordinate(usize),
    Velocity(usize),
    Definition,
}

struct Lowerer<'s> {
    source: &'s str,
    graph: Graph,
    names: HashMap<String, (Name, Range<usize>)>,
    defs: HashMap<String, Value>,
    diags: Vec<Diagnostic>,
}

/// What an expression may depend on.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Allowed {
    /// Numbers only (parameter defaults).
    Constant,
    /// Parameters and constants (initial coordinates).
    Params,
    /// `t`, `q`, parameters (no velocities).
    NoVelocity,
    /// Anything.
    All,
}

struct ModelScope<'a> {
    names: &'a HashMap<String, (Name, Range<usize>)>,
    defs: &'a HashMap<String, Value>,
    allowed: Allowed,
    /// A name valid in this expression only (a reaction in its own condition).
    extra: Option<(&'a str, Value)>,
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
            Allowed::NoVelocity => !d.u,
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
            Name::Coordinate(i) if self.allowed != Allowed::Params => Value::Scalar(g.var(Var::Q(i))),
            Name::Velocity(i) if self.allowed == Allowed::All => Value::Scalar(g.var(Var::U(i))),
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
}

impl Lowerer<'_> {
    fn error(&mut self, message: impl Into<String>, span: Range<usize>, hint: Option<&str>) {
        let mut d = Diagnostic::new(message, span);
        d.hint = hint.map(str::to_string);
        self.diags.push(d);
    }

    /// Declares `name`, which must be a valid identifier, unique among all declared names.
    /// Returns `false` for a duplicate only: an invalid name is reported and still declared (and
    /// kept in its list), so that it causes no further errors where it is used.
    fn declare(&mut self, name: &Spanned<String>, kind: Name) -> bool {
        let span = name.span();
        let n = name.get_ref();
        self.valid_identifier(n, span.clone());
        if let Some((_, first)) = self.names.get(n) {
            let (line, col) = crate::diag::line_col(self.source, first.start);
            self.error(format!("`{n}` is declared twice"), span, Some(&format!("first declared at line {line}, column {col}")));
            return false;
        }
        self.names.insert(n.clone(), (kind, span));
        true
    }

    fn valid_identifier(&mut self, n: &str, span: Range<usize>) -> bool {
        let plain = !n.is_empty()
            && n.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !plain {
            self.error(format!("`{n}` is not a plain identifier"), span, Some("use ASCII letters, digits and `_`, starting with a letter"));
            return false;
        }
        if syn::parse_str::<syn::Ident>(n).is_err() || n == "_" {
            self.error(format!("`{n}` is a Rust keyword"), span, Some(&format!("choose another name, e.g. with a suffix: `{n}_`")));
            return false;
        }
        if RESERVED.contains(&n) || FUNCTIONS.contains(&n) || n.starts_with("__") {
            self.error(format!("`{n}` is reserved"), span, Some("`t` is time; function names, PI, E, MODELS and visit_model cannot be redeclared"));
            return false;
        }
        true
    }

    /// Parses one expression, mapping its errors into the file.
    fn expr(&mut self, e: &Spanned<RawExpr>, allowed: Allowed) -> Option<Value> {
        let text = e.get_ref().text();
        let mut scope = ModelScope { names: &self.names, defs: &self.defs, allowed, extra: None };
        let result = parse_expr(&text, &mut self.graph, &mut scope);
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
        self.graph.topo_order(&roots).into_iter().any(|id| self.graph.as_const(id).is_some_and(|c| !c.is_finite()))
    }

    /// A unilateral condition `a <= b` as `g ≥ 0`, with `extra` naming the reaction itself.
    fn condition(&mut self, e: &Spanned<RawExpr>, extra: (&str, Value)) -> Option<NodeId> {
        let text = e.get_ref().text();
        let mut scope = ModelScope { names: &self.names, defs: &self.defs, allowed: Allowed::All, extra: Some(extra) };
        let result = crate::expr::parse_condition(&text, &mut self.graph, &mut scope);
        self.report(e, &text, Allowed::All, result)
    }

    /// Maps the errors of parsing `e` (whose text is `text`) into the file.
    fn report<T>(&mut self, e: &Spanned<RawExpr>, text: &str, allowed: Allowed, result: Result<T, Vec<crate::expr::ExprError>>) -> Option<T> {
        match result {
            Ok(v) => Some(v),
            Err(errs) => {
                for er in errs {
                    let span = self.inner_span(e.span(), text, er.pos.line, er.pos.column, er.pos.len);
                    let mut message = er.message;
                    let mut hint = er.hint;
                    if let Some(name) = message.strip_prefix("unknown name `").and_then(|m| m.strip_suffix('`')).map(str::to_string) {
                        if self.names.contains_key(&name) || name == "t" {
                            // Declared, but not allowed in this expression.
                            message = format!("`{name}` cannot be used here");
                            hint = Some(
                                match allowed {
                                    Allowed::Constant => "parameter defaults are numbers or constant expressions; derived quantities go in [definitions]",
                                    Allowed::Params => "initial coordinates may use parameters only",
                                    Allowed::NoVelocity => "this expression may not depend on velocities (M, position constraints, gaps)",
                                    Allowed::All => "a definition can use only the names declared before it",
                                }
                                .into(),
                            );
                        } else if hint.is_none() {
                            hint = Some(match allowed {
                                Allowed::Constant => "parameter defaults are numbers or constant expressions; derived quantities go in [definitions]".into(),
                                _ => "declare it in [parameters], [coordinates], [velocities] or [definitions] (a definition can use only earlier ones)".into(),
                            });
                        }
                    }
                    self.diags.push(Diagnostic { message, span, hint });
                }
                None
            }
        }
    }

    fn scalar(&mut self, e: &Spanned<RawExpr>, allowed: Allowed, what: &str) -> Option<NodeId> {
        match self.expr(e, allowed)? {
            Value::Scalar(s) => Some(s),
            other => {
                self.error(format!("{what} must be a scalar, found {}", other.describe()), e.span(), None);
                None
            }
        }
    }

    /// The byte span in the file of a position inside an expression string. Exact when the TOML
    /// string has no escapes (the usual case); otherwise the whole string.
    fn inner_span(&self, outer: Range<usize>, text: &str, line: usize, column: usize, len: usize) -> Range<usize> {
        let raw = &self.source[outer.clone()];
        // The text between the delimiters, as written: `"..."`, `'...'`, or a multi-line
        // `"""..."""` / `'''...'''` (whose newline right after the opening is not part of it).
        let (open, close) = if raw.starts_with("\"\"\"") || raw.starts_with("'''") { (3, 3) } else { (1, 1) };
        let mut start = open;
        if open == 3 && raw[start..].starts_with('\n') {
            start += 1;
        } else if open == 3 && raw[start..].starts_with("\r\n") {
            start += 2;
        }
        let quoted = raw.len() >= start + close && raw.is_char_boundary(start) && &raw[start..raw.len() - close] == text;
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

    fn vector(&mut self, v: &Spanned<RawVector>, allowed: Allowed, what: &str) -> Option<Vec<NodeId>> {
        let items: Vec<Spanned<RawExpr>> = match v.get_ref() {
            RawVector::One(e) => vec![Spanned::new(v.span(), e.clone())],
            RawVector::Many(items) => items.clone(),
        };
        let mut out = Vec::new();
        let mut ok = true;
        for e in &items {
            match self.expr(e, allowed) {
                Some(val) => match val.flatten() {
                    Some(xs) => out.extend(xs),
                    None => {
                        self.error(format!("{what}: expected scalars or vectors, found {}", val.describe()), e.span(), None);
                        ok = false;
                    }
                },
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn depends_on_u(&self, id: NodeId) -> bool {
        self.graph.depends(id).u
    }

    fn lower(&mut self, raw: raw::RawFile, path: &str) -> Option<ModelDef> {
        let model = raw.model.into_inner();
        let name = model.name.get_ref().clone();
        self.valid_identifier(&name, model.name.span());

        // Parameters: defaults are constant expressions.
        let mut params = Vec::new();
        for (k, v) in &raw.parameters.0 {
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

        // Coordinates and velocities are declared before any expression is read, so that rates,
        // definitions and everything after can use all of them.
        let coords = &raw.coordinates.get_ref().0;
        let mut coordinates = Vec::new();
        for (k, _) in coords {
            if self.declare(k, Name::Coordinate(coordinates.len())) {
                coordinates.push(k.get_ref().clone());
            }
        }
        if coords.is_empty() {
            self.error("a model needs at least one coordinate", raw.coordinates.span(), Some("e.g. `x = \"vx\"` under [coordinates]: a coordinate and its rate"));
        }
        let mut velocities = Vec::new();
        for k in &raw.velocities.get_ref().u {
            if self.declare(k, Name::Velocity(velocities.len())) {
                velocities.push(k.get_ref().clone());
            }
        }
        if velocities.is_empty() {
            self.error("a model needs at least one quasi-velocity", raw.velocities.span(), None);
        }
        let n = velocities.len();

        // Definitions, in order: each can use the ones before it.
        for (k, v) in &raw.definitions.0 {
            let value = self.expr(v, Allowed::All);
            if self.declare(k, Name::Definition) {
                let zero = self.graph.zero();
                self.defs.insert(k.get_ref().clone(), value.unwrap_or(Value::Scalar(zero)));
            }
        }

        // q̇ = W u + w: linear in u.
        let mut rates = Vec::new();
        for (k, v) in coords {
            let Some(r) = self.scalar(v, Allowed::All, "a coordinate rate") else { continue };
            for j in 0..n {
                let d = self.graph.diff(r, Var::U(j));
                if self.depends_on_u(d) {
                    self.error(
                        format!("the rate of `{}` is not linear in the quasi-velocities", k.get_ref()),
                        v.span(),
                        Some("rates have the form q̇ = W(t,q) u + w(t,q)"),
                    );
                    break;
                }
            }
            rates.push(r);
        }

        // Dynamics: M u̇ = F + A'λ.
        let dynamics = raw.dynamics.get_ref();
        let mass = self.mass(&dynamics.mass, n);
        let force = self.vector(&dynamics.force, Allowed::All, "force");
        if let Some(f) = &force {
            if f.len() != n {
                self.error(format!("force has {} entries, the model has {n} quasi-velocities", f.len()), dynamics.force.span(), None);
            }
        }

        // Constraints.
        let mut constraints = Vec::new();
        let mut constraint_names: HashMap<String, Range<usize>> = HashMap::new();
        let mut constraint_spans: Vec<Range<usize>> = Vec::new();
        for c in &raw.constraints {
            let c_ref = c.get_ref();
            let cname = c_ref.name.get_ref().clone();
            self.valid_identifier(&cname, c_ref.name.span());
            if let Some(first) = constraint_names.get(&cname) {
                let (line, col) = crate::diag::line_col(self.source, first.start);
                self.error(format!("constraint `{cname}` is declared twice"), c_ref.name.span(), Some(&format!("first declared at line {line}, column {col}")));
            }
            constraint_names.insert(cname.clone(), c_ref.name.span());
            let (rows, position) = match (&c_ref.position, &c_ref.velocity) {
                (Some(p), None) => (self.vector(p, Allowed::NoVelocity, "a position constraint"), true),
                (None, Some(v)) => {
                    let rows = self.vector(v, Allowed::All, "a velocity constraint");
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
                    self.error(format!("constraint `{cname}` needs exactly one of `position` and `velocity`"), c.span(), None);
                    (None, false)
                }
            };
            if rows.as_ref().is_some_and(|r| r.is_empty()) {
                self.error(format!("constraint `{cname}` has no rows"), c.span(), Some("give one expression, or an array of them"));
            }
            constraint_spans.push(c_ref.position.as_ref().or(c_ref.velocity.as_ref()).map_or(c.span(), |v| v.span()));
            constraints.push(ConstraintDef { name: cname, position, rows: rows.unwrap_or_default() });
        }

        // Modes.
        let mut modes = Vec::new();
        for (k, list) in &raw.modes.0 {
            self.valid_identifier(k.get_ref(), k.span());
            let idx = self.constraint_list(&constraints, list.get_ref(), &format!("mode `{}`", k.get_ref()));
            modes.push(ModeDef { name: k.get_ref().clone(), constraints: idx, implicit: false, reactions: vec![], releases: vec![] });
        }
        if modes.is_empty() {
            modes.push(ModeDef { name: "all".into(), constraints: (0..constraints.len()).collect(), implicit: false, reactions: vec![], releases: vec![] });
        }
        let default_mode = match &model.default_mode {
            None => 0,
            Some(d) => modes.iter().position(|m| &m.name == d.get_ref()).unwrap_or_else(|| {
                let names: Vec<String> = modes.iter().map(|m| m.name.clone()).collect();
                self.error(format!("default mode `{}` is not a mode", d.get_ref()), d.span(), Some(&format!("the modes are: {}", names.join(", "))));
                0
            }),
        };

        // Contacts: each constraint in at most one.
        let mut contacts: Vec<ContactDef> = Vec::new();
        let mut owner: HashMap<usize, String> = HashMap::new();
        for c in &raw.contacts {
            let c = c.get_ref();
            let cname = c.name.get_ref().clone();
            self.valid_identifier(&cname, c.name.span());
            if contacts.iter().any(|d| d.name == cname) {
                self.error(format!("contact `{cname}` is declared twice"), c.name.span(), None);
            }
            let idx = self.constraint_list(&constraints, &c.constraints, &format!("contact `{cname}`"));
            for (&i, name) in idx.iter().zip(&c.constraints) {
                if let Some(other) = owner.insert(i, cname.clone()) {
                    self.error(format!("constraint `{}` belongs to contacts `{other}` and `{cname}`", name.get_ref()), name.span(), Some("each constraint belongs to at most one contact"));
                }
            }
            if c.constraints.is_empty() {
                self.error(format!("contact `{cname}` has no constraints"), c.name.span(), None);
            }
            let gap = c.gap.as_ref().and_then(|g| self.scalar(g, Allowed::NoVelocity, "a gap function"));
            contacts.push(ContactDef { name: cname, constraints: idx, gap });
        }

        // Reactions: the force of a contact while a given subset of its constraints is active.
        let mut reactions: Vec<ReactionDef> = Vec::new();
        for r in &raw.reactions {
            let r = r.get_ref();
            let rname = r.name.get_ref().clone();
            self.valid_identifier(&rname, r.name.span());
            if self.names.contains_key(&rname) || reactions.iter().any(|d| d.name == rname) {
                self.error(format!("`{rname}` is declared twice"), r.name.span(), Some("reaction names share the namespace of parameters, coordinates, velocities and definitions"));
            }
            let Some(contact) = contacts.iter().position(|c| &c.name == r.contact.get_ref()) else {
                let names: Vec<String> = contacts.iter().map(|c| c.name.clone()).collect();
                self.error(format!("reaction `{rname}` names an unknown contact `{}`", r.contact.get_ref()), r.contact.span(), Some(&format!("the contacts are: {}", names.join(", "))));
                continue;
            };
            let idx = self.constraint_list(&constraints, &r.constraints, &format!("reaction `{rname}`"));
            for (i, name) in idx.iter().zip(&r.constraints) {
                if !contacts[contact].constraints.contains(i) {
                    self.error(format!("constraint `{}` is not one of contact `{}`", name.get_ref(), contacts[contact].name), name.span(), None);
                }
            }
            let at = match self.expr(&r.at, Allowed::All) {
                Some(Value::Vector(v)) => v,
                Some(Value::Scalar(s)) => vec![s],
                Some(other) => {
                    self.error(format!("`at` must be a velocity (a vector), found {}", other.describe()), r.at.span(), None);
                    continue;
                }
                None => continue,
            };
            let direction = match &r.direction {
                None => None,
                Some(d) => match self.expr(d, Allowed::All).and_then(|v| v.flatten()) {
                    Some(d) if d.len() == at.len() => Some(d),
                    Some(d) => {
                        self.error(format!("direction has {} components, the velocity `at` has {}", d.len(), at.len()), r.direction.as_ref().expect("some").span(), None);
                        continue;
                    }
                    None => continue,
                },
            };
            let own = if direction.is_some() || at.len() == 1 {
                Value::Scalar(self.graph.var(Var::Reaction(0)))
            } else {
                Value::Vector((0..at.len()).map(|j| self.graph.var(Var::Reaction(j))).collect())
            };
            let condition = r.holds.as_ref().and_then(|h| self.condition(h, (&rname, own)));
            reactions.push(ReactionDef { name: rname, contact, constraints: idx, at, direction, condition });
        }

        // Events.
        let mut events = Vec::new();
        for e in &raw.events {
            let e = e.get_ref();
            self.valid_identifier(e.name.get_ref(), e.name.span());
            if events.iter().any(|d: &EventDef| &d.name == e.name.get_ref()) {
                self.error(format!("event `{}` is declared twice", e.name.get_ref()), e.name.span(), None);
            }
            if let Some(x) = self.scalar(&e.expr, Allowed::All, "an event expression") {
                events.push(EventDef { name: e.name.get_ref().clone(), expr: x, stop: e.stop });
            }
        }
        close_under_release(&mut modes, &constraints, &contacts, &reactions);

        // Initial values.
        let default_initial = raw::RawInitial::default();
        let init = raw.initial.as_ref().map_or(&default_initial, |i| i.get_ref());
        let mut fixed = vec![false; coordinates.len()];
        for f in &init.fixed {
            match coordinates.iter().position(|c| c == f.get_ref()) {
                Some(i) => fixed[i] = true,
                None => self.error(format!("`{}` in `fixed` is not a coordinate", f.get_ref()), f.span(), None),
            }
        }
        let zero = self.graph.zero();
        let mut initial_q = vec![zero; coordinates.len()];
        for (k, v) in &init.q.0 {
            let value = self.scalar(v, Allowed::Params, "an initial coordinate");
            match coordinates.iter().position(|c| c == k.get_ref()) {
                Some(i) => initial_q[i] = value.unwrap_or(zero),
                None => self.error(format!("`{}` in [initial.q] is not a coordinate", k.get_ref()), k.span(), None),
            }
        }
        let mut initial_u = vec![zero; n];
        for (k, v) in &init.u.0 {
            let value = self.scalar(v, Allowed::All, "an initial velocity");
            if let Some(x) = value {
                if self.depends_on_u(x) {
                    self.error("an initial velocity cannot depend on velocities", v.span(), Some("use coordinates, parameters and definitions of them"));
                }
            }
            match velocities.iter().position(|c| c == k.get_ref()) {
                Some(i) => initial_u[i] = value.unwrap_or(zero),
                None => self.error(format!("`{}` in [initial.u] is not a quasi-velocity", k.get_ref()), k.span(), None),
            }
        }

        // Outputs: scalars, or vectors written as `name[i]`. Their names become CSV and JSON
        // column names, so they are plain identifiers too (no commas or quotes to escape).
        let mut outputs: Vec<(String, NodeId)> = Vec::new();
        for (k, v) in &raw.outputs.0 {
            self.valid_identifier(k.get_ref(), k.span());
            if outputs.iter().any(|(n, _)| n == k.get_ref() || n.starts_with(&format!("{}[", k.get_ref()))) {
                self.error(format!("output `{}` is declared twice", k.get_ref()), k.span(), None);
            } else if coordinates.contains(k.get_ref()) || velocities.contains(k.get_ref()) || k.get_ref() == "t" {
                self.error(
                    format!("output `{}` has the name of a coordinate, a velocity or time", k.get_ref()),
                    k.span(),
                    Some("trajectories already have a column of that name; call the output something else"),
                );
            }
            match self.expr(v, Allowed::All) {
                Some(Value::Scalar(s)) => outputs.push((k.get_ref().clone(), s)),
                Some(Value::Vector(xs)) => outputs.extend(xs.iter().enumerate().map(|(i, &x)| (format!("{}[{i}]", k.get_ref()), x))),
                Some(other) => self.error(format!("an output must be a scalar or a vector, found {}", other.describe()), v.span(), None),
                None => {}
            }
        }

        if !self.diags.is_empty() {
            return None;
        }
        let spans = Spans {
            name: model.name.span(),
            mass: dynamics.mass.span(),
            force: dynamics.force.span(),
            initial: raw.initial.as_ref().map_or(raw.coordinates.span(), |i| i.span()),
            modes: if raw.modes.0.is_empty() { vec![model.name.span()] } else { raw.modes.0.iter().map(|(k, _)| k.span()).collect() },
            constraints: constraint_spans,
        };
        Some(ModelDef {
            name,
            doc: model.doc,
            path: path.to_string(),
            graph: std::mem::take(&mut self.graph),
            params,
            coordinates,
            velocities,
            rates,
            mass: mass?,
            force: force?,
            constraints,
            modes,
            default_mode,
            contacts,
            reactions,
            events,
            initial_q,
            fixed,
            initial_u,
            outputs,
            spans,
        })
    }

    /// Indices of the named constraints; unknown or repeated names are errors.
    fn constraint_list(&mut self, constraints: &[ConstraintDef], list: &[Spanned<String>], what: &str) -> Vec<usize> {
        let mut idx = Vec::new();
        for c in list {
            match constraints.iter().position(|d| &d.name == c.get_ref()) {
                Some(i) if idx.contains(&i) => self.error(format!("{what} lists `{}` twice", c.get_ref()), c.span(), None),
                Some(i) => idx.push(i),
                None => {
                    let names: Vec<String> = constraints.iter().map(|d| d.name.clone()).collect();
                    let hint = crate::expr::parse::did_you_mean(c.get_ref(), &names)
                        .map(|s| format!("did you mean `{s}`?"))
                        .unwrap_or_else(|| format!("the constraints are: {}", names.join(", ")));
                    self.error(format!("{what} names an unknown constraint `{}`", c.get_ref()), c.span(), Some(&hint));
                }
            }
        }
        idx
    }

    fn mass(&mut self, m: &Spanned<RawMatrix>, n: usize) -> Option<Vec<Vec<NodeId>>> {
        let rows: Vec<Vec<NodeId>> = match m.get_ref() {
            RawMatrix::One(e) => match self.expr(&Spanned::new(m.span(), e.clone()), Allowed::NoVelocity)? {
                Value::Matrix(rows) => rows,
                other => {
                    self.error(format!("mass must be a matrix, found {}", other.describe()), m.span(), Some("write `diag(m, m, J)` or an array of rows"));
                    return None;
                }
            },
            RawMatrix::Rows(rows) => {
                let mut out = Vec::new();
                for r in rows {
                    out.push(self.vector(r, Allowed::NoVelocity, "a mass matrix row")?);
                }
                out
            }
        };
        if rows.len() != n || rows.iter().any(|r| r.len() != n) {
            let shape = format!("{}×{}", rows.len(), rows.first().map_or(0, |r| r.len()));
            self.error(format!("mass is {shape}, the model has {n} quasi-velocities (needs {n}×{n})"), m.span(), None);
            return None;
        }
        for (i, row) in rows.iter().enumerate() {
            for (j, &mij) in row.iter().enumerate().take(i) {
                let d = self.graph.sub(mij, rows[j][i]);
                if !self.graph.is_zero(d) {
                    self.error(format!("mass is not symmetric: entry ({i},{j}) differs from ({j},{i})"), m.span(), Some("M is the matrix of the kinetic energy's quadratic form; it is symmetric"));
                    return None;
                }
            }
        }
        for r in &rows {
            for &x in r {
                if self.depends_on_u(x) {
                    self.error("mass depends on the quasi-velocities", m.span(), Some("M = M(t, q)"));
                    return None;
                }
            }
        }
        Some(rows)
    }
}

/// Adds the modes that releases lead to (a mode minus all constraints of one of its contacts),
/// reusing a declared mode with the same set of constraints; then, per mode, its releases and its
/// active reactions (those whose constraints are exactly the mode's constraints of their contact).
/// An added mode is named after its constraints, `touch2+roll2`, or `free` when there are none.
fn close_under_release(modes: &mut Vec<ModeDef>, constraints: &[ConstraintDef], contacts: &[ContactDef], reactions: &[ReactionDef]) {
    let same_set = |a: &[usize], b: &[usize]| a.len() == b.len() && a.iter().all(|x| b.contains(x));
    let mut k = 0;
    while k < modes.len() {
        let mut releases = Vec::new();
        for (ci, c) in contacts.iter().enumerate() {
            if !modes[k].constraints.iter().any(|x| c.constraints.contains(x)) {
                continue;
            }
            let rest: Vec<usize> = modes[k].constraints.iter().copied().filter(|x| !c.constraints.contains(x)).collect();
            let target = match modes.iter().position(|m| same_set(&m.constraints, &rest)) {
                Some(t) => t,
                None => {
                    let mut name = if rest.is_empty() { "free".to_string() } else { rest.iter().map(|&x| constraints[x].name.as_str()).collect::<Vec<_>>().join("+") };
                    while modes.iter().any(|m| m.name == name) {
                        name.push('\'');
                    }
                    modes.push(ModeDef { name, constraints: rest, implicit: true, reactions: vec![], releases: vec![] });
                    modes.len() - 1
                }
            };
            releases.push((ci, target));
        }
        modes[k].releases = releases;
        let active: Vec<usize> = (0..reactions.len())
            .filter(|&r| {
                let c = &contacts[reactions[r].contact];
                let in_mode: Vec<usize> = modes[k].constraints.iter().copied().filter(|x| c.constraints.contains(x)).collect();
                !in_mode.is_empty() && same_set(&in_mode, &reactions[r].constraints)
            })
            .collect();
        modes[k].reactions = active;
        k += 1;
    }
}
