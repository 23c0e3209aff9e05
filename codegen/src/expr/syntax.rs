//! The model language's syntax: text into a tree ([`Ast`]), by a small recursive-descent parser.
//!
//! Why not `syn`: its tree nests one level per binary operator, so a flat sum of 14,000 terms
//! (a generated model file's 60 KB line) is a tree 14,000 deep that overflows the stack when it
//! is parsed, lowered or dropped. Here a sum is one node holding its terms and a product one
//! node holding its factors, read by loops; recursion happens only where the text nests
//! (parentheses, brackets, calls, method calls, indexing, unary minus), and that is bounded by
//! [`MAX_NESTING`] with a located error. Nothing here recurses deeper than a small multiple of
//! that bound, whatever the length of the text.
//!
//! The syntax is Rust's expression syntax restricted to what models use: numbers, names,
//! `+ - * /`, unary `-`, parentheses, calls `f(a, b)`, method calls `a.f(b)`, vector literals
//! `[a, b]`, indexing `v[0]`, and the comparisons of conditions. Other Rust operators are read
//! so that lowering can say what they are (`^` is not a power).

use std::ops::Range;

pub use crate::limits::MAX_NESTING;

/// An expression and the bytes of the text it was read from.
#[derive(Clone, Debug)]
pub struct Ast {
    pub kind: Kind,
    pub span: Range<usize>,
    /// Levels of nesting ([`MAX_NESTING`]): 0 for a number or a name.
    pub depth: usize,
}

#[derive(Clone, Debug)]
pub enum Kind {
    /// A number literal; `int` when it has neither a fraction nor an exponent. `digits` has
    /// no `_` separators; `suffix` is what follows the number (`f64` in `1.0f64`).
    Number {
        digits: String,
        int: bool,
        suffix: String,
    },
    Name(String),
    Neg(Box<Ast>),
    /// A unary operator other than `-` (`!x`): read to be refused by name.
    OtherUnary(Box<Ast>),
    /// `a ± b ± …`: `(minus, span of the operator, term)`; the first term has no operator.
    Sum(Vec<(bool, Range<usize>, Ast)>),
    /// `a * / b * / …`: `(divide, span of the operator, factor)`; the first has no operator.
    Product(Vec<(bool, Range<usize>, Ast)>),
    /// A binary operator other than `+ - * /` (comparisons, `^`, `%`, `&&`, …).
    Binary {
        op: &'static str,
        op_span: Range<usize>,
        lhs: Box<Ast>,
        rhs: Box<Ast>,
    },
    Paren(Box<Ast>),
    Array(Vec<Ast>),
    Index {
        base: Box<Ast>,
        index: Box<Ast>,
    },
    /// `name(args)`.
    Call {
        name: String,
        name_span: Range<usize>,
        args: Vec<Ast>,
    },
    /// `receiver.name(args)`.
    Method {
        receiver: Box<Ast>,
        name: String,
        name_span: Range<usize>,
        args: Vec<Ast>,
    },
}

/// A syntax error: what, where (bytes of the text), and a hint.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntaxError {
    pub message: String,
    pub hint: Option<String>,
    pub span: Range<usize>,
}

/// A node of `kind`, its depth counted from its children; beyond [`MAX_NESTING`] an error at
/// `at` (the token that opens the level), or at the node's start.
fn node(kind: Kind, span: Range<usize>, at: Option<Range<usize>>) -> Result<Ast, SyntaxError> {
    let max = |xs: &mut dyn Iterator<Item = &Ast>| xs.map(|x| x.depth).max().unwrap_or(0);
    let depth = match &kind {
        Kind::Number { .. } | Kind::Name(_) => 0,
        Kind::Neg(x) | Kind::OtherUnary(x) | Kind::Paren(x) => 1 + x.depth,
        Kind::Sum(ts) | Kind::Product(ts) => max(&mut ts.iter().map(|t| &t.2)),
        Kind::Binary { lhs, rhs, .. } => lhs.depth.max(rhs.depth),
        Kind::Array(xs) | Kind::Call { args: xs, .. } => 1 + max(&mut xs.iter()),
        Kind::Index { base, index } => 1 + base.depth.max(index.depth),
        Kind::Method { receiver, args, .. } => 1 + receiver.depth.max(max(&mut args.iter())),
    };
    if depth > MAX_NESTING {
        return error(at.unwrap_or(span.start..span.start + 1), too_deep(), Some(TOO_DEEP_HINT));
    }
    Ok(Ast { kind, span, depth })
}

