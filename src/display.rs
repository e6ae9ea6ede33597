// SPDX-License-Identifier: MIT OR Apache-2.0
//! How a number appears in messages and descriptions: [`Compact`].

/// A number as a message or a description shows it: as `{}` shows it, but in exponent form
/// beyond 1e16 and under 1e-5 in magnitude (`{}` writes 1e308 with 309 digits, 5e-324 with 324
/// decimals).
#[derive(Clone, Copy, Debug)]
pub struct Compact(pub f64);

impl std::fmt::Display for Compact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let magnitude = self.0.abs();
        if magnitude != 0.0 && magnitude.is_finite() && !(1e-5..1e16).contains(&magnitude) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Compact;

    /// Numbers in messages: as `{}` writes them in the usual range, in exponent form beyond.
    #[test]
    fn compact_numbers_stay_short() {
        let shown = [
            1e308,
            5e-324,
            300.0,
            -0.25,
            1e15,
            1e16,
            0.0,
            f64::NAN,
            f64::INFINITY,
        ];
        let expected = [
            "1e308",
            "5e-324",
            "300",
            "-0.25",
            "1000000000000000",
            "1e16",
            "0",
            "NaN",
            "inf",
        ];
        for (value, text) in shown.iter().zip(expected) {
            assert_eq!(Compact(*value).to_string(), text);
        }
    }
}
