//! Long and deep model text, as generated model files have it: a flat sum or product of any
//! length is read, lowered, differentiated and emitted without recursion proportional to its
//! length; nesting beyond `MAX_NESTING` and graphs beyond the generator's budget are located
//! errors, in `generate` (the build) and `check_model` (`mechgen check`) alike.

use mechgen_codegen::limits::{MAX_DEPTH, MAX_EMITTED_ENTRIES, MAX_NESTING};
use mechgen_codegen::{check_model, generate};

/// One coordinate, `expr` in the force, in a velocity constraint (differentiated for `b`), in
/// a definition and in an output.
fn model_with(expr: &str) -> String {
    format!(
        r#"[model]
name = "long"
[parameters]
k = 2.0
[coordinates]
x = "vx"
y = "vy"
[velocities]
u = ["vx", "vy"]
[definitions]
d = "{expr}"
[dynamics]
mass = "diag(1.0, 1.0)"
force = ["{expr}", "0.0"]
[[constraints]]
name = "c"
velocity = "vx + 1e-9 * y * {expr}"
[outputs]
o = "{expr}"
[initial]
q = {{ x = 0.3, y = 0.4 }}
"#
    )
}

/// Both entry points agree: the text generates, or fails with the same first error.
fn both(source: &str) -> Result<String, String> {
    let generated = generate("long.toml", source).map(|g| g.source).map_err(|e| e.to_string());
    let checked = check_model("long.toml", source).map(|_| ()).map_err(|e| e.to_string());
    match (&generated, &checked) {
        (Ok(_), Ok(())) => {}
        (Err(a), Err(b)) => assert_eq!(a.lines().next(), b.lines().next()),
        _ => panic!("generate and check disagree: {generated:?} / {checked:?}"),
    }
    generated
}

#[test]
fn a_100000_term_sum_generates_code() {
    let sum = vec!["x"; 100_000].join(" + ");
    let code = both(&model_with(&sum)).expect("generates");
    // Like terms combine: the sum is 100000·x.
    assert!(code.contains("100000.0"), "x + x + … is 100000 x");
    let product = vec!["(1.0 + 1e-6 * x)"; 100_000].join(" * ");
    both(&model_with(&product)).expect("generates");
}

#[test]
fn distinct_terms_are_emitted_in_linear_time_and_bounded_depth() {
    // 10,000 distinct terms: the emitted sum is grouped, so that `syn` (which the generator
    // runs on its own output) and rustc see a tree of logarithmic depth.
    let sum: Vec<String> = (1..=10_000).map(|i| format!("{i}.5 * (x + {i}.25).sin()")).collect();
    let code = both(&model_with(&sum.join(" + "))).expect("generates");
    assert!(code.contains("10000.25") && code.contains("10000.5"), "every term is emitted");
    let syntax: syn::File = syn::parse_str(&code).expect("the generated code parses");
    drop(syntax);
}

#[test]
fn nesting_up_to_the_limit_generates_and_beyond_is_a_located_error() {
    let nested = |k: usize| format!("{}x{}", "sin(".repeat(k), ")".repeat(k));
    both(&model_with(&nested(MAX_NESTING))).expect("at the limit");
    let e = both(&model_with(&nested(MAX_NESTING + 1))).unwrap_err();
    assert!(
        e.starts_with(&format!("error: expression nested deeper than {MAX_NESTING} levels")),
        "{e}"
    );
    // Located in the definition, the first place the expression is read, at the `sin` that
    // opens level 101.
    assert!(e.contains(&format!("long.toml:11:{}", 6 + 4 * MAX_NESTING)), "{e}");
    for deep in [
        "(".repeat(3000) + "x" + &")".repeat(3000),
        "-".repeat(3000) + "x",
        "x".to_string() + &".sin()".repeat(3000),
    ] {
        let e = both(&model_with(&deep)).unwrap_err();
        assert!(e.contains("nested deeper than"), "{e}");
    }
}

#[test]
fn a_chain_of_definitions_deeper_than_the_budget_is_refused_where_it_passes_it() {
    let chain = |n: usize| {
        let mut defs = String::from("d0 = \"sin(x)\"\n");
        for k in 1..n {
            defs.push_str(&format!("d{k} = \"sin(d{})\"\n", k - 1));
        }
        model_with("x")
            .replace("[definitions]\nd = \"x\"\n", &format!("[definitions]\nd = \"x\"\n{defs}"))
            .replace("force = [\"x\"", &format!("force = [\"d{}\"", n - 1))
    };
    both(&chain(MAX_DEPTH as usize / 2)).expect("within the budget");
    let e = both(&chain(MAX_DEPTH as usize + 10)).unwrap_err();
    assert!(e.contains(&format!("a chain of operations more than {MAX_DEPTH} deep")), "{e}");
    // The definition whose sin() is operation 2,001: d2000, on the line after d0 … d1999.
    assert!(e.contains(&format!("long.toml:{}:", 12 + MAX_DEPTH as usize)), "{e}");
}

