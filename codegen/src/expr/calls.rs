//! The functions of the model language lowered into graph nodes: the calls of [`Func`] and
//! [`Func2`] (in call and method form), `powi`, `dot`, `cross`, `norm` and `diag`.

use std::ops::Range;

use super::node::{Func, Func2, NodeId, MAX_POWI_EXPONENT};
use super::parse::{Lowering, Value};
use super::suggest::did_you_mean;
use super::syntax::{Ast, Kind};

impl Lowering<'_> {
    /// The call of `name` on `args` (the receiver first, in method form).
    pub(crate) fn call(
        &mut self,
        name: &str,
        name_span: &Range<usize>,
        args: &[&Ast],
        span: &Range<usize>,
    ) -> Value {
        let arity = |n: usize, this: &mut Self| -> bool {
            if args.len() != n {
                this.error(
                    span,
                    format!(
                        "`{name}` takes {n} argument{}, found {}",
                        if n == 1 { "" } else { "s" },
                        args.len()
                    ),
                    None,
                );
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
            let (Some(x), Some(y)) = (self.scalar(args[0]), self.scalar(args[1])) else {
                return Value::Scalar(self.graph.zero());
            };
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
                        &args[1].span,
                        format!("the exponent of `powi` is {k}, beyond ±{MAX_POWI_EXPONENT}"),
                        Some("a power that large over- or underflows f64 for every base but 0 and ±1".into()),
                    ),
                    None => self.error(&args[1].span, "the exponent of `powi` must be a whole number literal", Some("use `powf` for other exponents".into())),
                }
            }
            "dot" | "cross" => {
                if !arity(2, self) {
                    return Value::Scalar(self.graph.zero());
                }
                let before = self.faults();
                let (a, b) = (self.lower(args[0]), self.lower(args[1]));
                let (Value::Vector(a), Value::Vector(b)) = (a, b) else {
                    return self.type_error(
                        before,
                        span,
                        format!("`{name}` takes two vectors"),
                        None,
                    );
                };
                if name == "dot" {
                    if a.len() != b.len() {
                        return self.error(
                            span,
                            format!("`dot` of a {}-vector and a {}-vector", a.len(), b.len()),
                            None,
                        );
                    }
                    let terms: Vec<NodeId> =
                        a.iter().zip(&b).map(|(&x, &y)| self.graph.mul(x, y)).collect();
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
                    other => self.type_error(
                        before,
                        &args[0].span,
                        format!("`norm` takes a vector, found {}", other.describe()),
                        None,
                    ),
                }
            }
            "diag" => {
                let mut d = Vec::with_capacity(args.len());
                for a in args {
                    match self.lower(a) {
                        Value::Scalar(s) => d.push(s),
                        Value::Vector(v) => d.extend(v),
                        other => {
                            return self.error(
                                &a.span,
                                format!("`diag` takes scalars, found {}", other.describe()),
                                None,
                            );
                        }
                    }
                }
                let zero = self.graph.zero();
                let n = d.len();
                Value::Matrix(
                    (0..n)
                        .map(|i| (0..n).map(|j| if i == j { d[i] } else { zero }).collect())
                        .collect(),
                )
            }
            "pow" => self.error(
                name_span,
                "unknown function `pow`",
                Some("write `x.powi(2)` for an integer power or `x.powf(y)` otherwise".into()),
            ),
            _ => {
                let known: Vec<String> = [
                    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
                    "exp", "ln", "sqrt", "abs", "powi", "powf", "min", "max", "dot", "cross",
                    "norm", "diag",
                ]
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
fn integer_literal(e: &Ast) -> Option<i64> {
    match &e.kind {
        Kind::Number { digits, int: true, suffix } if suffix.is_empty() || suffix == "i32" => {
            Some(digits.parse::<i64>().unwrap_or(i64::MAX))
        }
        Kind::Neg(x) => integer_literal(x).map(|k| k.saturating_neg()),
        Kind::Paren(x) => integer_literal(x),
        _ => None,
    }
}
