//! Memory hints for the hot loops. They change how fast memory is reached, never what a
//! structure holds or a trace returns. This is the only module with `unsafe` code.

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
