//! Writes one member of a model family (`mechgen_codegen::family`) to standard output, to be
//! read by `mechgen check` or `mechgen run`:
//!
//! ```sh
//! cargo run --release -p mechgen-codegen --example family -- pendulums 100 > pendulums_100.toml
//! ```
//!
//! Families: `n_link_cart`, `pendulums`, `redundant_pendulum`, `loop_chain`.

use mechgen_codegen::family;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: family n_link_cart|pendulums|redundant_pendulum|loop_chain N";
    let [name, n] = args.as_slice() else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let n: usize = match n.parse() {
        Ok(n) if n >= 1 => n,
        _ => {
            eprintln!("not a size (at least 1): {n}\n{usage}");
            std::process::exit(2);
        }
    };
    let text = match name.as_str() {
        "n_link_cart" => family::n_link_cart(n),
        "pendulums" => family::pendulums(n),
        "redundant_pendulum" => family::redundant_pendulum(n),
        "loop_chain" => family::loop_chain(n),
        other => {
            eprintln!("unknown family: {other}\n{usage}");
            std::process::exit(2);
        }
    };
    print!("{text}");
}