/// 2,000 copies of one rod: no reaction kernel (beyond 32 rows, whose `G` would be 4 million
/// symbolic entries); the generic solve takes the mode, and the code is generated.
#[test]
fn thousands_of_redundant_constraints_are_generated_without_a_kernel() {
    let rows = 2_000;
    let mut source = String::from(
        "[model]\nname = \"many\"\n[parameters]\nl = 1.0\n[coordinates]\nx = \"vx\"\ny = \"vy\"\n[velocities]\nu = [\"vx\", \"vy\"]\n[dynamics]\nmass = \"diag(1.0, 1.0)\"\nforce = [\"0\", \"-9.81\"]\n",
    );
    for i in 0..rows {
        source.push_str(&format!("[[constraints]]\nname = \"rod{i}\"\nposition = \"(x.powi(2) + y.powi(2)).sqrt() - l\"\n"));
    }
    source.push_str(&format!(
        "[modes]\nall = [{}]\n",
        (0..rows).map(|i| format!("\"rod{i}\"")).collect::<Vec<_>>().join(", ")
    ));
    source.push_str("[initial]\nfixed = [\"x\", \"y\"]\nq = { x = 1.0, y = 0.0 }\n");
    let code = both(&source).expect("generated");
    assert!(!code.contains("solve_kernel"), "no reaction kernel");
    assert!(code.contains("kernel: false"), "the mode says so");
}

/// Rows whose entries are all nonzero count in full: 130 rows over 1,000 coordinates are
/// 130,000 entries of `A` and as many of `∂φ/∂q`, beyond the budget, refused before emission.
#[test]
fn dense_rows_beyond_the_entry_budget_are_refused_before_emission() {
    let (rows, n) = (130, 1_000);
    let coords: String = (0..n).map(|i| format!("q{i} = \"v{i}\"\n")).collect();
    let vel: Vec<String> = (0..n).map(|i| format!("\"v{i}\"")).collect();
    let squares: Vec<String> = (0..n).map(|i| format!("q{i}.powi(2)")).collect();
    let mut source = format!(
        "[model]\nname = \"wide\"\n[coordinates]\n{coords}[velocities]\nu = [{}]\n[definitions]\ns = \"{}\"\n[dynamics]\nmass = \"diag({})\"\nforce = [{}]\n",
        vel.join(", "),
        squares.join(" + "),
        vec!["1.0"; n].join(", "),
        vec!["\"0\""; n].join(", ")
    );
    for k in 0..rows {
        source.push_str(&format!("[[constraints]]\nname = \"c{k}\"\nposition = \"s - {k}.0\"\n"));
    }
    let e = both(&source).unwrap_err();
    assert!(e.contains(&format!("beyond the budget of {MAX_EMITTED_ENTRIES}")), "{e}");
}

#[test]
fn derivatives_that_outgrow_the_operand_budget_are_refused_after_deriving() {
    // A position constraint through a chain of 1,500 sines: the second derivative (for `b`) is
    // 1,500 products of up to 1,500 cosines each, beyond MAX_OPERANDS, though the graph has
    // only some 10,000 nodes. Emitting it took 7 GB with a chain of 2,000.
    let n = 1_500;
    let mut defs = String::from("d0 = \"sin(x)\"\n");
    for k in 1..n {
        defs.push_str(&format!("d{k} = \"sin(d{})\"\n", k - 1));
    }
    let source = format!(
        "[model]\nname = \"chain\"\n[parameters]\nl = 1.0\n[coordinates]\nx = \"vx\"\ny = \"vy\"\n[velocities]\nu = [\"vx\", \"vy\"]\n[definitions]\n{defs}[dynamics]\nmass = \"diag(1.0, 1.0)\"\nforce = [\"0\", \"-9.81\"]\n[[constraints]]\nname = \"rod\"\nposition = \"(x.powi(2) + y.powi(2)).sqrt() - l + 1e-9 * d{}\"\n[initial]\nfixed = [\"x\", \"y\"]\nq = {{ x = 1.0, y = 0.0 }}\n",
        n - 1
    );
    let e = both(&source).unwrap_err();
    assert!(
        e.contains(&format!(
            "differentiating it takes its expression graph to more than {} operands",
            mechgen_codegen::limits::MAX_OPERANDS
        )),
        "{e}"
    );
}

#[test]
fn more_coordinates_than_the_budget_are_refused_before_anything_is_built() {
    let n = mechgen_codegen::limits::MAX_DIMENSION + 1;
    let coords: String = (0..n).map(|i| format!("q{i} = \"v{i}\"\n")).collect();
    let vel: Vec<String> = (0..n).map(|i| format!("\"v{i}\"")).collect();
    let ones = vec!["1.0"; n].join(", ");
    let source = format!("[model]\nname = \"wide\"\n[coordinates]\n{coords}[velocities]\nu = [{}]\n[dynamics]\nmass = \"diag({ones})\"\nforce = [{}]\n", vel.join(", "), vec!["\"0\""; n].join(", "));
    let e = both(&source).unwrap_err();
    assert!(e.starts_with(&format!("error: the model is too large for the generator: {n} coordinates, beyond the budget of {}", n - 1)), "{e}");
    assert!(e.contains("long.toml:3:1"), "at [coordinates]: {e}");
    assert_eq!(e.matches("error:").count(), 1, "{e}");
}
