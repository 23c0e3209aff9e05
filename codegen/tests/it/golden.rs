//! Golden (snapshot) test of the generated source of a small model. A change to the generator
//! that changes its output shows up here as a diff to review; accept it with
//! `MECHGEN_BLESS=1 cargo test -p mechgen-codegen --test it golden`.

use std::path::Path;

fn check(model: &str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let rel = format!("models/{model}.toml");
    let source = std::fs::read_to_string(root.join("..").join(&rel)).expect("model file");
    let generated =
        mechgen_codegen::generate(&rel, &source).unwrap_or_else(|e| panic!("{e}")).source;
    let snap = root.join("tests/golden").join(format!("{model}.rs.snap"));
    if std::env::var_os("MECHGEN_BLESS").is_some() {
        std::fs::write(&snap, &generated).expect("write snapshot");
        return;
    }
    let expected = std::fs::read_to_string(&snap).unwrap_or_default();
    if generated != expected {
        let first = generated
            .lines()
            .zip(expected.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(generated.lines().count().min(expected.lines().count()));
        panic!(
            "generated source of {model} differs from {} from line {}:\n  generated: {:?}\n  expected:  {:?}\n(review, then accept with MECHGEN_BLESS=1)",
            snap.display(),
            first + 1,
            generated.lines().nth(first),
            expected.lines().nth(first)
        );
    }
}

#[test]
fn pendulum_source_is_unchanged() {
    check("pendulum");
}
