//! Cache hints.

/// Asks the CPU to start loading the cache line holding `*p`, so that a later read of it does
/// not wait for memory. Only a hint: it never faults and never changes memory, whatever the
/// address; a no-op where the architecture has no such instruction.
#[inline(always)]
pub fn prefetch<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: `prefetcht0` neither reads architecturally nor faults, for any address.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p as *const i8)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
