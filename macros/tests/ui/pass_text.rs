// A model's text compiles to a module whose model runs.
use mechgen_runtime::Model;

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
"#
}

fn main() {
    let model = oscillator::Model::default();
    assert_eq!(model.info().name, "oscillator");
    assert_eq!(model.params().k, 4.0);
}
