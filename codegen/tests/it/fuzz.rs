//! Property tests: whatever a user writes, the generator returns generated code or located
//! errors — it never panics. Five generators of input: arbitrary text as the whole file;
//! expressions from the model language's tokens (valid and invalid mixed) in every place an
//! expression goes; well-formed expression trees, which must also generate code; long flat
//! sums and products of such trees (thousands of terms), which must generate code too; and
//! nesting around the limit (`MAX_NESTING`), generated at or below it, a located error above.
//!
//! The suite runs a small number of cases; a longer run: `PROPTEST_CASES=20000 cargo test
//! --release -p mechgen-codegen --test it fuzz` (docs/validation.md#hostile-input has the last such run).

use proptest::prelude::*;

fn generate_no_panic(source: &str) -> Result<bool, String> {
    let s = source.to_string();
    match std::panic::catch_unwind(move || mechgen_codegen::generate("fuzz.toml", &s).is_ok()) {
        Ok(ok) => Ok(ok),
        Err(_) => Err(source.to_string()),
    }
}

/// A small model with `expr` in its force, a constraint, a definition and an output.
fn model_with(expr: &str) -> String {
    model_with_nesting(expr, 1)
}

/// [`model_with`], with `expr` in the constraint nested `levels` deep (0: `expr` is an operand
/// of a product there, so that it has the same depth of nesting in every place).
fn model_with_nesting(expr: &str, levels: usize) -> String {
    let e = expr.replace('\\', "\\\\").replace('"', "\\\"");
    let in_constraint = if levels == 0 { e.clone() } else { format!("({e})") };
    format!(
        r#"[model]
name = "f"
[parameters]
k = 2.0
[coordinates]
x = "vx"
y = "vy"
[velocities]
u = ["vx", "vy"]
[definitions]
d = "{e}"
[dynamics]
mass = "diag(1.0, 1.0 + k)"
force = ["{e}", "0.0"]
[[constraints]]
name = "c"
velocity = "vx + 0.0 * {in_constraint}"
[outputs]
o = "{e}"
[initial]
q = {{ x = 0.3, y = 0.4 }}
"#
    )
}

fn token() -> impl Strategy<Value = &'static str> {
    prop::sample::select(vec![
        "x",
        "y",
        "vx",
        "vy",
        "k",
        "t",
        "d",
        "PI",
        "E",
        "zz",
        "1",
        "2.5",
        "0",
        "1e300",
        "-",
        "+",
        "*",
        "/",
        "^",
        "(",
        ")",
        "[",
        "]",
        ",",
        ".",
        "sin",
        "cos",
        "sqrt",
        "ln",
        "exp",
        "atan2",
        "powi",
        "powf",
        "min",
        "max",
        "abs",
        "dot",
        "cross",
        "norm",
        "diag",
        ".sin()",
        ".powi(2)",
        "[x, y, 1.0]",
        "[1, 2]",
        " ",
        "<=",
        "\u{3b8}",
        "fn",
        "\"",
        "}",
    ])
}

/// Well-formed scalar expressions over the model's names.
fn expr_tree() -> impl Strategy<Value = String> {
    let leaf = prop::sample::select(vec!["x", "y", "vx", "vy", "k", "t", "1.5", "0.25", "PI"])
        .prop_map(str::to_string);
    leaf.prop_recursive(4, 32, 3, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone(), prop::sample::select(vec!["+", "-", "*", "/"]))
                .prop_map(|(a, b, op)| format!("({a} {op} {b})")),
            (inner.clone(), prop::sample::select(vec!["sin", "cos", "atan", "exp", "tanh", "abs"]))
                .prop_map(|(a, f)| format!("{f}({a})")),
            (inner.clone(), 1i32..4).prop_map(|(a, k)| format!("({a}).powi({k})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("atan2({a}, {b})")),
            inner.clone().prop_map(|a| format!("norm([{a}, 1.0, x])")),
            (inner.clone(), inner).prop_map(|(a, b)| format!(
                "dot([{a}, y, 1.0], cross([x, {b}, 0.5], [1.0, 0.0, vx]))"
            )),
        ]
    })
}

