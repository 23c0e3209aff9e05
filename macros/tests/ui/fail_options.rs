// Wrong options: each error is on what is wrong (the options are read before the file).
mechgen_macros::model!("pendulum.toml", modul = pendulum_2);

mechgen_macros::model!("pendulum.toml", module = pendulum_2, module = pendulum_3);

mechgen_macros::model!("pendulum.toml", module = crate);

mechgen_macros::model!("pendulum.toml", piece_ops = 0);

fn main() {}
