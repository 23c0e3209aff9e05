//! Model expressions (Rust expression syntax, parsed by `syn`) into graph nodes.
//!
//! The language: numbers, `+ - * /`, unary `-`, parentheses, the functions of [`Func`] and
//! [`Func2`] in both call and method form, `powi`, `PI`, `E`, vector literals `[x, y, z]`,
//! `dot`, `cross`, `norm`, indexing `v[0]`, `diag(...)`, and the names of a [`Scope`].

use proc_macro2::Span;
use syn::spanned::Spanned;
use syn::{BinOp, Expr, Lit, UnOp};

use super::graph::{Func, Func2, Graph, NodeId, MAX_POWI_EXPONENT};

/// The value of an expression.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Scalar(NodeId),
    Vector(Vec<NodeId>),
    /// Rows of a matrix (`diag(...)` or `[[..], [..]]`).
    Matrix(Vec<Vec<NodeId>>),
}

impl Value {
    pub fn describe(&self) -> String {
        match self {
            Value::Scalar(_) => "a scalar".into(),
            Value::Vector(v) => format!("a {}-vector", v.len()),
            Value::Matrix(r) => format!("a {}×{} matrix", r.len(), r.first().map_or(0, |c| c.len())),
        }
    }

    /// The scalars of a scalar or vector, in order.
    pub fn flatten(&self) -> Option<Vec<NodeId>> {
        match self {
            Value::Scalar(s) => Some(vec![*s]),
            Value::Vector(v) => Some(v.clone()),
            Value::Matrix(_) => None,
        }
    }
}

/// Where in the expression text an error is: 1-based line, 0-based character column, as
/// `proc_macro2` reports them, and the length in characters on that line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextPos {
    pub line: usize,
    pub column: usize,
    pub len: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ExprError {
    pub message: String,
    pub hint: Option<String>,
    pub pos: TextPos,
}

/// Names an expression may use.
pub trait Scope {
    fn lookup(&mut self, name: &str, graph: &mut Graph) -> Option<Value>;
    /// All names in scope, for "did you mean".
    fn names(&self) -> Vec<String>;
    /// Whether `name` is declared but has no value because its declaration has errors (already
    /// reported there): a use of it is an error value, with no message of its own.
    fn failed(&self, _name: &str) -> bool {
        false
    }
}

fn pos_of(span: Span) -> TextPos {
    let (s, e) = (span.start(), span.end());
    let len = if e.line == s.line { e.column.saturating_sub(s.column).max(1) } else { 1 };
    TextPos { line: s.line, column: s.column, len }
}

/// Parses and lowers `text`. All errors found are returned together.
pub fn parse_expr(text: &str, graph: &mut Graph, scope: &mut dyn Scope) -> Result<Value, Vec<ExprError>> {
    let expr: Expr = match syn::parse_str(text) {
        Ok(e) => e,
        Err(e) => {
            let mut pos = pos_of(e.span());
            if text.trim().is_empty() {
                pos = TextPos { line: 1, column: 0, len: 1 };
            }
            let (message, hint) = if e.to_string().contains("cannot parse string into token stream") {
                // The lexer failed: report what it could not read.
                lexer_problem(text)
            } else {
                (format!("expression syntax: {e}"), None)
            };
            if let Some(p) = lexer_position(text) {
                pos = p;
            }
            return Err(vec![ExprError { message, hint, pos }]);
        }
    };
    let mut l = Lowering { graph, scope, errors: Vec::new(), silent: 0 };
    let v = l.lower(&expr);
    if l.faults() == 0 {
        Ok(v)
    } else {
        Err(l.errors)
    }
}

/// Parses a unilateral condition `a <= b` (or `>=`, `<`, `>`) into `g` with `g ≥ 0` while the
/// condition holds: `b − a` for `a <= b`, `a − b` for `a >= b`.
pub fn parse_condition(text: &str, graph: &mut Graph, scope: &mut dyn Scope) -> Result<NodeId, Vec<ExprError>> {
    let expr: Expr = syn::parse_str(text).map_err(|e| vec![ExprError { message: format!("expression syntax: {e}"), hint: None, pos: pos_of(e.span()) }])?;
    let Expr::Binary(b) = &expr else {
        return Err(vec![ExprError {
            message: "a condition is a comparison".into(),
            hint: Some("write `a <= b` or `a >= b`, e.g. `dot(rho1, R1) <= 0`".into()),
            pos: pos_of(expr.span()),
        }]);
    };
    let less = match b.op {
        BinOp::Le(_) | BinOp::Lt(_) => true,
        BinOp::Ge(_) | BinOp::Gt(_) => false,
        _ => {
            return Err(vec![ExprError {
                message: "a condition is a comparison".into(),
                hint: Some("write `a <= b` or `a >= b`, e.g. `dot(rho1, R1) <= 0`".into()),
                pos: pos_of(b.op.span()),
            }])
        }
    };
    let mut l = Lowering { graph, scope, errors: Vec::new(), silent: 0 };
    let (lhs, rhs) = (l.scalar(&b.left), l.scalar(&b.right));
    if l.faults() > 0 {
        return Err(l.errors);
    }
    let (lhs, rhs) = (lhs.expect("no errors"), rhs.expect("no errors"));
    Ok(if less { l.graph.sub(rhs, lhs) } else { l.graph.sub(lhs, rhs) })
}

