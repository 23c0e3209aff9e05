//! The check that declared reactions can produce the constraint force (`check::reaction_fits`):
//! a ball on a fixed sphere and a particle on a circle declared correctly pass, and each wrong
//! declaration (a direction that cannot balance the constraint force, a reaction at the wrong
//! point) is rejected with a located error; every model in `models/` passes with a margin.

use std::path::Path;

/// A solid ball (radius `r`, `I = 2/5 m r²`) on a fixed sphere (radius `Rs`), off its top:
/// rolling (a free force at the contact point) or sliding without friction (along the normal).
const BALL: &str = r#"
[model]
name = "ball_on_sphere"
default_mode = "rolling"

[parameters]
m = 1.0
g = 9.81
r = 0.2
Rs = 1.0
theta0 = 0.3

[coordinates]
X = "vX"
Y = "vY"
Z = "vZ"

[velocities]
u = ["vX", "vY", "vZ", "wx", "wy", "wz"]

[definitions]
I = "2.0 * m * r.powi(2) / 5.0"
C = "[X, Y, Z]"
v = "[vX, vY, vZ]"
w = "[wx, wy, wz]"
n = "C / norm(C)"
rho = "-r * n"

[dynamics]
mass = "diag(m, m, m, I, I, I)"
force = ["[0.0, 0.0, -m * g]", "[0.0, 0.0, 0.0]"]

[[constraints]]
name = "touch"
position = "norm(C) - (Rs + r)"

[[constraints]]
name = "roll"
velocity = "v + cross(w, rho)"

[modes]
rolling = ["touch", "roll"]
sliding = ["touch"]

[[contacts]]
name = "sphere"
constraints = ["touch", "roll"]
gap = "norm(C) - (Rs + r)"

[[reactions]]
name = "Fc"
contact = "sphere"
constraints = ["touch", "roll"]
at = "v + cross(w, rho)"
holds = "dot(Fc, n) >= 0"

[[reactions]]
name = "N"
contact = "sphere"
constraints = ["touch"]
at = "v + cross(w, rho)"
direction = "n"
holds = "N >= 0"

[initial]
fixed = ["X", "Y"]
q = { X = "(Rs + r) * theta0.sin()", Y = 0.0, Z = "Rs + r" }
"#;

/// `text` with the `nth` (0-based) occurrence of `from` replaced by `to`; panics if there is none.
fn replace_nth(text: &str, from: &str, to: &str, nth: usize) -> String {
    let (at, _) = text
        .match_indices(from)
        .nth(nth)
        .unwrap_or_else(|| panic!("`{from}` occurs fewer than {} times", nth + 1));
    format!("{}{to}{}", &text[..at], &text[at + from.len()..])
}

fn particle_on_circle() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/particle_on_circle.toml");
    std::fs::read_to_string(path).unwrap()
}

/// The largest residual of the reaction checks of a model that passes them.
fn largest_residual(path: &str, source: &str) -> f64 {
    let report = mechgen_codegen::check_model(path, source)
        .unwrap_or_else(|e| panic!("{path} should pass:\n{e}"));
    assert!(!report.reaction_fits.is_empty(), "{path}: no mode was checked");
    report.reaction_fits.iter().map(|f| f.largest()).fold(0.0, f64::max)
}

