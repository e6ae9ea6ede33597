// SPDX-License-Identifier: MIT OR Apache-2.0
//! Printing to stdout and stderr, whose readers may be gone, and text from inputs made safe
//! for a terminal.
//!
//! `visphere ... | head -1` closes the pipe after a line; Rust's `println!` then panics
//! ("failed printing to stdout: Broken pipe", exit 101, a backtrace). Everything the command
//! line prints goes through [`outln!`] and [`out!`] instead: a closed stdout is not an error
//! (what was to be printed is dropped, the job goes on to its end, and its exit code is its
//! own: a batch's outputs are still written, its failures still counted), while any other error
//! writing it (a full disk behind `> report.json`) is one, naming stdout.
//!
//! Messages go to stderr through [`errln!`] (never `eprintln!`, which panics the same way:
//! `visphere rectify ... 2>&1 | head -1` had killed the encoder threads on their progress line
//! and left the batch waiting for them forever). A write to stderr that fails is dropped: there
//! is nowhere left to report it. And every message passes through [`printable_message`]
//! (`visphere::display`): messages echo what inputs hold (a TOML key, a quad's id, a file
//! name), and a control character in one (an escape sequence that retitles the terminal or
//! clears it, a newline that makes one error two lines) is written as its escape, `\u{1b}`.

use std::io::{ErrorKind, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use visphere::display::printable_message;

/// Set once stdout's reader is gone: nothing more is written to it.
static CLOSED: AtomicBool = AtomicBool::new(false);

/// The file an output option names, `None` for the standard output: the option left out, or
/// `-` (`pose -o -`, as `--corners -` reads the standard input; it had written a file `-`).
pub(crate) fn file_or_stdout(output: Option<&Path>) -> Option<&Path> {
    output.filter(|path| *path != Path::new("-"))
}

/// Writes `bytes` to stdout and flushes them, unless its reader is gone (then nothing is
/// written, now or later, and this is `Ok`).
pub(crate) fn write_stdout(bytes: &[u8]) -> std::io::Result<()> {
    if CLOSED.load(Ordering::Relaxed) {
        return Ok(());
    }
    let mut stdout = std::io::stdout().lock();
    match stdout.write_all(bytes).and_then(|()| stdout.flush()) {
        Err(error) if error.kind() == ErrorKind::BrokenPipe => {
            CLOSED.store(true, Ordering::Relaxed);
            Ok(())
        }
        Err(error) => Err(std::io::Error::new(
            error.kind(),
            format!("writing to stdout: {error}"),
        )),
        Ok(()) => Ok(()),
    }
}

/// Streams what `write` writes to stdout (buffered, then flushed), with [`write_stdout`]'s rule
/// for a reader that is gone, for outputs too large to hold as one string.
pub(crate) fn write_stdout_with(
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    if CLOSED.load(Ordering::Relaxed) {
        return Ok(());
    }
    let mut stdout = std::io::BufWriter::with_capacity(1 << 16, std::io::stdout().lock());
    match write(&mut stdout).and_then(|()| stdout.flush()) {
        Err(error) if error.kind() == ErrorKind::BrokenPipe => {
            CLOSED.store(true, Ordering::Relaxed);
            // What is left in the buffer has nowhere to go.
            let _ = stdout.into_parts();
            Ok(())
        }
        Err(error) => Err(std::io::Error::new(
            error.kind(),
            format!("writing to stdout: {error}"),
        )),
        Ok(()) => Ok(()),
    }
}

/// Writes `before`, then `text` made [`printable_message`], then `after` to stderr at once; an
/// error (its reader gone, `2>&-`) drops them.
pub(crate) fn write_stderr(before: &str, text: &str, after: &str) {
    let line = format!("{before}{}{after}", printable_message(text));
    let _ = std::io::stderr().lock().write_all(line.as_bytes());
}

/// `eprintln!` through [`write_stderr`]: one line of stderr, made [`printable_message`], never a panic.
macro_rules! errln {
    () => {
        $crate::cli::output::write_stderr("", "", "\n")
    };
    ($($arg:tt)*) => {
        $crate::cli::output::write_stderr("", &format!($($arg)*), "\n")
    };
}

/// `print!` through [`write_stdout`]: an `std::io::Result<()>`.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::output::write_stdout(format!($($arg)*).as_bytes())
    };
}

/// `println!` through [`write_stdout`]: an `std::io::Result<()>`.
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::cli::output::write_stdout((format!($($arg)*) + "\n").as_bytes())
    };
}

/// A notice where a JPEG output (`is_jpeg`) is to carry a `background` that is not opaque: JPEG
/// keeps no alpha, so its colour is written as it is, opaque (the default, transparent black,
/// comes out black, as expected, and gets none).
pub(crate) fn notice_background_alpha(is_jpeg: bool, background: visphere::sampling::Background) {
    let [.., alpha] = background.0;
    if is_jpeg && alpha < 1.0 && background.0 != [0.0; 4] {
        errln!(
            "visphere: notice: JPEG keeps no alpha: the background's colour is written opaque, \
             its alpha {alpha:.3} dropped (PNG, TIFF and EXR keep it)"
        );
    }
}
