//! Prints the generated source of one model file: `cargo run -p mechgen-codegen --example generate -- models/pendulum.toml`.
fn main() {
    let path = std::env::args().nth(1).expect("usage: generate MODEL.toml");
    let source = std::fs::read_to_string(&path).expect("readable model file");
    match mechgen_codegen::generate(&path, &source) {
        Ok(g) => print!("{}", g.source),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    }
}
