// A path that names no file: the error says where the path is resolved from.
mechgen_macros::model!("models/no_such_model.toml");

fn main() {}
