//! The sphere on two skew lines compiled by `mechgen_macros::model!` against the same file
//! compiled by `build.rs`: every function of the `Model` trait in every mode, reaction kernels
//! included, at random states, bit for bit (the two front ends emit the same module).

use crate::common::Rng;
use crate::pieces::compare;

/// The module `model!` makes of the file (the path is relative to this crate's manifest).
mod by_macro {
    mechgen_macros::model!("sphere_skew_lines.toml");
}

#[test]
fn the_macros_model_is_the_build_scripts() {
    let by_macro = by_macro::sphere_skew_lines::Model::default();
    let by_build_script = mechgen_models::sphere_skew_lines::Model::default();
    assert_eq!(by_macro::sphere_skew_lines::INFO.name, "sphere_skew_lines");
    let compared = compare(&by_build_script, &by_macro, &mut Rng::new(11), 20);
    assert!(compared >= 20 * 9, "{compared} comparisons");
}
