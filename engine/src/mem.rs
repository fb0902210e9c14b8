//! Memory hints for the hot loops. They change how fast memory is reached, never what a
//! structure holds or a trace returns. This is the only module with `unsafe` code (the
//! crate denies it everywhere else).

/// Asks the CPU to start loading the cache line holding `x`, without waiting for it:
/// the traversals call it for the node or cell they visit next, so that its cache miss
/// overlaps the current leaf's tests. A hint only; it does nothing on targets other
/// than x86-64 with SSE.
#[inline(always)]
#[allow(unsafe_code)]
pub fn prefetch<T>(x: &T) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
    // SAFETY: PREFETCHT0 only hints the cache; it never faults, reads no value into
    // the program and writes nothing, so it is sound for any pointer. SSE, which it
    // needs, is part of the x86-64 baseline.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>());
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse")))]
    let _ = x;
}