/// Why `text` cannot even be split into tokens: unbalanced delimiters or a foreign character.
fn lexer_problem(text: &str) -> (String, Option<String>) {
    let mut depth: i64 = 0;
    for c in text.chars() {
        match c {
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => depth -= 1,
            _ => {}
        }
    }
    if let Some(c) = text.chars().find(|c| !c.is_ascii() && !c.is_alphanumeric()) {
        return (format!("`{c}` is not part of the expression syntax"), Some("the operators are + - * / (powers: `powi`, `powf`)".into()));
    }
    if depth != 0 {
        return ("unbalanced parentheses or brackets".into(), Some("every `(` and `[` needs its `)` and `]`".into()));
    }
    ("this text cannot be read as an expression".into(), None)
}

/// Where the lexer's problem is: the foreign character, or the first unmatched delimiter.
fn lexer_position(text: &str) -> Option<TextPos> {
    let at = |byte: usize| {
        let before = &text[..byte];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().unwrap_or("").chars().count();
        TextPos { line, column, len: 1 }
    };
    if let Some((i, _)) = text.char_indices().find(|(_, c)| !c.is_ascii() && !c.is_alphanumeric()) {
        return Some(at(i));
    }
    let mut stack = Vec::new();
    for (i, c) in text.char_indices() {
        match c {
            '(' | '[' | '{' => stack.push(i),
            // A closing delimiter pops its opener; one without an opener is the problem.
            ')' | ']' | '}' if stack.pop().is_none() => return Some(at(i)),
            _ => {}
        }
    }
    stack.first().map(|&i| at(i))
}

/// Lowering one expression. A part with an error lowers to an *error value* (a placeholder
/// scalar): the operations that take it report nothing more, since whatever they would say
/// (`this operator does not apply to a 3-vector and a scalar`) is about the placeholder, not the
/// text. [`Lowering::faults`] counts the errors and the silent error values, so that an
/// operation can tell whether one of its operands is one.
struct Lowering<'a> {
    graph: &'a mut Graph,
    scope: &'a mut dyn Scope,
    errors: Vec<ExprError>,
    /// Uses of names whose declaration failed ([`Scope::failed`]): error values without a
    /// message here.
    silent: usize,
}

/// The closest of `candidates` to `name`, if it is close enough to be a likely typo.
pub fn did_you_mean(name: &str, candidates: &[String]) -> Option<String> {
    let mut best: Option<(usize, &String)> = None;
    for c in candidates {
        let d = edit_distance(name, c);
        if d <= (name.len().max(2) / 3).max(1) && d < name.chars().count() && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c.clone())
}

fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    // Optimal string alignment: insertions, deletions, substitutions and transpositions of
    // adjacent characters (`slto` is one edit from `slot`).
    let (n, m) = (a.len(), b.len());
    let mut d = vec![vec![0usize; m + 1]; n + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, cell) in d[0].iter_mut().enumerate() {
        *cell = j;
    }
    for i in 1..=n {
        for j in 1..=m {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            d[i][j] = (d[i - 1][j] + 1).min(d[i][j - 1] + 1).min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d[i][j] = d[i][j].min(d[i - 2][j - 2] + 1);
            }
        }
    }
    d[n][m]
}

