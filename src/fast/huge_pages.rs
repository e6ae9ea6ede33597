// SPDX-License-Identifier: MIT OR Apache-2.0
//! Transparent huge pages for the large buffers the CPU path writes once (a 4K reprojection map,
//! 66 MB; a remap's first output): fresh memory from the allocator comes as 4 KiB pages, each
//! faulted in, zeroed by the kernel, on its first write (16,200 faults for the map); backed by 2
//! MiB pages it takes 33 (allocating and writing the map took 31-55 ms with small pages and 8-15
//! ms with huge ones on this machine, a one-off measurement; `benches/kb4_vs_opencv.py` times
//! the maps). Linux gives such pages to a range the process asks for with
//! `madvise(MADV_HUGEPAGE)` where `/sys/kernel/mm/transparent_hugepage/enabled` is `madvise`
//! (its default on many distributions, this machine's included) or `always`; it is advice: the
//! contents, the allocation and its release are unchanged, and elsewhere (another system, THP
//! off) nothing happens.

/// Buffers smaller than this are left alone (a huge page is 2 MiB; a few of them gain nothing).
const SMALLEST_ADVISED_BYTES: usize = 8 << 20;

/// Asks for huge pages for the 2 MiB-aligned part of `memory` (initialised or not) if it spans
/// at least [`SMALLEST_ADVISED_BYTES`]; whether the kernel took the advice (false off Linux,
/// for a small buffer, or where THP is off).
pub(crate) fn advise<T>(memory: &mut [T]) -> bool {
    let bytes = std::mem::size_of_val(memory);
    if bytes < SMALLEST_ADVISED_BYTES {
        return false;
    }
    advise_range(memory.as_mut_ptr().cast::<u8>(), bytes)
}

#[cfg(target_os = "linux")]
fn advise_range(start: *mut u8, bytes: usize) -> bool {
    const HUGE_PAGE: usize = 2 << 20;
    let address = start as usize;
    let first = address.next_multiple_of(HUGE_PAGE);
    let end = (address + bytes) & !(HUGE_PAGE - 1);
    if end <= first {
        return false;
    }
    // SAFETY: [first, end) lies inside the caller's slice, memory this process owns and keeps
    // mapped for the call; MADV_HUGEPAGE only marks the range as eligible for huge pages (it
    // neither reads, writes nor unmaps it, and its contents stay as they are).
    let answer =
        unsafe { libc::madvise(first as *mut libc::c_void, end - first, libc::MADV_HUGEPAGE) };
    answer == 0
}

#[cfg(not(target_os = "linux"))]
fn advise_range(_start: *mut u8, _bytes: usize) -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::advise;

    /// Whether this kernel gives huge pages to ranges that ask (THP `madvise` or `always`).
    fn huge_pages_offered() -> bool {
        std::fs::read_to_string("/sys/kernel/mm/transparent_hugepage/enabled")
            .is_ok_and(|mode| mode.contains("[madvise]") || mode.contains("[always]"))
    }

    /// Advice leaves a buffer's contents as they were, written before or after it; small
    /// buffers are not advised; where the kernel offers huge pages, a large buffer's advice is
    /// taken.
    #[test]
    fn advice_keeps_the_contents_and_is_taken_where_offered() {
        let mut small = vec![7u8; 4096];
        assert!(!advise(&mut small));
        assert!(small.iter().all(|&v| v == 7));
        let len = 5 << 20;
        let mut written: Vec<u32> = (0..len as u32).collect();
        let taken = advise(&mut written);
        assert!(written.iter().enumerate().all(|(i, &v)| v == i as u32));
        let mut fresh = vec![[0.0f32; 2]; len];
        assert_eq!(advise(&mut fresh), taken);
        fresh
            .iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = [i as f32, 1.0]);
        assert!(fresh.iter().enumerate().all(|(i, v)| *v == [i as f32, 1.0]));
        if cfg!(target_os = "linux") && huge_pages_offered() {
            assert!(taken, "the kernel offers huge pages but refused the advice");
        }
    }
}
