//! Double-double arithmetic: a number is the unevaluated sum `hi + lo` of two `f64` with
//! `|lo| ≤ ulp(hi)/2`, which carries about 106 significant bits (unit round-off `2⁻¹⁰⁴ ≈ 5e-32`
//! for the operations here, a few units of it after each one).
//!
//! It exists to compute reference values of the reaction formulas (see
//! [`conditioning`](super::conditioning)) from the same `f64` inputs as the `f64` code under test,
//! with 16 more decimal digits to spare: enough to measure an `f64` error of `cond · ε` for
//! condition numbers up to about 1e16 with a reference that is itself accurate to `cond · 1e-32`.
//!
//! The error-free transformations are the classical ones: Knuth's two-sum (no precondition on the
//! magnitudes), Dekker's fast two-sum (`|a| ≥ |b|`), and the two-product through a fused
//! multiply-add (`a·b − fl(a·b)` is exact in `f64` and `mul_add` computes it with one rounding,
//! which is what makes it exact). Addition is the "accurate" (IEEE-style) variant that adds the low
//! parts with their own error terms, so that `(1 + 2⁻⁶⁰) − 1` is exact and catastrophic
//! cancellation does not lose the low word.

use std::fmt;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A double-double number `hi + lo`, normalized so that `hi = fl(hi + lo)`.
///
/// The derived ordering compares `hi` first and `lo` second, which is the numerical order for
/// normalized values: two values with different `hi` cannot be reordered by their `lo` parts,
/// since `|lo| ≤ ulp(hi)/2`.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd, Default)]
pub struct Dd {
    pub hi: f64,
    pub lo: f64,
}

/// `s + e = a + b` exactly, `s = fl(a + b)` (Knuth; any magnitudes).
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    let e = (a - (s - bb)) + (b - bb);
    (s, e)
}

/// `s + e = a + b` exactly when `|a| ≥ |b|` (or `a = 0`) (Dekker); cheaper than [`two_sum`].
#[inline]
fn fast_two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let e = b - (s - a);
    (s, e)
}

/// `p + e = a · b` exactly, `p = fl(a · b)`: the fused multiply-add rounds `a·b − p` only once,
/// and that difference is representable, so `e` is exact (barring underflow).
#[inline]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    let e = a.mul_add(b, -p);
    (p, e)
}

fn add_dd(a: Dd, b: Dd) -> Dd {
    let (s, e) = two_sum(a.hi, b.hi);
    let (t, f) = two_sum(a.lo, b.lo);
    let (s, e) = fast_two_sum(s, e + t);
    let (hi, lo) = fast_two_sum(s, e + f);
    Dd { hi, lo }
}

fn mul_dd(a: Dd, b: Dd) -> Dd {
    let (p, e) = two_prod(a.hi, b.hi);
    // The product of the low words (`a.lo · b.lo`, about 2⁻¹⁰⁶ relative) is below the precision kept.
    let e = e + (a.hi * b.lo + a.lo * b.hi);
    let (hi, lo) = fast_two_sum(p, e);
    Dd { hi, lo }
}

fn div_dd(a: Dd, b: Dd) -> Dd {
    // Long division, one f64 quotient digit at a time: each correction step removes the
    // remainder's leading 53 bits, and three digits cover the ~106 bits plus rounding.
    let q1 = a.hi / b.hi;
    let r = a - b * q1;
    let q2 = r.hi / b.hi;
    let r = r - b * q2;
    let q3 = r.hi / b.hi;
    let (hi, lo) = fast_two_sum(q1, q2);
    Dd { hi, lo } + Dd::from(q3)
}

impl Dd {
    pub const ZERO: Dd = Dd { hi: 0.0, lo: 0.0 };
    pub const ONE: Dd = Dd { hi: 1.0, lo: 0.0 };

    /// The value `hi + lo` for any pair (not necessarily normalized), normalized.
    pub fn new(hi: f64, lo: f64) -> Dd {
        let (hi, lo) = two_sum(hi, lo);
        Dd { hi, lo }
    }

    /// The exact product of two `f64` as a double-double.
    pub fn from_product(a: f64, b: f64) -> Dd {
        let (hi, lo) = two_prod(a, b);
        Dd { hi, lo }
    }

    /// Rounded to the nearest `f64` (up to a tie broken by `lo`, which normalization already did).
    pub fn to_f64(self) -> f64 {
        self.hi + self.lo
    }

    pub fn abs(self) -> Dd {
        if self.hi < 0.0 || (self.hi == 0.0 && self.lo < 0.0) {
            -self
        } else {
            self
        }
    }

    /// Square root: the `f64` root refined by one Newton step `y + (x − y²)/(2y)` in double-double,
    /// which doubles the 53 correct bits. NaN for negative input, like `f64::sqrt`.
    pub fn sqrt(self) -> Dd {
        if self.hi == 0.0 {
            return Dd::ZERO;
        }
        if self.hi < 0.0 {
            return Dd::from(f64::NAN);
        }
        let y = Dd::from(self.hi.sqrt());
        y + (self - y * y) / (y * 2.0)
    }

    pub fn is_finite(self) -> bool {
        self.hi.is_finite() && self.lo.is_finite()
    }
}

impl From<f64> for Dd {
    fn from(x: f64) -> Dd {
        Dd { hi: x, lo: 0.0 }
    }
}

impl fmt::Display for Dd {
    /// Shows both words, so that the extra precision is visible in test output.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:e} + {:e}", self.hi, self.lo)
    }
}

impl Neg for Dd {
    type Output = Dd;
    fn neg(self) -> Dd {
        Dd { hi: -self.hi, lo: -self.lo }
    }
}

