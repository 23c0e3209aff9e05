//! How numbers and settings are written, the same in every command's output: about ten
//! significant digits for people ([`h`]), shortest round-trip digits in a table
//! ([`csv_number`]), a stabilization by its name and gains ([`stabilization_text`]).

use mechgen_runtime::Stabilization;

/// About 10 significant digits, for people.
pub fn h(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-4..1e7).contains(&a) {
        let digits = (9 - a.log10().floor() as i32).clamp(0, 15) as usize;
        let s = format!("{x:.digits$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    } else {
        format!("{x:.9e}")
    }
}

/// A CSV cell with full precision (shortest round-trip digits).
pub fn csv_number(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The stabilization for people: `none`, `baumgarte (alpha = 10, beta = 10)`, `projection`.
pub fn stabilization_text(s: &Stabilization) -> String {
    match *s {
        Stabilization::Baumgarte { alpha, beta } => {
            format!("baumgarte (alpha = {}, beta = {})", h(alpha), h(beta))
        }
        _ => s.name().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers() {
        for x in [0.1, 1.0 / 3.0, -2.5e-17, 6.02e23, 123456.789, 0.0] {
            assert_eq!(csv_number(x).parse::<f64>().unwrap(), x);
        }
        assert_eq!(csv_number(1e-20), "1e-20");
        assert_eq!(h(2.5), "2.5");
        assert_eq!(h(-1.55), "-1.55");
    }
}
