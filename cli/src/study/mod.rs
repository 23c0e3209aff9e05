//! The study commands, whose work is mechgen-studies': `work-precision`, `bench`, `stress` and
//! `paper`, each with its options (parsed here with the rest of the command line) and its output.

pub mod bench;
pub mod paper;
pub mod stress;
pub mod values;
pub mod work_precision;
