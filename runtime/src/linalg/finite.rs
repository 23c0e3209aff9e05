//! The finiteness test of the hot path.

/// Whether every entry of `xs` is finite (neither NaN nor infinite).
///
/// `x · 0` is zero for a finite `x` and NaN otherwise; the products are summed in four
/// independent lanes, which the compiler vectorizes, where a chain of `is_finite` tests (each a
/// branch, or a NaN-respecting comparison) it does not. On the 25 entries of a reaction kernel's
/// `G` it is faster; on a short vector, whose branches the processor predicts, it is not (a state
/// of 9 entries was measured slower), so `ModeRhs` keeps `is_finite`.
#[inline(always)]
pub fn all_finite(xs: &[f64]) -> bool {
    let mut probe = [0.0f64; 4];
    let mut chunks = xs.chunks_exact(4);
    for chunk in &mut chunks {
        for j in 0..4 {
            probe[j] += chunk[j] * 0.0;
        }
    }
    for (p, x) in probe.iter_mut().zip(chunks.remainder()) {
        *p += x * 0.0;
    }
    probe.iter().all(|&p| p == 0.0)
}

#[cfg(test)]
mod tests {
    use super::all_finite;

    #[test]
    fn finds_any_non_finite_entry_at_any_position() {
        for n in 0..11 {
            let mut xs: Vec<f64> = (0..n).map(|i| (i as f64 - 4.0) * 1e300).collect();
            xs.iter_mut().step_by(3).for_each(|x| *x = -0.0);
            assert!(all_finite(&xs), "n = {n}");
            for k in 0..n {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut ys = xs.clone();
                    ys[k] = bad;
                    assert!(!all_finite(&ys), "n = {n}, entry {k} = {bad}");
                }
            }
        }
        assert!(all_finite(&[f64::MAX, f64::MIN, f64::MIN_POSITIVE, 5e-324]));
    }
}