impl Lowering<'_> {
    /// Reports an error; returns the error value.
    fn error(&mut self, span: Span, message: impl Into<String>, hint: Option<String>) -> Value {
        self.errors.push(ExprError { message: message.into(), hint, pos: pos_of(span) });
        Value::Scalar(self.graph.zero())
    }

    /// Errors and error values so far.
    fn faults(&self) -> usize {
        self.errors.len() + self.silent
    }

    /// An operation does not apply to the types of its operands: an error, unless an operand
    /// is an error value (a fault since `before`, when the operands were not yet lowered), whose
    /// type says nothing about the text.
    fn type_error(&mut self, before: usize, span: Span, message: impl Into<String>, hint: Option<String>) -> Value {
        if self.faults() > before {
            Value::Scalar(self.graph.zero())
        } else {
            self.error(span, message, hint)
        }
    }

    fn scalar(&mut self, e: &Expr) -> Option<NodeId> {
        let before = self.faults();
        match self.lower(e) {
            Value::Scalar(s) => Some(s),
            other => {
                self.type_error(before, e.span(), format!("expected a scalar, found {}", other.describe()), None);
                None
            }
        }
    }

    fn lower(&mut self, e: &Expr) -> Value {
        match e {
            Expr::Paren(p) => self.lower(&p.expr),
            Expr::Group(g) => self.lower(&g.expr),
            Expr::Lit(l) => match &l.lit {
                Lit::Int(i) => match i.base10_parse::<f64>() {
                    Ok(v) if i.suffix().is_empty() || i.suffix() == "f64" => Value::Scalar(self.graph.constant(v)),
                    _ => self.error(l.span(), "number out of range or with an unsupported suffix", None),
                },
                Lit::Float(f) => match f.base10_parse::<f64>() {
                    Ok(v) if v.is_finite() => Value::Scalar(self.graph.constant(v)),
                    _ => self.error(l.span(), "number out of range", None),
                },
                _ => self.error(l.span(), "only numbers are allowed here", None),
            },
            Expr::Path(p) => {
                let Some(ident) = p.path.get_ident() else {
                    return self.error(p.span(), "expected a plain name", Some("paths like `a::b` are not part of the model language".into()));
                };
                let name = ident.to_string();
                match name.as_str() {
                    "PI" => return Value::Scalar(self.graph.constant(std::f64::consts::PI)),
                    "E" => return Value::Scalar(self.graph.constant(std::f64::consts::E)),
                    _ => {}
                }
                match self.scope.lookup(&name, self.graph) {
                    Some(v) => v,
                    None if self.scope.failed(&name) => {
                        self.silent += 1;
                        Value::Scalar(self.graph.zero())
                    }
                    None => {
                        let hint = did_you_mean(&name, &self.scope.names()).map(|c| format!("did you mean `{c}`?"));
                        self.error(ident.span(), format!("unknown name `{name}`"), hint)
                    }
                }
            }
            Expr::Unary(u) => match u.op {
                UnOp::Neg(_) => {
                    let v = self.lower(&u.expr);
                    self.map(v, |g, x| g.neg(x))
                }
                _ => self.error(u.span(), "unsupported unary operator", Some("only `-x` is allowed".into())),
            },
            Expr::Binary(b) => self.binary(b),
            Expr::Array(a) => {
                let before = self.faults();
                let items: Vec<Value> = a.elems.iter().map(|x| self.lower(x)).collect();
                if items.iter().all(|v| matches!(v, Value::Scalar(_))) {
                    Value::Vector(items.iter().map(|v| if let Value::Scalar(s) = v { *s } else { unreachable!() }).collect())
                } else if items.iter().all(|v| matches!(v, Value::Vector(_))) {
                    let rows: Vec<Vec<NodeId>> = items.into_iter().map(|v| if let Value::Vector(r) = v { r } else { unreachable!() }).collect();
                    if rows.iter().any(|r| r.len() != rows[0].len()) {
                        return self.error(a.span(), "matrix rows have different lengths", None);
                    }
                    Value::Matrix(rows)
                } else {
                    self.type_error(before, a.span(), "an array holds either scalars (a vector) or vectors of one length (a matrix)", None)
                }
            }
            Expr::Index(ix) => {
                let before = self.faults();
                let v = self.lower(&ix.expr);
                let idx = match &*ix.index {
                    Expr::Lit(syn::ExprLit { lit: Lit::Int(i), .. }) => i.base10_parse::<usize>().ok(),
                    _ => None,
                };
                let Some(idx) = idx else {
                    return self.error(ix.index.span(), "an index must be a non-negative whole number", None);
                };
                match v {
                    Value::Vector(items) if idx < items.len() => Value::Scalar(items[idx]),
                    Value::Vector(items) => self.error(ix.index.span(), format!("index {idx} out of range for a {}-vector", items.len()), None),
                    other => self.type_error(before, ix.expr.span(), format!("only vectors can be indexed, this is {}", other.describe()), None),
                }
            }
            Expr::Call(c) => {
                let name = match &*c.func {
                    Expr::Path(p) => p.path.get_ident().map(|i| (i.to_string(), i.span())),
                    _ => None,
                };
                let Some((name, span)) = name else {
                    return self.error(c.func.span(), "expected a function name", None);
                };
                let args: Vec<&Expr> = c.args.iter().collect();
                self.call(&name, span, &args, c.span())
            }
            Expr::MethodCall(m) => {
                if m.turbofish.is_some() {
                    return self.error(m.span(), "type arguments are not part of the model language", None);
                }
                let mut args: Vec<&Expr> = vec![&m.receiver];
                args.extend(m.args.iter());
                self.call(&m.method.to_string(), m.method.span(), &args, m.span())
            }
            other => self.error(other.span(), "this is not part of the model language", Some("use numbers, names, + - * /, function calls, [vectors] and v[i]".into())),
        }
    }

    fn map(&mut self, v: Value, f: impl Fn(&mut Graph, NodeId) -> NodeId) -> Value {
        match v {
            Value::Scalar(s) => Value::Scalar(f(self.graph, s)),
            Value::Vector(items) => Value::Vector(items.into_iter().map(|x| f(self.graph, x)).collect()),
            Value::Matrix(rows) => Value::Matrix(rows.into_iter().map(|r| r.into_iter().map(|x| f(self.graph, x)).collect()).collect()),
        }
    }

    fn binary(&mut self, b: &syn::ExprBinary) -> Value {
        let op_span = b.op.span();
        let before = self.faults();
        let (l, r) = (self.lower(&b.left), self.lower(&b.right));
        let g = &mut *self.graph;
        match (&b.op, l, r) {
            (BinOp::Add(_), Value::Scalar(x), Value::Scalar(y)) => Value::Scalar(g.add(x, y)),
            (BinOp::Sub(_), Value::Scalar(x), Value::Scalar(y)) => Value::Scalar(g.sub(x, y)),
            (BinOp::Mul(_), Value::Scalar(x), Value::Scalar(y)) => Value::Scalar(g.mul(x, y)),
            (BinOp::Div(_), Value::Scalar(x), Value::Scalar(y)) => Value::Scalar(g.div(x, y)),
            (BinOp::Add(_) | BinOp::Sub(_), Value::Vector(x), Value::Vector(y)) => {
                if x.len() != y.len() {
                    return self.error(op_span, format!("cannot add a {}-vector and a {}-vector", x.len(), y.len()), None);
                }
                let add = matches!(b.op, BinOp::Add(_));
                Value::Vector(x.iter().zip(&y).map(|(&a, &c)| if add { g.add(a, c) } else { g.sub(a, c) }).collect())
            }
            (BinOp::Mul(_), Value::Scalar(s), Value::Vector(v)) | (BinOp::Mul(_), Value::Vector(v), Value::Scalar(s)) => {
                Value::Vector(v.into_iter().map(|x| g.mul(s, x)).collect())
            }
            (BinOp::Div(_), Value::Vector(v), Value::Scalar(s)) => Value::Vector(v.into_iter().map(|x| g.div(x, s)).collect()),
            (BinOp::BitXor(_), _, _) => self.error(op_span, "`^` is not a power in Rust syntax (it is bitwise XOR)", Some("write `base.powi(n)` for a whole-number power n (e.g. `x.powi(2)`), `base.powf(y)` otherwise".into())),
            (BinOp::Mul(_), Value::Vector(_), Value::Vector(_)) => self.error(op_span, "`*` of two vectors is not defined", Some("use `dot(a, b)` or `cross(a, b)`".into())),
            (BinOp::Add(_) | BinOp::Sub(_) | BinOp::Mul(_) | BinOp::Div(_), l, r) => {
                self.type_error(before, op_span, format!("this operator does not apply to {} and {}", l.describe(), r.describe()), None)
            }
            _ => self.error(op_span, "unsupported operator", Some("the operators are + - * / (powers: `powi`, `powf`)".into())),
        }
    }

    fn call(&mut self, name: &str, name_span: Span, args: &[&Expr], span: Span) -> Value {
        let arity = |n: usize, this: &mut Self| -> bool {
            if args.len() != n {
                this.error(span, format!("`{name}` takes {n} argument{}, found {}", if n == 1 { "" } else { "s" }, args.len()), None);
                false
            } else {
                true
            }
        };
        if let Some(f) = Func::from_name(name) {
            if !arity(1, self) {
                return Value::Scalar(self.graph.zero());
            }
            let Some(x) = self.scalar(args[0]) else { return Value::Scalar(self.graph.zero()) };
            return Value::Scalar(self.graph.call(f, x));
        }
        let f2 = match name {
            "atan2" => Some(Func2::Atan2),
            "powf" => Some(Func2::Powf),
            "min" => Some(Func2::Min),
            "max" => Some(Func2::Max),
            _ => None,
        };
        if let Some(f2) = f2 {
            if !arity(2, self) {
                return Value::Scalar(self.graph.zero());
            }
            let (Some(x), Some(y)) = (self.scalar(args[0]), self.scalar(args[1])) else { return Value::Scalar(self.graph.zero()) };
            return Value::Scalar(self.graph.call2(f2, x, y));
        }
        match name {
            "powi" => {
                if !arity(2, self) {
                    return Value::Scalar(self.graph.zero());
                }
                let Some(x) = self.scalar(args[0]) else { return Value::Scalar(self.graph.zero()) };
                match integer_literal(args[1]) {
                    Some(k) if k.abs() <= i64::from(MAX_POWI_EXPONENT) => Value::Scalar(self.graph.powi(x, k as i32)),
                    Some(k) => self.error(
                        args[1].span(),
                        format!("the exponent of `powi` is {k}, beyond ±{MAX_POWI_EXPONENT}"),
                        Some("a power that large over- or underflows f64 for every base but 0 and ±1".into()),
                    ),
                    None => self.error(args[1].span(), "the exponent of `powi` must be a whole number literal", Some("use `powf` for other exponents".into())),
                }
            }
            "dot" | "cross" => {
                if !arity(2, self) {
                    return Value::Scalar(self.graph.zero());
                }
                let before = self.faults();
                let (a, b) = (self.lower(args[0]), self.lower(args[1]));
                let (Value::Vector(a), Value::Vector(b)) = (a, b) else {
                    return self.type_error(before, span, format!("`{name}` takes two vectors"), None);
                };
                if name == "dot" {
                    if a.len() != b.len() {
                        return self.error(span, format!("`dot` of a {}-vector and a {}-vector", a.len(), b.len()), None);
                    }
                    let terms: Vec<NodeId> = a.iter().zip(&b).map(|(&x, &y)| self.graph.mul(x, y)).collect();
                    Value::Scalar(self.graph.sum(&terms))
                } else {
                    if a.len() != 3 || b.len() != 3 {
                        return self.error(span, "`cross` takes two 3-vectors", None);
                    }
                    let g = &mut *self.graph;
                    let mut c = |i: usize, j: usize| {
                        let p = g.mul(a[i], b[j]);
                        let m = g.mul(a[j], b[i]);
                        g.sub(p, m)
                    };
                    Value::Vector(vec![c(1, 2), c(2, 0), c(0, 1)])
                }
            }
            "norm" => {
                if !arity(1, self) {
                    return Value::Scalar(self.graph.zero());
                }
                let before = self.faults();
                match self.lower(args[0]) {
                    Value::Vector(v) => {
                        let sq: Vec<NodeId> = v.iter().map(|&x| self.graph.powi(x, 2)).collect();
                        let s = self.graph.sum(&sq);
                        Value::Scalar(self.graph.call(Func::Sqrt, s))
                    }
                    other => self.type_error(before, args[0].span(), format!("`norm` takes a vector, found {}", other.describe()), None),
                }
            }
            "diag" => {
                let mut d = Vec::with_capacity(args.len());
                for a in args {
                    match self.lower(a) {
                        Value::Scalar(s) => d.push(s),
                        Value::Vector(v) => d.extend(v),
                        other => {
                            return self.error(a.span(), format!("`diag` takes scalars, found {}", other.describe()), None);
                        }
                    }
                }
                let zero = self.graph.zero();
                let n = d.len();
                Value::Matrix((0..n).map(|i| (0..n).map(|j| if i == j { d[i] } else { zero }).collect()).collect())
            }
            "pow" => self.error(name_span, "unknown function `pow`", Some("write `x.powi(2)` for an integer power or `x.powf(y)` otherwise".into())),
            _ => {
                let known: Vec<String> = ["sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "ln", "sqrt", "abs", "powi", "powf", "min", "max", "dot", "cross", "norm", "diag"]
                    .iter()
                    .map(|s| s.to_string())
                    .collect();
                let hint = did_you_mean(name, &known).map(|c| format!("did you mean `{c}`?"));
                self.error(name_span, format!("unknown function `{name}`"), hint)
            }
        }
    }
}

