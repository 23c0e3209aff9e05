#![allow(dead_code)]
pub mod circle;
pub mod pendulum;

/// A small deterministic PRNG (SplitMix64), so the tests need no `rand` crate.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// `A'G⁺c` of `M u̇ = F + A'λ`, `A u̇ = b` (`G = A M⁻¹A'`, `c = b − A M⁻¹F`), with `G⁺` from
/// the eigen-decomposition (eigenvalues below 1e-10 of the largest dropped): an independent
/// reference for the reaction solve.
pub fn pseudo_inverse_reaction(
    mass: &mechgen_runtime::nalgebra::DMatrix<f64>,
    force: &mechgen_runtime::nalgebra::DVector<f64>,
    a: &mechgen_runtime::nalgebra::DMatrix<f64>,
    b: &mechgen_runtime::nalgebra::DVector<f64>,
) -> mechgen_runtime::nalgebra::DVector<f64> {
    let minv = mass.clone().try_inverse().unwrap();
    let g = a * &minv * a.transpose();
    let c = b - a * (&minv * force);
    let eig = mechgen_runtime::nalgebra::SymmetricEigen::new(g.clone());
    let top = eig.eigenvalues.amax();
    let mut pinv = mechgen_runtime::nalgebra::DMatrix::zeros(g.nrows(), g.nrows());
    for k in 0..g.nrows() {
        let e = eig.eigenvalues[k];
        if e > 1e-10 * top {
            let v = eig.eigenvectors.column(k);
            pinv += (v * v.transpose()) / e;
        }
    }
    a.transpose() * (pinv * c)
}
