//! Scenes leave out the coordinates that nothing they keep depends on: the knife edge's heading
//! scene integrates theta alone (x and y enter only the energy output it leaves out) and moves
//! exactly as the full knife edge does; the sphere's S2 scene needs all of X, Y, Z; and a scene
//! whose coordinates are needed only through another coordinate's rate keeps them (the fixed
//! point), renumbered.

use crate::common::{model, simulate};
use mechgen_codegen::GraphModel;
use mechgen_models::{knife_edge, knife_edge_heading};
use mechgen_runtime::{Control, DynModel, Model, ModelInfo, RunSummary, SimOptions, Summary};

fn options(info: &ModelInfo, mode: &str, t_end: f64) -> SimOptions {
    // Tight tolerances: the two models' error norms differ (the scene has fewer components), so
    // their step sequences do too; both must then be far more accurate than the comparison.
    SimOptions {
        mode: info.mode_index(mode).unwrap(),
        t_end,
        rtol: 1e-12,
        atol: 1e-12,
        ..Default::default()
    }
}

fn run(model: &dyn DynModel, mode: &str, t_end: f64) -> RunSummary {
    let opts = options(model.info(), mode, t_end);
    simulate(model, &opts, |_, _, _, _| Control::Continue).unwrap_or_else(|e| panic!("{e}"))
}

/// A model's expression graph, evaluated directly, runs as itself (a concrete `Model`): it has
/// no registry entry behind `dyn DynModel`, and it is one type whatever the model file, so its
/// run machinery is compiled once in this binary.
fn run_graph<'a>(model: &GraphModel<'a>, mode: &str, t_end: f64) -> Summary<GraphModel<'a>> {
    let opts = options(model.info(), mode, t_end);
    mechgen_runtime::simulate(model, &opts, |_, _, _, _| Control::Continue)
        .unwrap_or_else(|e| panic!("{e}"))
}