fn too_deep() -> String {
    format!("expression nested deeper than {MAX_NESTING} levels")
}

const TOO_DEEP_HINT: &str = "name an inner part in [definitions] and use its name here";

fn error<T>(
    span: Range<usize>,
    message: impl Into<String>,
    hint: Option<&str>,
) -> Result<T, SyntaxError> {
    Err(SyntaxError { message: message.into(), hint: hint.map(str::to_string), span })
}

const NOT_IN_LANGUAGE: &str = "use numbers, names, + - * /, function calls, [vectors] and v[i]";

/// Reads `text` as one expression.
pub fn parse(text: &str) -> Result<Ast, SyntaxError> {
    let tokens = lex(text)?;
    check_balance(&tokens)?;
    let mut p = Parser { tokens: &tokens, at: 0, depth: 0, end: text.len() };
    if tokens.is_empty() {
        return error(
            0..0,
            "expression syntax: unexpected end of input, expected an expression",
            None,
        );
    }
    let e = p.expr()?;
    match p.peek() {
        None => Ok(e),
        Some(t) => error(
            t.span.clone(),
            format!("expression syntax: unexpected `{}` after a complete expression", t.text(text)),
            None,
        ),
    }
}

// ---- tokens -------------------------------------------------------------------------------

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Number { digits: String, int: bool, suffix: String },
    Ident(String),
    Punct(&'static str),
}

#[derive(Clone, Debug)]
struct Token {
    tok: Tok,
    span: Range<usize>,
}

impl Token {
    fn text<'t>(&self, text: &'t str) -> &'t str {
        &text[self.span.clone()]
    }
    fn is(&self, p: &str) -> bool {
        matches!(&self.tok, Tok::Punct(q) if *q == p)
    }
}

/// Punctuation, longest first so that `<=` is not read as `<` then `=`.
const PUNCT: [&str; 33] = [
    "::", "<=", ">=", "==", "!=", "&&", "||", "<<", ">>", "..", "+", "-", "*", "/", "%", "^", "&",
    "|", "!", "<", ">", "=", "(", ")", "[", "]", "{", "}", ",", ".", ";", ":", "?",
];

fn lex(text: &str) -> Result<Vec<Token>, SyntaxError> {
    let bytes = text.as_bytes();
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let c = text[i..].chars().next().expect("i is on a char boundary");
        let start = i;
        if c.is_whitespace() {
            i += c.len_utf8();
        } else if text[i..].starts_with("//") {
            i = text[i..].find('\n').map_or(text.len(), |k| i + k);
        } else if text[i..].starts_with("/*") {
            // Block comments nest, as in Rust.
            let mut depth = 0usize;
            loop {
                if text[i..].starts_with("/*") {
                    depth += 1;
                    i += 2;
                } else if text[i..].starts_with("*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else if i >= text.len() {
                    return error(
                        start..start + 2,
                        "this comment is not closed",
                        Some("a `/*` needs its `*/`"),
                    );
                } else {
                    i += text[i..].chars().next().map_or(1, char::len_utf8);
                }
            }
        } else if c.is_ascii_digit() {
            let (tok, end) = number(text, i);
            tokens.push(Token { tok, span: start..end });
            i = end;
        } else if c == '_' || unicode_ident::is_xid_start(c) {
            let end = text[i..]
                .char_indices()
                .find(|&(_, d)| !unicode_ident::is_xid_continue(d))
                .map_or(text.len(), |(k, _)| i + k);
            tokens.push(Token { tok: Tok::Ident(text[i..end].to_string()), span: start..end });
            i = end;
        } else if let Some(p) = PUNCT.iter().find(|p| bytes[i..].starts_with(p.as_bytes())) {
            tokens.push(Token { tok: Tok::Punct(p), span: start..start + p.len() });
            i += p.len();
        } else {
            return error(
                start..start + c.len_utf8(),
                format!("`{c}` is not part of the expression syntax"),
                Some("the operators are + - * / (powers: `powi`, `powf`)"),
            );
        }
    }
    Ok(tokens)
}

