//! Property tests: whatever a user writes, the generator returns generated code or located
//! errors — it never panics. Three generators of input: arbitrary text as the whole file;
//! expressions from the model language's tokens (valid and invalid mixed) in every place an
//! expression goes; and well-formed expression trees, which must also generate code.
//!
//! The suite runs a small number of cases; a longer run: `PROPTEST_CASES=20000 cargo test
//! --release -p mechgen-codegen --test fuzz` (see the README for the last such run).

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
    let e = expr.replace('\\', "\\\\").replace('"', "\\\"");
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
velocity = "vx + 0.0 * ({e})"
[outputs]
o = "{e}"
[initial]
q = {{ x = 0.3, y = 0.4 }}
"#
    )
}

fn token() -> impl Strategy<Value = &'static str> {
    prop::sample::select(vec![
        "x", "y", "vx", "vy", "k", "t", "d", "PI", "E", "zz", "1", "2.5", "0", "1e300", "-", "+", "*", "/", "^", "(", ")", "[", "]", ",",
        ".", "sin", "cos", "sqrt", "ln", "exp", "atan2", "powi", "powf", "min", "max", "abs", "dot", "cross", "norm", "diag", ".sin()",
        ".powi(2)", "[x, y, 1.0]", "[1, 2]", " ", "<=", "\u{3b8}", "fn", "\"", "}",
    ])
}

/// Well-formed scalar expressions over the model's names.
fn expr_tree() -> impl Strategy<Value = String> {
    let leaf = prop::sample::select(vec!["x", "y", "vx", "vy", "k", "t", "1.5", "0.25", "PI"]).prop_map(str::to_string);
    leaf.prop_recursive(4, 32, 3, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone(), prop::sample::select(vec!["+", "-", "*", "/"])).prop_map(|(a, b, op)| format!("({a} {op} {b})")),
            (inner.clone(), prop::sample::select(vec!["sin", "cos", "atan", "exp", "tanh", "abs"])).prop_map(|(a, f)| format!("{f}({a})")),
            (inner.clone(), 1i32..4).prop_map(|(a, k)| format!("({a}).powi({k})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("atan2({a}, {b})")),
            inner.clone().prop_map(|a| format!("norm([{a}, 1.0, x])")),
            (inner.clone(), inner).prop_map(|(a, b)| format!("dot([{a}, y, 1.0], cross([x, {b}, 0.5], [1.0, 0.0, vx]))")),
        ]
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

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