fn file(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

fn pruned_coordinates(path: &str) -> Vec<String> {
    let source = std::fs::read_to_string(path).unwrap();
    mechgen_codegen::check_model(path, &source).unwrap_or_else(|e| panic!("{e}")).pruned.coordinates
}

#[test]
fn knife_edge_heading_integrates_theta_only() {
    assert_eq!(knife_edge::NQ, 3);
    assert_eq!(knife_edge_heading::NQ, 1);
    assert_eq!(knife_edge_heading::INFO.coordinates, ["theta"]);
    assert_eq!(knife_edge_heading::INFO.velocities, knife_edge::INFO.velocities);
    assert!(knife_edge_heading::INFO.outputs.is_empty());
}

#[test]
fn knife_edge_heading_moves_like_the_knife_edge() {
    let full = run(&*model("knife_edge"), "all", 2.0);
    let heading = run(&*model("knife_edge_heading"), "all", 2.0);
    assert_eq!((full.t, heading.t), (2.0, 2.0));
    let theta = full.q[knife_edge::INFO.coordinates.iter().position(|&c| c == "theta").unwrap()];
    println!(
        "theta: full {theta:.15}, scene {:.15}; u: full {:?}, scene {:?}",
        heading.q[0],
        full.u.as_slice(),
        heading.u.as_slice()
    );
    assert!((heading.q[0] - theta).abs() < 1e-10, "theta {} vs {theta}", heading.q[0]);
    assert!((theta - 4.0).abs() < 1e-10, "theta = omega t = {theta}");
    for (name, (a, b)) in
        knife_edge::INFO.velocities.iter().zip(full.u.iter().zip(heading.u.iter()))
    {
        assert!((a - b).abs() < 1e-10, "{name}: full {a}, scene {b}");
    }
    assert!(heading.max_constraint_residual.velocity < 1e-9);
}

#[test]
fn check_reports_the_coordinates_left_out() {
    assert_eq!(pruned_coordinates(&file("knife_edge_heading_scene.toml")), ["x", "y"]);
    // X, Y, Z all enter the constraints of S2.
    assert!(pruned_coordinates(&file("sphere_s2_scene.toml")).is_empty());
    // A model file keeps every coordinate: its CSV and JSON output list them.
    assert!(pruned_coordinates(&file("knife_edge.toml")).is_empty());
}

/// A scene keeps the invariants it names (default: all). The knife edge's heading scene names
/// none, since the energy reads `x`; the sphere's S2 scene keeps the model's energy invariant.
#[test]
fn scenes_keep_the_invariants_they_name() {
    let check = |rel: &str| {
        let path = file(rel);
        let source = std::fs::read_to_string(&path).unwrap();
        mechgen_codegen::check_model(&path, &source).unwrap_or_else(|e| panic!("{e}"))
    };
    assert_eq!(check("knife_edge_heading_scene.toml").pruned.invariants, ["energy"]);
    assert!(knife_edge_heading::INFO.invariants.is_empty());
    assert_eq!(knife_edge::INFO.invariants.iter().map(|i| i.name).collect::<Vec<_>>(), ["energy"]);
    assert!(check("sphere_s2_scene.toml").pruned.invariants.is_empty());
    let (scene, model) = (
        mechgen_models::sphere_s2::INFO.invariants,
        mechgen_models::sphere_skew_lines::INFO.invariants,
    );
    assert_eq!(
        (scene.len(), scene[0].name, scene[0].tolerance, scene[0].absolute),
        (1, model[0].name, model[0].tolerance, model[0].absolute)
    );
}

/// `c` is read only by the constraint of the mode the scene leaves out; `a` only by the rate of
/// `b`, which the force and the output read. The scene keeps `a` and `b` (renumbered 0 and 1)
/// and drops `c` and, with it, the constraint `pin`.
const CHAIN: &str = r#"
[model]
name = "chain"
doc = "Coordinates needed through a rate."

[parameters]
m = 2.0
k = 3.0

[coordinates]
c = "vc"
a = "va"
b = "(1.0 + a.powi(2)) * vb"

[velocities]
u = ["vc", "va", "vb"]

[dynamics]
mass = "diag(m, m, m)"
force = ["0.0", "-k", "-k * b.sin()"]

[[constraints]]
name = "pin"
position = "c"

[modes]
moving = []
pinned = ["pin"]

[initial]
q = { c = 0.0, a = 0.5, b = 0.25 }
u = { vc = 0.0, va = 1.0, vb = 0.5 }

[outputs]
bo = "b + vb"
"#;

const CHAIN_SCENE: &str = r#"
name = "chain_moving"
model = "chain.toml"

[scene]
modes = ["moving"]
"#;

#[test]
fn coordinates_needed_through_rates_are_kept_and_renumbered() {
    let dir = std::env::temp_dir().join(format!("mechgen_scene_pruning_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (model_path, scene_path) = (dir.join("chain.toml"), dir.join("chain_scene.toml"));
    std::fs::write(&model_path, CHAIN).unwrap();
    std::fs::write(&scene_path, CHAIN_SCENE).unwrap();
    let (model_path, scene_path) =
        (model_path.display().to_string(), scene_path.display().to_string());

    let full = mechgen_codegen::load(&model_path, CHAIN).unwrap_or_else(|e| panic!("{e}"));
    let scene = mechgen_codegen::load(&scene_path, CHAIN_SCENE).unwrap_or_else(|e| panic!("{e}"));
    let report =
        mechgen_codegen::check_model(&scene_path, CHAIN_SCENE).unwrap_or_else(|e| panic!("{e}"));
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(full.model().coordinates, ["c", "a", "b"]);
    assert_eq!(scene.model().coordinates, ["a", "b"]);
    assert_eq!(scene.model().pruned.coordinates, ["c"]);
    assert_eq!(scene.model().pruned.constraints, ["pin"]);
    assert!(scene.model().constraints.is_empty());
    assert_eq!((report.nq, report.pruned.coordinates.clone()), (2, vec!["c".to_string()]));

    let (full_derived, scene_derived) = (full.derive().unwrap(), scene.derive().unwrap());
    let (full_model, scene_model) = (full_derived.graph_model(), scene_derived.graph_model());
    let (f, s) = (run_graph(&full_model, "moving", 2.0), run_graph(&scene_model, "moving", 2.0));
    println!(
        "full q {:?} u {:?}; scene q {:?} u {:?}",
        f.q.as_slice(),
        f.u.as_slice(),
        s.q.as_slice(),
        s.u.as_slice()
    );
    for (x, y) in f.q.as_slice()[1..].iter().zip(s.q.as_slice()) {
        assert!((x - y).abs() < 1e-10, "q: full {x}, scene {y}");
    }
    for (x, y) in f.u.iter().zip(s.u.iter()) {
        assert!((x - y).abs() < 1e-10, "u: full {x}, scene {y}");
    }
    // The output reads b (now index 1) and vb.
    let mut out = [0.0];
    scene_model.outputs(s.t, &s.q, &s.u, &mut out);
    assert!((out[0] - (s.q[1] + s.u[2])).abs() < 1e-14, "{out:?}");
}