impl Add for Dd {
    type Output = Dd;
    fn add(self, rhs: Dd) -> Dd {
        add_dd(self, rhs)
    }
}

impl Sub for Dd {
    type Output = Dd;
    fn sub(self, rhs: Dd) -> Dd {
        add_dd(self, -rhs)
    }
}

impl Mul for Dd {
    type Output = Dd;
    fn mul(self, rhs: Dd) -> Dd {
        mul_dd(self, rhs)
    }
}

impl Div for Dd {
    type Output = Dd;
    fn div(self, rhs: Dd) -> Dd {
        div_dd(self, rhs)
    }
}

impl Add<f64> for Dd {
    type Output = Dd;
    fn add(self, rhs: f64) -> Dd {
        add_dd(self, Dd::from(rhs))
    }
}

impl Sub<f64> for Dd {
    type Output = Dd;
    fn sub(self, rhs: f64) -> Dd {
        add_dd(self, Dd::from(-rhs))
    }
}

impl Mul<f64> for Dd {
    type Output = Dd;
    fn mul(self, rhs: f64) -> Dd {
        mul_dd(self, Dd::from(rhs))
    }
}

impl Div<f64> for Dd {
    type Output = Dd;
    fn div(self, rhs: f64) -> Dd {
        div_dd(self, Dd::from(rhs))
    }
}

impl AddAssign for Dd {
    fn add_assign(&mut self, rhs: Dd) {
        *self = *self + rhs;
    }
}

impl SubAssign for Dd {
    fn sub_assign(&mut self, rhs: Dd) {
        *self = *self - rhs;
    }
}

impl MulAssign for Dd {
    fn mul_assign(&mut self, rhs: Dd) {
        *self = *self * rhs;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `|x − y|` as a double-double, rounded (the difference of close values is exact enough).
    fn diff(x: Dd, y: Dd) -> f64 {
        (x - y).abs().to_f64()
    }

    #[test]
    fn low_word_survives_cancellation() {
        let tiny = 2f64.powi(-60);
        let x = Dd::ONE + tiny;
        assert_eq!(x, Dd { hi: 1.0, lo: tiny });
        assert_eq!((x - 1.0).to_f64(), tiny);
        // f64 alone loses it.
        assert_eq!((1.0 + tiny) - 1.0, 0.0);
    }

    #[test]
    fn exact_products() {
        // (1 + 2⁻³⁰)² = 1 + 2⁻²⁹ + 2⁻⁶⁰: 61 bits, exact in double-double.
        let h = 2f64.powi(-30);
        let x = Dd::from(1.0 + h) * Dd::from(1.0 + h);
        assert_eq!(x.hi, 1.0 + 2.0 * h);
        assert_eq!(x.lo, h * h);
        assert_eq!(Dd::from_product(1.0 + h, 1.0 - h), Dd { hi: 1.0, lo: -h * h });
    }

    #[test]
    fn third_times_three() {
        let third = Dd::ONE / 3.0;
        assert!(diff(third * 3.0, Dd::ONE) < 1e-32, "{}", third * 3.0 - 1.0);
        // The low word holds the next 53 bits of 1/3 (f64's 1/3 is below 1/3 by 1/(3·2⁵⁴)).
        assert!((third.lo - 1.0 / (3.0 * 2f64.powi(54))).abs() < 1e-32);
    }

    #[test]
    fn sqrt_two() {
        let r = Dd::from(2.0).sqrt();
        assert!(diff(r * r, Dd::from(2.0)) < 1e-31, "{}", r * r - 2.0);
        assert_eq!(Dd::from(4.0).sqrt(), Dd::from(2.0));
        assert_eq!(Dd::ZERO.sqrt(), Dd::ZERO);
        assert!(Dd::from(-1.0).sqrt().hi.is_nan());
    }

    #[test]
    fn ordering_and_abs() {
        let a = Dd::ONE + 2f64.powi(-70);
        assert!(a > Dd::ONE);
        assert!(Dd::ONE - 2f64.powi(-70) < Dd::ONE);
        assert_eq!((-a).abs(), a);
        assert!(Dd::new(0.0, -1e-40).abs() > Dd::ZERO);
    }

    /// Identities that hold exactly in real arithmetic, on pseudo-random operands spanning
    /// several decades (a fixed xorshift generator: reproducible, no dependency).
    #[test]
    fn random_identities() {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            let mut sample = || {
                let mantissa = 2.0 * next() - 1.0;
                let low = (2.0 * next() - 1.0) * 1e-17 * mantissa.abs();
                Dd::new(mantissa, low) * 10f64.powi((next() * 12.0) as i32 - 6)
            };
            let (a, b, c) = (sample(), sample(), sample());
            let scale = a.abs().to_f64().max(b.abs().to_f64()).max(c.abs().to_f64());
            // Addition: (a + b) − b = a; error relative to the larger operand.
            assert!(diff((a + b) - b, a) <= 1e-31 * scale, "{a} {b}");
            // Multiplication and division are inverse to each other.
            assert!(diff((a * b) / b, a) <= 1e-31 * a.abs().to_f64(), "{a} {b}");
            // Distributivity: a (b + c) = ab + ac, up to the cancellation in b + c and ab + ac.
            let lhs = a * (b + c);
            let rhs = a * b + a * c;
            let size = a.abs().to_f64() * (b.abs().to_f64() + c.abs().to_f64());
            assert!(diff(lhs, rhs) <= 1e-31 * size, "{a} {b} {c}");
            // sqrt(a²) = |a|.
            assert!(diff((a * a).sqrt(), a.abs()) <= 1e-31 * a.abs().to_f64(), "{a}");
        }
    }
}
