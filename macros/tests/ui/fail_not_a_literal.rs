// The argument must be one string literal.
mechgen_macros::model!(pendulum);

fn main() {}
