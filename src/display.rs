// SPDX-License-Identifier: MIT OR Apache-2.0
//! How things appear in messages and descriptions: a number ([`Compact`]), and text from an
//! input made safe for a terminal ([`printable`], [`printable_message`]). The command line
//! writes every message through them (`src/cli/output.rs`), the Python package every
//! exception's and notice's text (`python/src/errors.rs`, `python/src/devices.rs`).

use std::borrow::Cow;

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

/// `text` with each character that a terminal would act on written as its Rust escape
/// (`char::escape_debug`: `\n`, `\t`, `\u{1b}`): the control characters (C0, DEL, C1) and
/// Unicode's line and paragraph separators and bidirectional controls (which reorder the text
/// around them). Messages echo what inputs hold (a TOML key, a quad's id, a file name), and an
/// escape sequence in one would retitle the terminal or clear it, a newline make one error two
/// lines. Borrowed where there is none, as in every message of visphere's own.
#[must_use]
pub fn printable(text: &str) -> Cow<'_, str> {
    fn acts(c: char) -> bool {
        c.is_control()
            || matches!(
                c,
                '\u{2028}' | '\u{2029}' | '\u{200e}' | '\u{200f}' | '\u{61c}'
            )
            || ('\u{202a}'..='\u{202e}').contains(&c)
            || ('\u{2066}'..='\u{2069}').contains(&c)
    }
    if !text.chars().any(acts) {
        return Cow::Borrowed(text);
    }
    let mut safe = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if acts(c) {
            safe.extend(c.escape_debug());
        } else {
            safe.push(c);
        }
    }
    Cow::Owned(safe)
}

/// A message made [`printable`], the line breaks ending it left out first: some decoders end
/// their messages with a newline (zune-jpeg's "Not enough bytes ...\n" had put a blank line
/// after the error), which would otherwise be written as `\n`.
#[must_use]
pub fn printable_message(text: &str) -> Cow<'_, str> {
    printable(text.trim_end_matches(['\n', '\r']))
}

#[cfg(test)]
mod tests {
    use super::{Compact, printable, printable_message};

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

    #[test]
    fn control_characters_are_written_as_their_escapes() {
        // visphere's own messages pass unchanged, borrowed.
        let plain = "lens.toml: field `k`: 2 is not in [-1, 1] (α, ≤ 1°)";
        assert!(matches!(printable(plain), std::borrow::Cow::Borrowed(_)));
        assert_eq!(printable(plain), plain);
        // A title-setting OSC, a screen clear, a newline, a tab, DEL, a C1 control, a line
        // separator and a right-to-left override, each as its escape.
        assert_eq!(
            printable("a\u{1b}]0;T\u{7}b\u{1b}[2Jc\nd\te\u{7f}f\u{9b}g\u{2028}h\u{202e}i"),
            "a\\u{1b}]0;T\\u{7}b\\u{1b}[2Jc\\nd\\te\\u{7f}f\\u{9b}g\\u{2028}h\\u{202e}i"
        );
    }

    #[test]
    fn a_message_loses_its_ending_line_breaks_only() {
        assert_eq!(printable_message("Not enough bytes\n"), "Not enough bytes");
        assert_eq!(printable_message("a\nb\r\n"), "a\\nb");
    }
}