/// Wrappers that each add one level of nesting around an expression `e`: `(prefix, suffix)`.
fn wrapper() -> impl Strategy<Value = (&'static str, &'static str)> {
    prop::sample::select(vec![
        ("(", ")"),
        ("sin(", ")"),
        ("-", ""),
        ("", ".cos()"),
        ("atan2(y, ", ")"),
        ("abs(", ")"),
        ("[", ", 1.0][0]"),
        ("(x * ", " + 1.0)"),
    ])
}

/// `e` inside `wrappers`, innermost first, with its depth of nesting as the parser counts it.
fn nest(e: &str, wrappers: &[(&str, &str)]) -> (String, usize) {
    let mut text = e.to_string();
    let mut depth = 0;
    for (prefix, suffix) in wrappers {
        text = format!("{prefix}{text}{suffix}");
        // `[e, 1.0][0]`: the brackets and the index are one level each.
        depth += if prefix.starts_with('[') { 2 } else { 1 };
    }
    (text, depth)
}

/// Whether `generate` of `source` gave code, or errors that are only about values outside
/// the domain of `f64` (random trees can overflow), not about the length of the text.
fn generates_or_is_out_of_range(source: &str) -> Result<(), String> {
    match std::panic::catch_unwind(|| {
        mechgen_codegen::generate("fuzz.toml", source).map(|_| ()).map_err(|e| e.to_string())
    }) {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e))
            if e.lines().filter(|l| l.starts_with("error:")).all(|l| l.contains("finite")) =>
        {
            Ok(())
        }
        Ok(Err(e)) => Err(e),
        Err(_) => Err("panicked".into()),
    }
}

proptest! {
    // A few cases: each is thousands of terms, generated in a debug build.
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    /// Sums and products far longer than any nesting limit: one level each, generated. (The
    /// derivative of a product of `k` distinct factors has `k²` operands, so products are kept
    /// to a length whose derivative fits the generator's budget.)
    #[test]
    fn long_flat_sums_and_products_generate_code(
        terms in prop::collection::vec((expr_tree(), prop::sample::select(vec![" + ", " - "])), 1000..3000),
        factors in prop::collection::vec(expr_tree(), 300..600),
    ) {
        let mut sum = String::from("x");
        for (t, op) in &terms {
            sum.push_str(op);
            sum.push_str(&format!("tanh({t})"));
        }
        let product: Vec<String> = factors.iter().map(|f| format!("cos({f})")).collect();
        for expr in [sum, product.join(" * "), format!("{} / ({})", product.join(" / "), terms.len())] {
            let r = generates_or_is_out_of_range(&model_with(&expr));
            prop_assert!(r.is_ok(), "{} bytes: {:?}", expr.len(), r);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Nesting up to the limit generates code; one level more is a located error naming it.
    #[test]
    fn nesting_beyond_the_limit_is_a_located_error(wrappers in prop::collection::vec(wrapper(), 80..120)) {
        let (expr, depth) = nest("x", &wrappers);
        let source = model_with_nesting(&expr, 0);
        let result = std::panic::catch_unwind(|| mechgen_codegen::generate("fuzz.toml", &source).map(|_| ()).map_err(|e| e.to_string()));
        let Ok(result) = result else { return Err(TestCaseError::fail(format!("panicked at depth {depth}"))) };
        let max = mechgen_codegen::limits::MAX_NESTING;
        if depth <= max {
            prop_assert!(generates_or_is_out_of_range(&source).is_ok(), "depth {depth} refused: {result:?}");
        } else {
            let e = result.expect_err("beyond the limit");
            prop_assert!(e.contains(&format!("expression nested deeper than {max} levels")), "{e}");
            prop_assert!(e.contains("fuzz.toml:"), "located: {e}");
        }
    }

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,300}") {
        prop_assert!(generate_no_panic(&text).is_ok(), "panicked on {text:?}");
    }

    #[test]
    fn arbitrary_token_soup_never_panics(tokens in prop::collection::vec(token(), 0..12)) {
        let expr = tokens.concat();
        let source = model_with(&expr);
        prop_assert!(generate_no_panic(&source).is_ok(), "panicked on expression {expr:?}");
    }

    #[test]
    fn well_formed_expressions_generate_code(expr in expr_tree()) {
        let source = model_with(&expr);
        match generate_no_panic(&source) {
            Ok(_) => {}
            Err(_) => prop_assert!(false, "panicked on {expr:?}"),
        }
    }
}
