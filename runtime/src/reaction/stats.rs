//! The figures of one reaction solve ([`ReactionStats`]): rows, rank, the consistency residual
//! and the backward error ([`BackwardError`]), kept squared until they are read.

/// Figures of one reaction computation.
///
/// The residuals are kept squared, and the backward error as its numerator and denominator:
/// their square roots and the quotient are taken only when they are read
/// ([`residual`](Self::residual), [`residual_rel`](Self::residual_rel)). A square root or a
/// division at the end of the solve costs a noticeable part of a small right-hand side, which
/// needs neither: the figures are read at accepted states only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReactionStats {
    /// Active rows `m`.
    pub rows: usize,
    /// Numerical rank of `A` (of `G`).
    pub rank: usize,
    /// `|G λ − c|₂²`.
    pub residual_sq: f64,
    /// The backward error of the equilibrated system ([`residual_rel`](Self::residual_rel)).
    pub backward: BackwardError,
    /// Whether formula (2.5) was used: a pivot search in this call, or rows left out of the basis.
    pub pivoted: bool,
}

impl ReactionStats {
    /// The figures of a mode without constraint rows.
    pub const UNCONSTRAINED: ReactionStats = ReactionStats {
        rows: 0,
        rank: 0,
        residual_sq: 0.0,
        backward: BackwardError { residual_sq: 0.0, scale_sq: 0.0, rhs_sq: 0.0 },
        pivoted: false,
    };

    /// `|G λ − c|₂`.
    pub fn residual(&self) -> f64 {
        self.residual_sq.sqrt()
    }

    /// The backward error `|Ĝ μ − ĉ| / ((tr Ĝ)² |μ|² + |ĉ|²)^{1/2}` of the equilibrated system
    /// (0 when all are 0): a few ε for a consistent solve, O(1) for contradictory constraints.
    pub fn residual_rel(&self) -> f64 {
        self.residual_rel_sq().sqrt()
    }

    /// The square of [`residual_rel`](Self::residual_rel).
    pub fn residual_rel_sq(&self) -> f64 {
        self.backward.squared()
    }

    /// The residual against the right-hand side alone, `|Ĝ μ − ĉ| / |ĉ|` (equilibrated; 0 when
    /// both are 0, infinite for a residual with `ĉ = 0`): the error of the constraint
    /// accelerations `A u̇ − b` relative to what they should be. Unlike the backward error it is
    /// not made small by a huge `λ`: near a singular configuration a solve can be backward stable
    /// and still leave the constraint accelerations wrong by O(1).
    pub fn residual_rhs_rel(&self) -> f64 {
        let b = &self.backward;
        if b.rhs_sq > 0.0 {
            (b.residual_sq / b.rhs_sq).sqrt()
        } else if b.residual_sq == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }
}

/// The backward error of the consistency test (`residual.rs`) as the squares of its numerator,
/// `|Ĝ μ − ĉ|²`, and denominator, `(tr Ĝ)² |μ|² + |ĉ|²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BackwardError {
    pub residual_sq: f64,
    pub scale_sq: f64,
    /// `|ĉ|²`, the right-hand side's part of `scale_sq`.
    pub rhs_sq: f64,
}

impl BackwardError {
    /// The squared backward error: the quotient, 0 for a zero residual over a zero (or NaN)
    /// scale, infinite for a nonzero one.
    pub fn squared(&self) -> f64 {
        if self.scale_sq > 0.0 {
            self.residual_sq / self.scale_sq
        } else if self.residual_sq == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    }

    /// Whether [`squared`](Self::squared) is NaN, told without the division: only a quotient
    /// can be (the other branches are constants), and `x / y` with `y > 0` is NaN exactly when
    /// `x` is NaN or both are infinite.
    pub fn is_nan(&self) -> bool {
        self.scale_sq > 0.0
            && (self.residual_sq.is_nan()
                || (self.residual_sq.is_infinite() && self.scale_sq.is_infinite()))
    }
}

#[cfg(test)]
mod tests {
    use super::BackwardError;

    #[test]
    fn backward_error_is_nan_exactly_when_its_quotient_is() {
        let values = [
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            1e-300,
            0.5,
            1.0,
            3.0,
            1e300,
            f64::MAX,
            f64::INFINITY,
            -1.0,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for &residual_sq in &values {
            for &scale_sq in &values {
                let b = BackwardError { residual_sq, scale_sq, rhs_sq: scale_sq };
                assert_eq!(b.is_nan(), b.squared().is_nan(), "{b:?}");
            }
        }
    }
}
