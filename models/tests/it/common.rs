//! Helpers shared by the tests of this binary.
#![allow(dead_code)]

/// A small deterministic PRNG (xorshift64*), so that tests need no `rand` and never flake.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Uniform in `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// Every compiled model: the command line's (`mechgen_models::models()`) and those only the tests
/// need (`mechgen_test_models::models()`).
pub fn every_model() -> impl Iterator<Item = &'static mechgen_runtime::CompiledModel> {
    mechgen_models::models().iter().chain(mechgen_test_models::models())
}
