//! The description (`ModelInfo`) of an interpreted model is interned: it is `'static`, so every
//! new one is leaked, and loading the same model file again must reuse the one made before
//! instead; a different model gets its own.

use std::path::Path;

use mechgen_runtime::Model;

fn verified(model: &str) -> mechgen_codegen::Verified {
    let rel = format!("models/{model}.toml");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let source = std::fs::read_to_string(root.join(&rel)).expect("model file");
    mechgen_codegen::load_verified(&rel, &source).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn loading_a_model_again_reuses_its_description() {
    let (first, again) = (verified("pendulum"), verified("pendulum"));
    let info = first.graph_model().info();
    assert!(std::ptr::eq(info, again.graph_model().info()), "the same model loaded twice");
    assert!(std::ptr::eq(info, again.interpret().info()), "its tape model has the same one");
    let other = verified("double_pendulum");
    let other_info = other.graph_model().info();
    assert!(!std::ptr::eq(info, other_info), "a different model");
    assert_eq!((info.name, other_info.name), ("pendulum", "double_pendulum"));
}
