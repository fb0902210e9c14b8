//! Memory hints for the hot loops: prefetching, and large zeroed arrays on huge pages.
//! They change how fast memory is reached, never what a structure holds or a trace
//! returns. This is the only module with `unsafe` code.

/// Asks the CPU to start loading the cache line holding `x`, without waiting for it:
/// the traversals call it for the node or cell they visit next, so that its cache miss
/// overlaps the current leaf's tests. A hint only; it does nothing on targets other
/// than x86-64.
#[inline(always)]
pub fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: PREFETCHT0 only hints the cache; it never faults, reads no value into
    // the program and writes nothing, so it is sound for any pointer. SSE, which it
    // needs, is part of the x86-64 baseline.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Arrays at least this large are put on huge pages.
const HUGE_MIN_BYTES: usize = 4 << 20;

/// `n` zeroed values, from the allocator's zeroed (untouched) pages. On Linux a large
/// array is advised onto transparent huge pages before it is touched, so that filling
/// it faults once per 2 MiB instead of once per 4 KiB: on 10^6 spheres that is a
/// sixth of a grid build (docs/PERFORMANCE.md). Where the kernel declines, the advice
/// is ignored.
pub fn zeroed_vec<T: bytemuck::Zeroable>(n: usize) -> Vec<T> {
    let v: Vec<T> = bytemuck::zeroed_vec(n);
    advise_huge(v.as_ptr().cast::<u8>(), std::mem::size_of_val(v.as_slice()));
    v
}

/// An empty vector with room for `cap` values, advised onto huge pages like
/// [`zeroed_vec`]: for arrays that a build fills by pushing.
pub fn with_capacity<T>(cap: usize) -> Vec<T> {
    let v: Vec<T> = Vec::with_capacity(cap);
    advise_huge(
        v.as_ptr().cast::<u8>(),
        v.capacity() * std::mem::size_of::<T>(),
    );
    v
}

/// Marks the whole 4 KiB pages of `len` bytes at `p` for transparent huge pages.
fn advise_huge(p: *const u8, len: usize) {
    #[cfg(target_os = "linux")]
    if len >= HUGE_MIN_BYTES {
        const PAGE: usize = 4096;
        let start = (p as usize).next_multiple_of(PAGE);
        let end = (p as usize + len) / PAGE * PAGE;
        if end > start {
            // SAFETY: madvise(MADV_HUGEPAGE) changes no memory contents and no
            // mapping's permissions; it only tells the kernel how to back the pages.
            // The range lies inside the allocation `p..p + len`, which we own.
            unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (p, len);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zeroed_vectors_are_zero_and_full_length() {
        for n in [0, 1, 1000, (HUGE_MIN_BYTES / 4) + 3] {
            let v: Vec<u32> = zeroed_vec(n);
            assert_eq!(v.len(), n);
            assert!(v.iter().all(|&x| x == 0));
            let w: Vec<[f32; 3]> = with_capacity(n);
            assert!(w.is_empty() && w.capacity() >= n);
        }
    }
}
