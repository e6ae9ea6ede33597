// SPDX-License-Identifier: MIT OR Apache-2.0
//! Fallible allocation of the buffers whose size comes from an input (a lens's, a view's or a
//! picture's pixels): where the process cannot have the memory, the job ends with
//! [`Error::OutOfMemory`] naming the buffer and its size, never with the allocator's abort.
//!
//! Sizes are already bounded by the input limits (`lens::MAX_LENS_PIXELS`,
//! `io::picture::MAX_PICTURE_PIXELS`, `io::lens_file::MAX_TEXT_FILE_BYTES`); within them a
//! buffer may still exceed what the process may allocate (a memory limit, `ulimit -v`, a small
//! container). Two tools:
//!
//! * [`filled`]: the buffer itself, reserved fallibly (`Vec::try_reserve_exact`), where the code
//!   that fills it returns a `Result`;
//! * [`ensure_available`]: a probe, the same reservation made and released, at the one place a
//!   job is routed ([`crate::engine::Engine`]) or before a decoder allocates, for buffers that
//!   code without a `Result` (the kernels' CPU twins, the `image` crate) then allocates. Under
//!   Linux's default overcommit large reservations succeed and the pages come later; where
//!   address space or commit is limited, the probe fails exactly as the allocation would.

use crate::error::{Error, Result};

/// A vector of `len` copies of `value`, or [`Error::OutOfMemory`] for `what`.
pub fn filled<T: Clone>(value: T, len: usize, what: impl FnOnce() -> String) -> Result<Vec<T>> {
    let mut out = Vec::new();
    out.try_reserve_exact(len)
        .map_err(|_| out_of_memory(what(), len.saturating_mul(size_of::<T>())))?;
    out.resize(len, value);
    Ok(out)
}

/// [`Error::OutOfMemory`] for `what` unless `bytes` can be allocated now.
pub fn ensure_available(bytes: u64, what: impl FnOnce() -> String) -> Result<()> {
    let Ok(size) = usize::try_from(bytes) else {
        return Err(out_of_memory(what(), usize::MAX));
    };
    let mut probe: Vec<u8> = Vec::new();
    probe
        .try_reserve_exact(size)
        .map_err(|_| out_of_memory(what(), size))
}

/// `count` items of `item_bytes` each, in bytes, saturating.
#[must_use]
pub fn bytes_of(count: u64, item_bytes: u64) -> u64 {
    count.saturating_mul(item_bytes)
}

fn out_of_memory(what: String, bytes: usize) -> Error {
    Error::OutOfMemory {
        what,
        bytes: bytes as u64,
    }
}

/// `bytes` for a person: "4.0 GiB", "512.0 MiB", "900 bytes".
#[must_use]
pub fn human_bytes(bytes: u64) -> String {
    const UNITS: [(&str, u64); 3] = [("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)];
    for (unit, size) in UNITS {
        if bytes >= size {
            return format!("{:.1} {unit}", bytes as f64 / size as f64);
        }
    }
    format!("{bytes} bytes")
}

/// How far this process's resident memory rose above its level at the start while `work`
/// ran, in bytes: the peak (`VmHWM`, reset through `/proc/self/clear_refs`) less the
/// resident memory at the reset (`VmRSS`); `None` where Linux does not let it be reset.
#[cfg(test)]
fn resident_rise_during(work: impl FnOnce()) -> Option<u64> {
    let status_kb = |field: &str| -> Option<u64> {
        let status = std::fs::read_to_string("/proc/self/status").ok()?;
        let line = status.lines().find(|l| l.starts_with(field))?;
        line.split_whitespace().nth(1)?.parse().ok()
    };
    std::fs::write("/proc/self/clear_refs", "5").ok()?;
    let start = status_kb("VmRSS:")?;
    work();
    Some(status_kb("VmHWM:")?.saturating_sub(start) * 1024)
}

/// Asserts that resident memory rises less than `limit` bytes while `work` runs, trying three
/// times (resident memory is the whole process's: another test's allocation at that moment
/// cannot fail this one); `what` names the work in the failure. On Linux a peak that cannot be
/// reset (no writable `/proc/self/clear_refs`, which every kernel since 4.0 has) fails the test,
/// so that the check is never silently skipped; elsewhere the test says so on stderr and checks
/// nothing.
#[cfg(test)]
pub(crate) fn assert_resident_rise_below(limit: u64, what: &str, work: impl Fn()) {
    let mut rises = Vec::new();
    for _ in 0..3 {
        let Some(rise) = resident_rise_during(&work) else {
            if cfg!(target_os = "linux") {
                panic!(
                    "the peak resident memory {what} cannot be measured: /proc/self/clear_refs \
                     is not writable or /proc/self/status lacks VmRSS/VmHWM"
                );
            }
            eprintln!("no /proc/self/clear_refs here: the peak is not measured");
            return;
        };
        if rise < limit {
            return;
        }
        rises.push(rise);
    }
    panic!("resident memory rose {rises:?} bytes {what} (limit {limit})");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impossible_sizes_are_errors_not_aborts() {
        let error = filled(0u64, usize::MAX / 4, || "a test buffer".into()).unwrap_err();
        assert!(matches!(error, Error::OutOfMemory { .. }), "{error}");
        assert!(error.to_string().contains("a test buffer"), "{error}");
        let error = ensure_available(u64::MAX / 2, || "a probe".into()).unwrap_err();
        assert!(
            error.to_string().contains("out of memory: a probe needs"),
            "{error}"
        );
        assert_eq!(filled(7u8, 3, || unreachable!()).unwrap(), vec![7, 7, 7]);
        ensure_available(1 << 20, || unreachable!()).unwrap();
    }

    #[test]
    fn sizes_read_as_people_write_them() {
        assert_eq!(human_bytes(4 << 30), "4.0 GiB");
        assert_eq!(human_bytes(3 << 19), "1.5 MiB");
        assert_eq!(human_bytes(900), "900 bytes");
    }
}
