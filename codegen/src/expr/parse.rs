//! Model expressions (read by [`super::syntax`]) lowered into graph nodes.
//!
//! The language: numbers, `+ - * /`, unary `-`, parentheses, the functions of
//! [`Func`](super::node::Func) and [`Func2`](super::node::Func2) in both call and method form,
//! `powi`, `PI`, `E`, vector literals `[x, y, z]`, `dot`, `cross`, `norm`, indexing `v[0]`,
//! `diag(...)`, and the names of a [`Scope`]. The functions are lowered in `calls`.
//!
//! Lowering recurses only where the text nests (bounded by [`super::syntax::MAX_NESTING`]): a
//! sum's terms and a product's factors are lowered in a loop and combined by one call of
//! [`Graph::sum`] or [`Graph::product`], so a 100,000-term sum costs what its terms cost.

use std::ops::Range;

use super::graph::Graph;
use super::node::NodeId;
use super::suggest::did_you_mean;
use super::syntax::{self, Ast, Kind};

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
            Value::Matrix(r) => {
                format!("a {}×{} matrix", r.len(), r.first().map_or(0, |c| c.len()))
            }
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

/// The position of the bytes `span` of `text`.
fn pos_of(text: &str, span: &Range<usize>) -> TextPos {
    let start = span.start.min(text.len());
    let before = &text[..start];
    let line_start = before.rfind('\n').map_or(0, |k| k + 1);
    let line = before.matches('\n').count() + 1;
    let column = before[line_start..].chars().count();
    let end = span.end.clamp(start, text.len());
    let covered = &text[start..end];
    let len = if covered.contains('\n') { 1 } else { covered.chars().count().max(1) };
    TextPos { line, column, len }
}

/// Errors reported per expression; the rest are counted (as faults) but not listed, so that a
/// 100,000-term sum of unknown names says so in a bounded number of lines.
const MAX_ERRORS: usize = 50;

/// Parses and lowers `text`. All errors found are returned together.
pub fn parse_expr(
    text: &str,
    graph: &mut Graph,
    scope: &mut dyn Scope,
) -> Result<Value, Vec<ExprError>> {
    let ast = syntax::parse(text).map_err(|e| syntax_error(text, e))?;
    let mut l = Lowering { text, graph, scope, errors: Vec::new(), silent: 0, unlisted: 0 };
    let v = l.lower(&ast);
    if l.faults() == 0 {
        Ok(v)
    } else {
        Err(l.errors)
    }
}

fn syntax_error(text: &str, e: syntax::SyntaxError) -> Vec<ExprError> {
    let pos = if text.trim().is_empty() {
        TextPos { line: 1, column: 0, len: 1 }
    } else {
        pos_of(text, &e.span)
    };
    vec![ExprError { message: e.message, hint: e.hint, pos }]
}

const COMPARISON_HINT: &str = "write `a <= b` or `a >= b`, e.g. `dot(rho1, R1) <= 0`";

/// Parses a unilateral condition `a <= b` (or `>=`, `<`, `>`) into `g` with `g ≥ 0` while the
/// condition holds: `b − a` for `a <= b`, `a − b` for `a >= b`.
pub fn parse_condition(
    text: &str,
    graph: &mut Graph,
    scope: &mut dyn Scope,
) -> Result<NodeId, Vec<ExprError>> {
    let ast = syntax::parse(text).map_err(|e| syntax_error(text, e))?;
    let Kind::Binary { op, op_span, lhs, rhs } = &ast.kind else {
        return Err(vec![ExprError {
            message: "a condition is a comparison".into(),
            hint: Some(COMPARISON_HINT.into()),
            pos: pos_of(text, &ast.span),
        }]);
    };
    let less = match *op {
        "<=" | "<" => true,
        ">=" | ">" => false,
        _ => {
            return Err(vec![ExprError {
                message: "a condition is a comparison".into(),
                hint: Some(COMPARISON_HINT.into()),
                pos: pos_of(text, op_span),
            }])
        }
    };
    let mut l = Lowering { text, graph, scope, errors: Vec::new(), silent: 0, unlisted: 0 };
    let (lhs, rhs) = (l.scalar(lhs), l.scalar(rhs));
    if l.faults() > 0 {
        return Err(l.errors);
    }
    let (lhs, rhs) = (lhs.expect("no errors"), rhs.expect("no errors"));
    Ok(if less { l.graph.sub(rhs, lhs) } else { l.graph.sub(lhs, rhs) })
}