/// The rendered errors of a model that must fail.
fn errors(path: &str, source: &str) -> String {
    match mechgen_codegen::generate(path, source) {
        Ok(_) => panic!("{path}: accepted a wrong reaction declaration"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn correct_declarations_pass() {
    let r = largest_residual("ball.toml", BALL);
    assert!(r <= 1e-12, "ball on a sphere: residual {r:e}");
    let r = largest_residual("particle_on_circle.toml", &particle_on_circle());
    assert!(r <= 1e-12, "particle on a circle: residual {r:e}");
    // A wrong `at` with the same H is not detectable, and not an error: the normal force acts
    // along the line through the centre and the contact point, so at the centre (`at = "v"`)
    // it has the same generalized force.
    let same_h = replace_nth(BALL, r#"at = "v + cross(w, rho)""#, r#"at = "v""#, 1);
    let r = largest_residual("ball_normal_at_centre.toml", &same_h);
    assert!(r <= 1e-12, "normal force at the centre: residual {r:e}");
}

#[test]
fn every_mode_of_the_ball_is_checked() {
    let report = mechgen_codegen::check_model("ball.toml", BALL).unwrap();
    let modes: Vec<(&str, &str, bool)> = report
        .reaction_fits
        .iter()
        .map(|f| (f.mode.as_str(), f.state_of.as_str(), f.covered))
        .collect();
    assert_eq!(modes, [("rolling", "rolling", true), ("sliding", "sliding", true)]);
    // The ball starts at rest off the top: the constraint force is not zero, so the λ-based test
    // is made too.
    assert!(report.reaction_fits.iter().all(|f| f.force.is_some()), "{:?}", report.reaction_fits);
}

#[test]
fn a_horizontal_direction_is_rejected() {
    let wrong = BALL.replace(r#"direction = "n""#, r#"direction = "[n[0], n[1], 0.0]""#);
    let e = errors("ball_horizontal.toml", &wrong);
    assert!(e.contains("the declared reactions of contact `sphere` cannot produce the constraint force in mode `sliding`"), "{e}");
    assert!(e.contains("ball_horizontal.toml:62:13"), "located at the direction: {e}");
}

#[test]
fn a_reaction_at_the_centre_of_a_rolling_ball_is_rejected() {
    let wrong = replace_nth(BALL, r#"at = "v + cross(w, rho)""#, r#"at = "v""#, 0);
    let e = errors("ball_at_centre.toml", &wrong);
    assert!(e.contains("the declared reactions of contact `sphere` cannot produce the constraint force in mode `rolling`"), "{e}");
    assert!(e.contains("ball_at_centre.toml:54:6"), "located at `at`: {e}");
    assert_eq!(e.matches("error:").count(), 1, "{e}");
}

/// At rest at the top of the sphere the friction force is zero: the λ-based test passes, and
/// only the structural test sees the wrong point.
#[test]
fn a_wrong_point_is_rejected_where_the_friction_force_is_zero() {
    let at_top = BALL.replace("theta0 = 0.3", "theta0 = 0.0");
    let wrong = replace_nth(&at_top, r#"at = "v + cross(w, rho)""#, r#"at = "v""#, 0);
    let e = errors("ball_at_centre_top.toml", &wrong);
    assert!(e.contains("cannot produce the constraint force in mode `rolling`"), "{e}");
}

#[test]
fn a_tangential_direction_on_a_circle_is_rejected() {
    let source = particle_on_circle();
    let wrong = source.replace(r#"direction = "n""#, r#"direction = "[-n[1], n[0]]""#);
    assert_ne!(wrong, source);
    let e = errors("particle_tangent.toml", &wrong);
    assert!(e.contains("the declared reactions of contact `circle` cannot produce the constraint force in mode `sliding`: residual 1.0e0 (relative)"), "{e}");
}

/// A bilateral constraint with no reaction (here the ball's `roll`, outside the contact, which
/// holds `touch` only): the reaction `N` along the normal is checked against `touch` only, and
/// passes; along a horizontal direction it still fails.
#[test]
fn a_partly_covered_mode_is_checked_on_its_covered_rows() {
    let partly = BALL
        .replace(
            r#"constraints = ["touch", "roll"]
gap"#,
            r#"constraints = ["touch"]
gap"#,
        )
        .replace(
            r#"[[reactions]]
name = "Fc"
contact = "sphere"
constraints = ["touch", "roll"]
at = "v + cross(w, rho)"
holds = "dot(Fc, n) >= 0"
"#,
            "",
        );
    assert!(!partly.contains("Fc"));
    let report =
        mechgen_codegen::check_model("ball_partly.toml", &partly).unwrap_or_else(|e| panic!("{e}"));
    let rolling =
        report.reaction_fits.iter().find(|f| f.mode == "rolling").expect("rolling is checked");
    assert!(!rolling.covered);
    assert!(rolling.largest() <= 1e-12, "{rolling:?}");
    let wrong = partly.replace(r#"direction = "n""#, r#"direction = "[n[0], n[1], 0.0]""#);
    let e = errors("ball_partly_horizontal.toml", &wrong);
    assert!(e.contains("cannot produce the constraint force in mode `rolling`"), "{e}");
}

/// Every model file of `models/` with reactions passes, with its largest residual printed
/// (`cargo test -p mechgen-codegen --test it reaction_check -- --nocapture`).
#[test]
fn the_models_pass_with_a_margin() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut checked = 0;
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    for file in files {
        let source = std::fs::read_to_string(&file).unwrap();
        if !source.contains("[[reactions]]") {
            continue;
        }
        let path = file.display().to_string();
        let report = mechgen_codegen::check_model(&path, &source).unwrap_or_else(|e| panic!("{e}"));
        for f in &report.reaction_fits {
            println!(
                "{:<20} {:<14} (state of {:<6}) covered {:<5} λ-based {:<9} structural {}",
                report.name,
                f.mode,
                f.state_of,
                f.covered,
                f.force.map_or("-".to_string(), |r| format!("{r:.1e}")),
                f.contacts
                    .iter()
                    .map(|(c, r)| format!("{c} {r:.1e}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            assert!(
                f.largest() <= 1e-10,
                "{}: mode {} residual {:e}",
                report.name,
                f.mode,
                f.largest()
            );
        }
        checked += report.reaction_fits.len();
    }
    assert!(checked >= 9, "only {checked} modes checked");
}
