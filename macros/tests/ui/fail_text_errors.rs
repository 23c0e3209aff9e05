// Two errors in a model's text, each its own compiler error located inside the string: an
// unknown name, and a constraint of a mode that does not exist.
mechgen_macros::model! {
    r#"
[model]
name = "two_errors"

[coordinates]
x = "v"

[velocities]
u = ["v"]

[dynamics]
mass = "diag(1)"
force = ["-k * x"]

[modes]
moving = ["no_such_constraint"]

[initial]
fixed = ["x"]
q = { x = 1 }
u = { v = 0 }
"#
}

fn main() {}
