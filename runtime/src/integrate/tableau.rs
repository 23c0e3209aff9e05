//! The data of an explicit Runge–Kutta method as the driver in [`super::runge_kutta`] runs it: the
//! Butcher tableau (`c`, `A`, `b`), the error estimator, the continuous extension (its extra
//! stages, its coefficients and the form of its polynomial) and the exponent of the step size
//! controller. The methods' own data are in [`super::dopri5`] and [`super::dop853`].
//!
//! Stages are numbered from 0 here (stage 0 is `f(t, x)`, the previous step's last by FSAL). The
//! stage after the tableau's own, index `stages.len() + 1`, is `f(t_new, x_new)` (FSAL): the
//! dense output's end slope and the next step's stage 0. Extra stages of the dense output follow
//! it, evaluated for accepted steps only.

/// A sparse row of coefficients: `(stage index, coefficient)` of the non-zero entries, in the
/// order in which the driver sums them (`Σ a_j k_j` from the first entry on, left to right).
pub type Row = &'static [(usize, f64)];

/// A stage after the first: node `c` and its row of `A` over earlier stages; `k = f(t + c·h,
/// x + h Σ a_j k_j)` (at `t_new` exactly when `c = 1`).
pub type Stage = (f64, Row);

/// An explicit Runge–Kutta method with an embedded error estimate and a continuous extension.
#[derive(Clone, Copy, Debug)]
pub struct Tableau {
    /// Order of the solution: the exponent of the initial step heuristic (`HINIT`).
    pub order: u32,
    /// Stages 1..=s−1 (stage 0 is `f(t, x)`).
    pub stages: &'static [Stage],
    /// How a row of a single coefficient is applied: `true` forms `x + (h·a)·k`, `false`
    /// `x + h·(a·k)` as every longer row. (`dopri5.f` writes its stage 2 as `Y+H*A21*K1`, the
    /// port of `dop853.f` as the others; kept so that results are the same bit for bit.)
    pub prescale_single_terms: bool,
    /// Weights of the solution: `x_new = x + h Σ b_j k_j`.
    pub b: Row,
    pub error: ErrorEstimate,
    /// The step size controller's exponent `expo1 = expo.0 − β·expo.1` (Hairer's `EXPO1`).
    pub expo: (f64, f64),
    pub dense: DenseTableau,
}

/// The error estimate of a step, a scaled RMS norm with weights
/// `sk_i = atol + rtol·max(|x_i|, |x_new_i|)`.
#[derive(Clone, Copy, Debug)]
pub enum ErrorEstimate {
    /// `‖h Σ e_j k_j‖` with `e = b − b̂` (`dopri5.f`); may use the FSAL stage, which is then
    /// evaluated for every attempted step.
    Embedded(Row),
    /// `dop853.f`'s combination of a 5th-order (`er = b − b̂`) and a 3rd-order (`b − bhh`)
    /// difference: with their squared scaled sums `err5`, `err3`,
    /// `err = |h| · err5 / sqrt(n · (err5 + 0.01 · err3))`.
    Combined { er: Row, bhh: Row },
}

/// The continuous extension of a step.
#[derive(Clone, Copy, Debug)]
pub struct DenseTableau {
    pub form: DenseForm,
    /// Stages evaluated for accepted steps only, after the FSAL stage: `(c, row)`, at `t + c·h`.
    pub stages: &'static [Stage],
    /// The coefficients after the four of the cubic Hermite part: `h Σ d_j k_j` each.
    pub rows: &'static [Row],
}

/// The polynomial of a continuous extension, in Hairer's notation (θ = (t − t_old)/(t_new −
/// t_old), θ₁ = 1 − θ, `r` the coefficients `rcont`):
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DenseForm {
    /// `CONTD5`: `r₀ + θ(r₁ + θ₁(r₂ + θ(r₃ + θ₁ r₄)))` with `r₀ = x_old`, `r₁ = x_new − x_old`.
    Contd5,
    /// `CONTD8`: `θ₁ r₀ + θ r₁ + θθ₁(r₂ + θ(r₃ + θ₁(r₄ + θ(r₅ + θ₁(r₆ + θ r₇)))))` with
    /// `r₀ = x_old`, `r₁ = x_new` (so that both ends are exact).
    Contd8,
}

impl Tableau {
    /// Index of the FSAL stage `f(t_new, x_new)`.
    pub const fn fsal(&self) -> usize {
        self.stages.len() + 1
    }

    /// Number of stage vectors a step needs.
    pub const fn stage_count(&self) -> usize {
        self.fsal() + 1 + self.dense.stages.len()
    }

    /// Number of dense-output coefficient vectors.
    pub const fn dense_count(&self) -> usize {
        4 + self.dense.rows.len()
    }

    /// Whether the error estimate needs the FSAL stage (then it is evaluated for every attempted
    /// step, else for accepted steps only).
    pub const fn error_needs_fsal(&self) -> bool {
        match self.error {
            ErrorEstimate::Embedded(row) => {
                let mut j = 0;
                while j < row.len() {
                    if row[j].0 == self.fsal() {
                        return true;
                    }
                    j += 1;
                }
                false
            }
            ErrorEstimate::Combined { .. } => false,
        }
    }

    /// Whether the last evaluation of `f` before the observer sees an accepted step is
    /// `f(t_new, x_new)`: there are no dense-output stages after it.
    pub const fn rhs_at_accepted_state(&self) -> bool {
        self.dense.stages.is_empty()
    }
}
