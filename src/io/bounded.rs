// SPDX-License-Identifier: MIT OR Apache-2.0
//! Whole files read into memory with a bound on their size, checked while reading: a pipe, a
//! device or a file under `/proc` has no size in its metadata (`--corners <(…)`, `--lens
//! /dev/zero`), and reading one to its end filled the memory until the allocator failed or the
//! kernel's OOM killer ended the process. A regular file over the bound is refused from its
//! metadata before a byte is read.

use std::io::Read;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::{Error, Result};

/// The bytes of the file at `path` (`-`: the standard input, as `detect ... | pose --corners -`
/// reads it), or an [`Error::Format`] naming `what` (the kind of file, for the message) where it
/// holds more than `limit` bytes.
pub(crate) fn read_bounded(path: &Path, limit: u64, what: &str) -> Result<Vec<u8>> {
    let too_large = |size: &str| {
        Error::format(
            path,
            format!("{size} bytes, above visphere's limit of {limit} for {what}"),
        )
    };
    // The standard input has no size; a file's metadata has one where it is a regular file,
    // so that it is refused before a byte is read, or read in one allocation.
    let (source, size): (Box<dyn Read>, u64) = if path == Path::new("-") {
        take_standard_input()?;
        (Box::new(std::io::stdin().lock()), 0)
    } else {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let size = file.metadata().map_err(|e| Error::io(path, e))?.len();
        if size > limit {
            return Err(too_large(&size.to_string()));
        }
        (Box::new(file), size)
    };
    let mut bytes = Vec::new();
    bytes
        .try_reserve_exact(usize::try_from(size).unwrap_or(0))
        .map_err(|_| Error::OutOfMemory {
            what: format!("reading {}", path.display()),
            bytes: size,
        })?;
    // At most the limit plus the byte that shows the input is over it.
    source
        .take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(&format!("more than {limit}")));
    }
    Ok(bytes)
}

/// Whether this process has read its standard input as an input file.
static STANDARD_INPUT_TAKEN: AtomicBool = AtomicBool::new(false);

/// Takes the standard input for one input file: the first time, or an error naming `-` (a
/// second input of one run named `-`, `pose --lens - --corners -`, found the first one's read
/// to its end and failed as an empty or truncated file of the wrong kind).
fn take_standard_input() -> Result<()> {
    if STANDARD_INPUT_TAKEN.swap(true, Ordering::SeqCst) {
        return Err(Error::InvalidInput(
            "-: the standard input was already read for another input of this run; \
             at most one input can be `-`"
                .into(),
        ));
    }
    Ok(())
}

/// [`read_bounded`] of a text file, which must be UTF-8.
pub(crate) fn read_bounded_text(path: &Path, limit: u64, what: &str) -> Result<String> {
    String::from_utf8(read_bounded(path, limit, what)?).map_err(|e| {
        Error::format(
            path,
            format!("not UTF-8 text (at byte {})", e.utf8_error().valid_up_to()),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A regular file is refused from its size, a device once it has given one byte past the
    /// bound (`/dev/zero`, whose metadata says 0 bytes), and a file within the bound is read
    /// whole; text must be UTF-8.
    #[test]
    fn files_over_the_bound_are_refused_from_their_size_or_while_read() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("ten.txt");
        std::fs::write(&file, "0123456789").unwrap();
        assert_eq!(
            read_bounded_text(&file, 10, "a test").unwrap(),
            "0123456789"
        );
        let refused = read_bounded(&file, 9, "a test").unwrap_err().to_string();
        assert!(
            refused.contains("10 bytes, above visphere's limit of 9 for a test"),
            "{refused}"
        );
        if std::fs::exists("/dev/zero").unwrap_or(false) {
            let refused = read_bounded(Path::new("/dev/zero"), 1 << 20, "a test")
                .unwrap_err()
                .to_string();
            assert!(refused.contains("more than 1048576 bytes"), "{refused}");
        }
        std::fs::write(&file, b"ab\xffcd").unwrap();
        let refused = read_bounded_text(&file, 10, "a test")
            .unwrap_err()
            .to_string();
        assert!(refused.contains("not UTF-8 text (at byte 2)"), "{refused}");
    }
}