/// A number at byte `i` (a digit), as Rust reads it: digits and `_`, a fraction only when the
/// `.` is followed by a digit or by nothing that could start a name or a method call (`1.sin()`
/// is `1` then `.sin()`), an exponent, then a suffix.
fn number(text: &str, i: usize) -> (Tok, usize) {
    let b = text.as_bytes();
    let digits_from = |mut k: usize| {
        while k < b.len() && (b[k].is_ascii_digit() || b[k] == b'_') {
            k += 1;
        }
        k
    };
    let mut k = digits_from(i);
    let mut int = true;
    if k < b.len() && b[k] == b'.' {
        let next = text[k + 1..].chars().next();
        if next.is_some_and(|c| c.is_ascii_digit()) {
            k = digits_from(k + 1);
            int = false;
        } else if !next.is_some_and(|c| c == '.' || c == '_' || unicode_ident::is_xid_start(c)) {
            k += 1;
            int = false;
        }
    }
    if k < b.len() && (b[k] == b'e' || b[k] == b'E') {
        let mut e = k + 1;
        if e < b.len() && (b[e] == b'+' || b[e] == b'-') {
            e += 1;
        }
        if e < b.len() && b[e].is_ascii_digit() {
            k = digits_from(e);
            int = false;
        }
    }
    let digits: String = text[i..k].chars().filter(|&c| c != '_').collect();
    let end = text[k..]
        .char_indices()
        .find(|&(_, d)| !unicode_ident::is_xid_continue(d))
        .map_or(text.len(), |(j, _)| k + j);
    (Tok::Number { digits, int, suffix: text[k..end].to_string() }, end)
}

/// Every `(` `[` `{` closed by its own kind, reported at the first unmatched delimiter.
fn check_balance(tokens: &[Token]) -> Result<(), SyntaxError> {
    let mut open: Vec<&Token> = Vec::new();
    for t in tokens {
        let closes = match &t.tok {
            Tok::Punct("(" | "[" | "{") => {
                open.push(t);
                continue;
            }
            Tok::Punct(")") => "(",
            Tok::Punct("]") => "[",
            Tok::Punct("}") => "{",
            _ => continue,
        };
        match open.pop() {
            Some(o) if o.is(closes) => {}
            _ => {
                return error(
                    t.span.clone(),
                    "unbalanced parentheses or brackets",
                    Some("every `(` and `[` needs its `)` and `]`"),
                )
            }
        }
    }
    match open.first() {
        Some(o) => error(
            o.span.clone(),
            "unbalanced parentheses or brackets",
            Some("every `(` and `[` needs its `)` and `]`"),
        ),
        None => Ok(()),
    }
}

// ---- parser -------------------------------------------------------------------------------

struct Parser<'t> {
    tokens: &'t [Token],
    at: usize,
    /// Levels of nesting of the operand being read ([`MAX_NESTING`]).
    depth: usize,
    /// The length of the text: where "end of input" is.
    end: usize,
}

/// Binary operators other than `+ - * /`, read (as Rust would) to be refused or, for the
/// comparisons, taken by a condition.
const OTHER_BINARY: [&str; 14] =
    ["<=", ">=", "<", ">", "==", "!=", "&&", "||", "^", "&", "|", "<<", ">>", "%"];

