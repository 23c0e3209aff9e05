//! The sphere on two skew lines compiled by `mechgen_macros::model!` against the same file
//! compiled by `build.rs`: every function of the `Model` trait in every mode, reaction kernels
//! included, at random states, bit for bit (the two front ends emit the same module); a model's
//! text compiled where it is written.

use crate::common::Rng;
use crate::pieces::compare;

/// The module `model!` makes of the file (the path is relative to this crate's manifest).
pub(crate) mod by_macro {
    mechgen_macros::model!("sphere_skew_lines.toml");
    // The same file again, under a module name of its own and in pieces of a few operations.
    mechgen_macros::model!("sphere_skew_lines.toml", module = in_pieces, piece_ops = 8);

    // A model's text (a literal of several lines), under a module name of its own.
    mechgen_macros::model! {
        r#"
[model]
name = "oscillator"

[parameters]
k = 4.0

[coordinates]
x = "v"

[velocities]
u = ["v"]

[dynamics]
mass = "diag(1)"
force = ["-k * x"]

[initial]
fixed = ["x"]
q = { x = 1 }
u = { v = 0 }
"#,
        module = spring
    }
}

#[test]
fn the_macros_model_is_the_build_scripts() {
    let by_macro = by_macro::sphere_skew_lines::Model::default();
    let by_build_script = mechgen_models::sphere_skew_lines::Model::default();
    assert_eq!(by_macro::sphere_skew_lines::INFO.name, "sphere_skew_lines");
    let compared = compare(&by_build_script, &by_macro, &mut Rng::new(11), 20);
    assert!(compared >= 20 * 9, "{compared} comparisons");
}

/// The pieces compute the same values in the same order, whatever the module is named.
#[test]
fn the_macros_model_in_pieces_is_the_build_scripts() {
    let in_pieces = by_macro::in_pieces::Model::default();
    assert_eq!(by_macro::in_pieces::INFO.name, "sphere_skew_lines");
    let by_build_script = mechgen_models::sphere_skew_lines::Model::default();
    let compared = compare(&by_build_script, &in_pieces, &mut Rng::new(12), 20);
    assert!(compared >= 20 * 9, "{compared} comparisons");
}

/// The text's model is the one written: its name, parameters and force.
#[test]
fn a_model_text_compiles_where_it_is_written() {
    use mechgen_runtime::nalgebra::Vector1;
    use mechgen_runtime::Model;
    let model = by_macro::spring::Model::default();
    assert_eq!(model.info().name, "oscillator");
    assert_eq!(model.params().k, 4.0);
    let (mut q, u) = (Vector1::zeros(), Vector1::new(0.5));
    model.initial_coordinates(&mut q);
    assert_eq!(q[0], 1.0);
    let mut f = Vector1::zeros();
    model.force(0.0, &q, &u, &mut f);
    assert_eq!(f[0], -4.0);
}