/// A whole number literal, possibly negated and parenthesized; `i64` so that `-2147483648` and
/// larger magnitudes are read as what they are (and refused by their size, not their form). A
/// literal beyond `i64` is `i64::MAX` (refused the same way).
fn integer_literal(e: &Expr) -> Option<i64> {
    match e {
        Expr::Lit(syn::ExprLit { lit: Lit::Int(i), .. }) => Some(i.base10_parse::<i64>().unwrap_or(i64::MAX)),
        Expr::Unary(syn::ExprUnary { op: UnOp::Neg(_), expr, .. }) => integer_literal(expr).map(|k| k.saturating_neg()),
        Expr::Paren(p) => integer_literal(&p.expr),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::super::eval::Env;
    use super::super::graph::Var;
    use super::*;

    struct Xy;
    impl Scope for Xy {
        fn lookup(&mut self, name: &str, g: &mut Graph) -> Option<Value> {
            match name {
                "x" => Some(Value::Scalar(g.var(Var::Q(0)))),
                "y" => Some(Value::Scalar(g.var(Var::Q(1)))),
                "v" => Some(Value::Vector(vec![g.var(Var::Q(0)), g.var(Var::Q(1)), g.constant(2.0)])),
                _ => None,
            }
        }
        fn names(&self) -> Vec<String> {
            vec!["x".into(), "y".into(), "v".into()]
        }
    }

    fn value(text: &str) -> f64 {
        let mut g = Graph::new();
        match parse_expr(text, &mut g, &mut Xy).unwrap() {
            Value::Scalar(s) => g.eval(s, &Env { t: 0.0, q: &[0.3, -1.2], u: &[], p: &[], r: &[] }),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn both_call_forms_and_vectors() {
        let (x, y) = (0.3f64, -1.2f64);
        assert!((value("sin(x) + x.cos()") - (x.sin() + x.cos())).abs() < 1e-15);
        assert!((value("x.powi(3) - powi(y, -2)") - (x.powi(3) - y.powi(-2))).abs() < 1e-15);
        assert!((value("atan2(y, x) - y.atan2(x)")).abs() < 1e-15);
        assert!((value("norm(v) - (x*x + y*y + 4.0).sqrt()")).abs() < 1e-15);
        assert!((value("cross(v, [1, 0, 0])[1] - 2.0")).abs() < 1e-15);
        assert!((value("dot(v, v) - norm(v).powi(2)")).abs() < 1e-14);
        assert!((value("-PI / 2 + 2.0*E") - (-std::f64::consts::FRAC_PI_2 + 2.0 * std::f64::consts::E)).abs() < 1e-15);
    }

    #[test]
    fn errors_are_located_with_hints() {
        let mut g = Graph::new();
        let e = parse_expr("x ^ 2", &mut g, &mut Xy).unwrap_err();
        assert_eq!(e[0].pos, TextPos { line: 1, column: 2, len: 1 });
        assert!(e[0].hint.as_deref().unwrap().contains("powi"));
        let e = parse_expr("xx + sn(y) + z", &mut g, &mut Xy).unwrap_err();
        assert_eq!(e.len(), 3, "all errors together: {e:?}");
        assert_eq!(e[0].hint.as_deref(), Some("did you mean `x`?"));
        assert_eq!(e[1].hint.as_deref(), Some("did you mean `sin`?"));
        assert_eq!(e[1].pos.column, 5);
    }

    /// An unknown name is an error value: what takes it reports nothing more about its type.
    #[test]
    fn an_unknown_name_does_not_cascade_into_type_errors() {
        for text in ["dot(vv, v)", "v - vx", "norm(vv)", "vv[0] + x", "[vv, v]", "sin(vv) * v", "cross(v, vv)[2] - x"] {
            let mut g = Graph::new();
            let e = parse_expr(text, &mut g, &mut Xy).unwrap_err();
            assert_eq!(e.len(), 1, "{text}: {e:?}");
            assert!(e[0].message.starts_with("unknown name"), "{text}: {e:?}");
        }
        // A type error beside an unknown name is still reported.
        let mut g = Graph::new();
        let e = parse_expr("v + x + zz", &mut g, &mut Xy).unwrap_err();
        assert_eq!(e.len(), 2, "{e:?}");
        assert!(e[0].message.starts_with("this operator does not apply"), "{e:?}");
    }
}
