//! The wall time of each stage of the generator ([`crate::load`] and the stages after it), which
//! every stage adds to and [`crate::CheckReport`] shows.

/// Wall time of each stage so far, in seconds (0 for a stage not run yet).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Reading the TOML and checking the declarations ([`crate::load`]).
    pub parse: f64,
    /// Differentiation and the per-mode rows ([`crate::Checked::derive`]).
    pub derive: f64,
    /// The checks at the initial state ([`crate::Derived::verify`]).
    pub check: f64,
    /// Emission of the Rust source ([`crate::Verified::emit`]).
    pub emit: f64,
}

impl Timings {
    pub fn total(&self) -> f64 {
        self.parse + self.derive + self.check + self.emit
    }
}
