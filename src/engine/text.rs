//! Numbers in the words of answers and errors: short, rounded where a person reads them.

/// A number as a person reads it: at most six significant digits, exponent form when very
/// small or very large (`1e308`, not 309 digits).
pub fn num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v != 0.0 && (v.abs() < 1e-4 || v.abs() >= 1e9) {
        let s = format!("{v:.5e}");
        // Trim the mantissa's trailing zeros: 1.00000e308 → 1e308.
        match s.split_once('e') {
            Some((m, e)) => {
                let m = if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
                format!("{m}e{e}")
            }
            None => s,
        }
    } else {
        let s = format!("{}", (v * 1e6).round() / 1e6);
        if s.len() > 12 {
            format!("{v:.3}")
        } else {
            s
        }
    }
}

/// `x` rounded to `decimals` decimal places (negative: to tens, hundreds, …), for the numbers
/// quoted in a verdict's words.
pub fn rounded(x: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (x * scale).round() / scale
}

#[cfg(test)]
mod tests {
    use super::{num, rounded};

    #[test]
    fn numbers_print_short() {
        assert_eq!(num(1e308), "1e308");
        assert_eq!(num(-1.5e-7), "-1.5e-7");
        assert_eq!(num(250.0), "250");
        assert_eq!(num(0.1 + 0.2), "0.3");
        assert_eq!(num(1006.5234567), "1006.523457");
        assert_eq!(num(0.0), "0");
    }

    #[test]
    fn rounding_to_decimals() {
        assert_eq!(rounded(1234.56, 1), 1234.6);
        assert_eq!(rounded(-0.26, 1), -0.3);
        assert_eq!(rounded(12_345.0, -1), 12_350.0);
    }
}