impl Parser<'_> {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.at)
    }

    fn peek_is(&self, p: &str) -> bool {
        self.peek().is_some_and(|t| t.is(p))
    }

    fn next(&mut self) -> Option<Token> {
        let t = self.tokens.get(self.at).cloned();
        self.at += 1;
        t
    }

    fn expect(&mut self, p: &str, what: &str) -> Result<Range<usize>, SyntaxError> {
        match self.peek() {
            Some(t) if t.is(p) => Ok(self.next().expect("peeked").span),
            Some(t) => error(t.span.clone(), format!("expression syntax: expected {what}"), None),
            None => error(
                self.end..self.end,
                format!("expression syntax: unexpected end of input, expected {what}"),
                None,
            ),
        }
    }

    /// One more level of nesting, entered at `span`.
    fn enter(&mut self, span: &Range<usize>) -> Result<(), SyntaxError> {
        self.depth += 1;
        if self.depth > MAX_NESTING {
            return error(span.clone(), too_deep(), Some(TOO_DEEP_HINT));
        }
        Ok(())
    }

    /// `sum (op sum)*` for the operators of [`OTHER_BINARY`] but `%`.
    fn expr(&mut self) -> Result<Ast, SyntaxError> {
        let mut lhs = self.sum()?;
        while let Some(op) =
            self.peek().and_then(|t| OTHER_BINARY.iter().copied().find(|&o| o != "%" && t.is(o)))
        {
            let op_span = self.next().expect("peeked").span;
            let rhs = self.sum()?;
            let span = lhs.span.start..rhs.span.end;
            lhs = node(
                Kind::Binary { op, op_span, lhs: Box::new(lhs), rhs: Box::new(rhs) },
                span,
                None,
            )?;
        }
        Ok(lhs)
    }

    /// `product (± product)*`, one node however many terms.
    fn sum(&mut self) -> Result<Ast, SyntaxError> {
        let first = self.product()?;
        if !(self.peek_is("+") || self.peek_is("-")) {
            return Ok(first);
        }
        let start = first.span.start;
        let mut terms = vec![(false, 0..0, first)];
        while self.peek_is("+") || self.peek_is("-") {
            let op = self.next().expect("peeked");
            let term = self.product()?;
            terms.push((op.is("-"), op.span, term));
        }
        let end = terms.last().expect("two or more terms").2.span.end;
        node(Kind::Sum(terms), start..end, None)
    }

    /// `unary (* / unary)*`, one node however many factors; `a % b` is read as a binary
    /// operator on the factor before it.
    fn product(&mut self) -> Result<Ast, SyntaxError> {
        let is_op = |p: &Self| p.peek_is("*") || p.peek_is("/") || p.peek_is("%");
        let first = self.unary()?;
        if !is_op(self) {
            return Ok(first);
        }
        let mut factors = vec![(false, 0..0, first)];
        while is_op(self) {
            let op = self.next().expect("peeked");
            let factor = self.unary()?;
            if op.is("%") {
                let (divide, op_span, lhs) = factors.pop().expect("one or more factors");
                let span = lhs.span.start..factor.span.end;
                let rem = node(
                    Kind::Binary {
                        op: "%",
                        op_span: op.span,
                        lhs: Box::new(lhs),
                        rhs: Box::new(factor),
                    },
                    span,
                    None,
                )?;
                factors.push((divide, op_span, rem));
            } else {
                factors.push((op.is("/"), op.span, factor));
            }
        }
        if factors.len() == 1 {
            return Ok(factors.pop().expect("one factor").2);
        }
        let span = factors[0].2.span.start..factors.last().expect("factors").2.span.end;
        node(Kind::Product(factors), span, None)
    }

    fn unary(&mut self) -> Result<Ast, SyntaxError> {
        if self.peek_is("-") || self.peek_is("!") {
            let op = self.next().expect("peeked");
            self.enter(&op.span)?;
            let x = self.unary()?;
            self.depth -= 1;
            let span = op.span.start..x.span.end;
            let kind =
                if op.is("-") { Kind::Neg(Box::new(x)) } else { Kind::OtherUnary(Box::new(x)) };
            return node(kind, span, Some(op.span));
        }
        self.postfix()
    }

    /// A primary expression followed by method calls and indexing; each adds a level.
    fn postfix(&mut self) -> Result<Ast, SyntaxError> {
        let saved = self.depth;
        let mut e = self.primary()?;
        loop {
            if self.peek_is(".") {
                let dot = self.next().expect("peeked").span;
                self.enter(&dot)?;
                let (name, name_span) =
                    match self.next() {
                        Some(Token { tok: Tok::Ident(n), span }) => (n, span),
                        Some(t) => {
                            return error(
                                t.span,
                                "expression syntax: expected a method name after `.`",
                                None,
                            )
                        }
                        None => return error(
                            self.end..self.end,
                            "expression syntax: unexpected end of input, expected a method name",
                            None,
                        ),
                    };
                if self.peek_is("::") {
                    return error(
                        self.peek().expect("peeked").span.clone(),
                        "type arguments are not part of the model language",
                        None,
                    );
                }
                if !self.peek_is("(") {
                    return error(
                        dot.start..name_span.end,
                        "this is not part of the model language",
                        Some(NOT_IN_LANGUAGE),
                    );
                }
                // The `.` entered the level the arguments are read at.
                self.expect("(", "`(`")?;
                let (args, close) = self.list(")")?;
                let span = e.span.start..close;
                e = node(
                    Kind::Method { receiver: Box::new(e), name, name_span, args },
                    span,
                    Some(dot),
                )?;
            } else if self.peek_is("[") {
                let open = self.next().expect("peeked").span;
                self.enter(&open)?;
                let index = self.expr()?;
                let close = self.expect("]", "`]`")?;
                let span = e.span.start..close.end;
                e = node(
                    Kind::Index { base: Box::new(e), index: Box::new(index) },
                    span,
                    Some(open),
                )?;
            } else if self.peek_is("(") {
                let t = self.peek().expect("peeked").span.clone();
                return error(e.span.start..t.end, "expected a function name", None);
            } else {
                break;
            }
        }
        self.depth = saved;
        Ok(e)
    }

    /// `( a, b, … )` after the function name at `name`: the arguments, and where `)` ends.
    fn arguments(&mut self, name: &Range<usize>) -> Result<(Vec<Ast>, usize), SyntaxError> {
        self.expect("(", "`(`")?;
        self.enter(name)?;
        let (args, close) = self.list(")")?;
        self.depth -= 1;
        Ok((args, close))
    }

    /// Comma-separated expressions up to `close` (a trailing comma allowed); where it ends.
    fn list(&mut self, close: &str) -> Result<(Vec<Ast>, usize), SyntaxError> {
        let mut items = Vec::new();
        loop {
            if self.peek_is(close) {
                break;
            }
            items.push(self.expr()?);
            if !self.peek_is(",") {
                break;
            }
            self.next();
        }
        let end = self.expect(close, &format!("`,` or `{close}`"))?;
        Ok((items, end.end))
    }

    fn primary(&mut self) -> Result<Ast, SyntaxError> {
        let Some(t) = self.next() else {
            return error(
                self.end..self.end,
                "expression syntax: unexpected end of input, expected an expression",
                None,
            );
        };
        match t.tok {
            Tok::Number { digits, int, suffix } => {
                node(Kind::Number { digits, int, suffix }, t.span, None)
            }
            Tok::Ident(name) => {
                if self.peek_is("::") {
                    let mut end = t.span.end;
                    while self.peek_is("::") {
                        self.next();
                        end = self.next().map_or(end, |n| n.span.end);
                    }
                    return error(
                        t.span.start..end,
                        "expected a plain name",
                        Some("paths like `a::b` are not part of the model language"),
                    );
                }
                if self.peek_is("(") {
                    let (args, close) = self.arguments(&t.span)?;
                    return node(
                        Kind::Call { name, name_span: t.span.clone(), args },
                        t.span.start..close,
                        Some(t.span),
                    );
                }
                node(Kind::Name(name), t.span, None)
            }
            Tok::Punct("(") => {
                self.enter(&t.span)?;
                if self.peek_is(")") {
                    let close = self.next().expect("peeked").span;
                    return error(
                        t.span.start..close.end,
                        "this is not part of the model language",
                        Some(NOT_IN_LANGUAGE),
                    );
                }
                let inner = self.expr()?;
                if self.peek_is(",") {
                    return error(
                        t.span.start..inner.span.end,
                        "this is not part of the model language",
                        Some("tuples are not; a vector is written `[a, b]`"),
                    );
                }
                let close = self.expect(")", "`)`")?;
                self.depth -= 1;
                node(Kind::Paren(Box::new(inner)), t.span.start..close.end, Some(t.span))
            }
            Tok::Punct("[") => {
                self.enter(&t.span)?;
                let (items, end) = self.list("]")?;
                self.depth -= 1;
                node(Kind::Array(items), t.span.start..end, Some(t.span))
            }
            Tok::Punct("{") => {
                error(t.span, "this is not part of the model language", Some(NOT_IN_LANGUAGE))
            }
            Tok::Punct(p) => error(
                t.span,
                format!("expression syntax: expected an expression, found `{p}`"),
                None,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn depth(a: &Ast) -> usize {
        a.depth
    }

    #[test]
    fn flat_sums_and_products_are_one_node() {
        let text = vec!["x"; 100_000].join(" + ");
        let Kind::Sum(terms) = parse(&text).unwrap().kind else { panic!() };
        assert_eq!(terms.len(), 100_000);
        let text = vec!["x"; 100_000].join(" * ") + " / y";
        let Kind::Product(factors) = parse(&text).unwrap().kind else { panic!() };
        assert_eq!(factors.len(), 100_001);
        assert!(factors[100_000].0);
    }

    #[test]
    fn nesting_is_counted_and_bounded() {
        for (open, close) in [("(", ")"), ("sin(", ")"), ("[", "]"), ("-", ""), ("-(", ")")] {
            let at = |k: usize| format!("{}x{}", open.repeat(k), close.repeat(k));
            let levels = if open == "-(" { MAX_NESTING / 2 } else { MAX_NESTING };
            let ok = parse(&at(levels)).unwrap_or_else(|e| panic!("{open}: {e:?}"));
            assert_eq!(depth(&ok), MAX_NESTING, "{open}");
            let e = parse(&at(levels + 1)).unwrap_err();
            assert!(e.message.contains("nested deeper than"), "{open}: {e:?}");
        }
        let chain = |k: usize| format!("x{}", ".sin()".repeat(k));
        assert_eq!(depth(&parse(&chain(MAX_NESTING)).unwrap()), MAX_NESTING);
        let e = parse(&chain(MAX_NESTING + 1)).unwrap_err();
        assert_eq!(e.span.start, 1 + 6 * MAX_NESTING, "at the `.` that goes beyond: {e:?}");
        // A method call on a call's result is a level of its own.
        let on_call = |k: usize| {
            format!(
                "{}x{}{}",
                "sin(".repeat(MAX_NESTING - 1),
                ")".repeat(MAX_NESTING - 1),
                ".cos()".repeat(k)
            )
        };
        assert_eq!(depth(&parse(&on_call(1)).unwrap()), MAX_NESTING);
        assert!(parse(&on_call(2)).unwrap_err().message.contains("nested deeper than"));
        // Far beyond the limit: refused at the limit, not by the stack.
        assert!(parse(&"(".repeat(1_000_000)).is_err());
        assert!(parse(&format!("{}x{}", "(".repeat(1_000_000), ")".repeat(1_000_000))).is_err());
        assert!(parse(&format!("{}x", "-".repeat(1_000_000))).is_err());
    }

    #[test]
    fn numbers_are_read_as_rust_reads_them() {
        let num = |s: &str| match parse(s).unwrap().kind {
            Kind::Number { digits, int, suffix } => (digits, int, suffix),
            other => panic!("{other:?}"),
        };
        assert_eq!(num("1_000"), ("1000".into(), true, "".into()));
        assert_eq!(num("2.5e-3"), ("2.5e-3".into(), false, "".into()));
        assert_eq!(num("1."), ("1.".into(), false, "".into()));
        assert_eq!(num("1.0f64"), ("1.0".into(), false, "f64".into()));
        assert_eq!(num("3u8"), ("3".into(), true, "u8".into()));
        assert!(matches!(parse("1.sin()").unwrap().kind, Kind::Method { .. }));
    }

    #[test]
    fn errors_are_located() {
        let at = |s: &str| parse(s).unwrap_err().span;
        assert_eq!(at("(x + y"), 0..1);
        assert_eq!(at("x + y)"), 5..6);
        assert_eq!(at("[x)"), 2..3);
        assert_eq!(at("m * "), 4..4);
        assert_eq!(at("a::b"), 0..4);
        assert_eq!(at("x × y"), 2..4);
        assert_eq!(at("x y"), 2..3);
        assert_eq!(at("/* open"), 0..2);
    }
}