/// Lowering one expression. A part with an error lowers to an *error value* (a placeholder
/// scalar): the operations that take it report nothing more, since whatever they would say
/// (`this operator does not apply to a 3-vector and a scalar`) is about the placeholder, not the
/// text. [`Lowering::faults`] counts the errors and the silent error values, so that an
/// operation can tell whether one of its operands is one.
pub(crate) struct Lowering<'a> {
    text: &'a str,
    pub(crate) graph: &'a mut Graph,
    scope: &'a mut dyn Scope,
    errors: Vec<ExprError>,
    /// Uses of names whose declaration failed ([`Scope::failed`]): error values without a
    /// message here.
    silent: usize,
    /// Errors beyond [`MAX_ERRORS`], counted but not listed.
    unlisted: usize,
}

impl Lowering<'_> {
    /// Reports an error at the bytes `span`; returns the error value.
    pub(crate) fn error(
        &mut self,
        span: &Range<usize>,
        message: impl Into<String>,
        hint: Option<String>,
    ) -> Value {
        if self.errors.len() < MAX_ERRORS {
            let pos = pos_of(self.text, span);
            self.errors.push(ExprError { message: message.into(), hint, pos });
        } else {
            self.unlisted += 1;
        }
        Value::Scalar(self.graph.zero())
    }

    /// Errors and error values so far.
    pub(crate) fn faults(&self) -> usize {
        self.errors.len() + self.unlisted + self.silent
    }

    /// An operation does not apply to the types of its operands: an error, unless an operand
    /// is an error value (a fault since `before`, when the operands were not yet lowered), whose
    /// type says nothing about the text.
    pub(crate) fn type_error(
        &mut self,
        before: usize,
        span: &Range<usize>,
        message: impl Into<String>,
        hint: Option<String>,
    ) -> Value {
        if self.faults() > before {
            Value::Scalar(self.graph.zero())
        } else {
            self.error(span, message, hint)
        }
    }

    pub(crate) fn scalar(&mut self, e: &Ast) -> Option<NodeId> {
        let before = self.faults();
        match self.lower(e) {
            Value::Scalar(s) => Some(s),
            other => {
                self.type_error(
                    before,
                    &e.span,
                    format!("expected a scalar, found {}", other.describe()),
                    None,
                );
                None
            }
        }
    }

    pub(crate) fn lower(&mut self, e: &Ast) -> Value {
        match &e.kind {
            Kind::Paren(x) => self.lower(x),
            Kind::Number { digits, int, suffix } => {
                let value = digits.parse::<f64>().ok().filter(|v| v.is_finite());
                match value {
                    Some(v) if suffix.is_empty() || suffix == "f64" => {
                        Value::Scalar(self.graph.constant(v))
                    }
                    _ if *int => self.error(
                        &e.span,
                        "number out of range or with an unsupported suffix",
                        None,
                    ),
                    Some(_) => self.error(
                        &e.span,
                        "number with an unsupported suffix",
                        Some("numbers are f64; write `1.5` or `1.5f64`".into()),
                    ),
                    None => self.error(&e.span, "number out of range", None),
                }
            }
            Kind::Name(name) => {
                match name.as_str() {
                    "PI" => return Value::Scalar(self.graph.constant(std::f64::consts::PI)),
                    "E" => return Value::Scalar(self.graph.constant(std::f64::consts::E)),
                    _ => {}
                }
                match self.scope.lookup(name, self.graph) {
                    Some(v) => v,
                    None if self.scope.failed(name) => {
                        self.silent += 1;
                        Value::Scalar(self.graph.zero())
                    }
                    None => {
                        let hint = did_you_mean(name, &self.scope.names())
                            .map(|c| format!("did you mean `{c}`?"));
                        self.error(&e.span, format!("unknown name `{name}`"), hint)
                    }
                }
            }
            Kind::Neg(x) => {
                let v = self.lower(x);
                self.map(v, |g, x| g.neg(x))
            }
            Kind::OtherUnary(_) => self.error(
                &e.span,
                "unsupported unary operator",
                Some("only `-x` is allowed".into()),
            ),
            Kind::Sum(terms) => self.sum(terms),
            Kind::Product(factors) => self.product(factors),
            Kind::Binary { op, op_span, lhs, rhs } => {
                // Lowered for their own errors; the operator is refused whatever they are.
                self.lower(lhs);
                self.lower(rhs);
                if *op == "^" {
                    self.error(op_span, "`^` is not a power in Rust syntax (it is bitwise XOR)", Some("write `base.powi(n)` for a whole-number power n (e.g. `x.powi(2)`), `base.powf(y)` otherwise".into()))
                } else {
                    self.error(
                        op_span,
                        "unsupported operator",
                        Some("the operators are + - * / (powers: `powi`, `powf`)".into()),
                    )
                }
            }
            Kind::Array(elems) => {
                let before = self.faults();
                let items: Vec<Value> = elems.iter().map(|x| self.lower(x)).collect();
                if items.iter().all(|v| matches!(v, Value::Scalar(_))) {
                    Value::Vector(
                        items
                            .iter()
                            .map(|v| if let Value::Scalar(s) = v { *s } else { unreachable!() })
                            .collect(),
                    )
                } else if items.iter().all(|v| matches!(v, Value::Vector(_))) {
                    let rows: Vec<Vec<NodeId>> = items
                        .into_iter()
                        .map(|v| if let Value::Vector(r) = v { r } else { unreachable!() })
                        .collect();
                    if rows.iter().any(|r| r.len() != rows[0].len()) {
                        return self.error(&e.span, "matrix rows have different lengths", None);
                    }
                    Value::Matrix(rows)
                } else {
                    self.type_error(before, &e.span, "an array holds either scalars (a vector) or vectors of one length (a matrix)", None)
                }
            }
            Kind::Index { base, index } => {
                let before = self.faults();
                let v = self.lower(base);
                let idx = match &index.kind {
                    Kind::Number { digits, int: true, suffix }
                        if suffix.is_empty() || suffix == "usize" =>
                    {
                        digits.parse::<usize>().ok()
                    }
                    _ => None,
                };
                let Some(idx) = idx else {
                    return self.error(
                        &index.span,
                        "an index must be a non-negative whole number",
                        None,
                    );
                };
                match v {
                    Value::Vector(items) if idx < items.len() => Value::Scalar(items[idx]),
                    Value::Vector(items) => self.error(
                        &index.span,
                        format!("index {idx} out of range for a {}-vector", items.len()),
                        None,
                    ),
                    other => self.type_error(
                        before,
                        &base.span,
                        format!("only vectors can be indexed, this is {}", other.describe()),
                        None,
                    ),
                }
            }
            Kind::Call { name, name_span, args } => {
                let args: Vec<&Ast> = args.iter().collect();
                self.call(name, name_span, &args, &e.span)
            }
            Kind::Method { receiver, name, name_span, args } => {
                let mut all: Vec<&Ast> = vec![receiver];
                all.extend(args.iter());
                self.call(name, name_span, &all, &e.span)
            }
        }
    }

    fn map(&mut self, v: Value, f: impl Fn(&mut Graph, NodeId) -> NodeId) -> Value {
        match v {
            Value::Scalar(s) => Value::Scalar(f(self.graph, s)),
            Value::Vector(items) => {
                Value::Vector(items.into_iter().map(|x| f(self.graph, x)).collect())
            }
            Value::Matrix(rows) => Value::Matrix(
                rows.into_iter()
                    .map(|r| r.into_iter().map(|x| f(self.graph, x)).collect())
                    .collect(),
            ),
        }
    }

    /// `a ± b ± …`: scalars, or vectors of one length, summed by one [`Graph::sum`] (per
    /// component), so that the cost is linear in the number of terms.
    fn sum(&mut self, terms: &[(bool, Range<usize>, Ast)]) -> Value {
        let before = self.faults();
        let mut first = true;
        // The terms so far: of a scalar, or per component of a vector.
        let mut acc: Option<Vec<Vec<NodeId>>> = None;
        let mut vector = false;
        let mut failed = false;
        for (minus, op_span, t) in terms {
            let v = self.lower(t);
            if failed {
                continue;
            }
            let parts = match v {
                Value::Scalar(s) if first || !vector => {
                    vector = false;
                    vec![s]
                }
                Value::Vector(xs) if first || vector => {
                    vector = true;
                    xs
                }
                other if first => {
                    self.type_error(
                        before,
                        &terms[1].1,
                        format!("this operator does not apply to {}", other.describe()),
                        None,
                    );
                    failed = true;
                    continue;
                }
                other => {
                    let so_far = if vector {
                        format!("a {}-vector", acc.as_ref().map_or(0, Vec::len))
                    } else {
                        "a scalar".into()
                    };
                    self.type_error(
                        before,
                        op_span,
                        format!(
                            "this operator does not apply to {so_far} and {}",
                            other.describe()
                        ),
                        None,
                    );
                    failed = true;
                    continue;
                }
            };
            let parts: Vec<NodeId> =
                if *minus { parts.into_iter().map(|x| self.graph.neg(x)).collect() } else { parts };
            match &mut acc {
                None => acc = Some(parts.into_iter().map(|x| vec![x]).collect()),
                Some(cols) if cols.len() == parts.len() => {
                    cols.iter_mut().zip(parts).for_each(|(c, x)| c.push(x))
                }
                Some(cols) => {
                    let n = cols.len();
                    self.error(
                        op_span,
                        format!("cannot add a {n}-vector and a {}-vector", parts.len()),
                        None,
                    );
                    failed = true;
                }
            }
            first = false;
        }
        if failed {
            return Value::Scalar(self.graph.zero());
        }
        let sums: Vec<NodeId> =
            acc.expect("two or more terms").iter().map(|c| self.graph.sum(c)).collect();
        if vector {
            Value::Vector(sums)
        } else {
            Value::Scalar(sums[0])
        }
    }

    /// `a * / b * / …`: a scalar product (one [`Graph::product`] call), or a vector scaled by
    /// it (the vector's components times the product of the scalars).
    fn product(&mut self, factors: &[(bool, Range<usize>, Ast)]) -> Value {
        let before = self.faults();
        let mut scalars: Vec<NodeId> = Vec::new();
        let mut vector: Option<Vec<NodeId>> = None;
        let mut failed = false;
        for (k, (divide, op_span, f)) in factors.iter().enumerate() {
            let v = self.lower(f);
            if failed {
                continue;
            }
            match (v, *divide) {
                (Value::Matrix(m), _) if k == 0 => {
                    let m = Value::Matrix(m).describe();
                    self.type_error(
                        before,
                        &factors[1].1,
                        format!("this operator does not apply to {m}"),
                        None,
                    );
                    failed = true;
                }
                (Value::Scalar(s), false) => scalars.push(s),
                (Value::Scalar(s), true) => {
                    let inv = self.graph.powi(s, -1);
                    scalars.push(inv);
                }
                (Value::Vector(xs), false) if vector.is_none() => vector = Some(xs),
                (Value::Vector(_), false) => {
                    self.type_error(
                        before,
                        op_span,
                        "`*` of two vectors is not defined",
                        Some("use `dot(a, b)` or `cross(a, b)`".into()),
                    );
                    failed = true;
                }
                (other, _) => {
                    let so_far = match &vector {
                        Some(xs) => format!("a {}-vector", xs.len()),
                        None => "a scalar".into(),
                    };
                    self.type_error(
                        before,
                        op_span,
                        format!(
                            "this operator does not apply to {so_far} and {}",
                            other.describe()
                        ),
                        None,
                    );
                    failed = true;
                }
            }
        }
        if failed {
            return Value::Scalar(self.graph.zero());
        }
        let s = self.graph.product(&scalars);
        match vector {
            None => Value::Scalar(s),
            Some(xs) => Value::Vector(xs.into_iter().map(|x| self.graph.mul(s, x)).collect()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::eval::Env;
    use super::super::node::Var;
    use super::*;

    struct Xy;
    impl Scope for Xy {
        fn lookup(&mut self, name: &str, g: &mut Graph) -> Option<Value> {
            match name {
                "x" => Some(Value::Scalar(g.var(Var::Q(0)))),
                "y" => Some(Value::Scalar(g.var(Var::Q(1)))),
                "v" => {
                    Some(Value::Vector(vec![g.var(Var::Q(0)), g.var(Var::Q(1)), g.constant(2.0)]))
                }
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
        assert!(
            (value("-PI / 2 + 2.0*E") - (-std::f64::consts::FRAC_PI_2 + 2.0 * std::f64::consts::E))
                .abs()
                < 1e-15
        );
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
        for text in [
            "dot(vv, v)",
            "v - vx",
            "norm(vv)",
            "vv[0] + x",
            "[vv, v]",
            "sin(vv) * v",
            "cross(v, vv)[2] - x",
        ] {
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
