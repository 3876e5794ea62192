//! The engine's only code that the compiler cannot check: a prefetch hint. Each call
//! says why it is sound; the rest of the crate denies `unsafe` code.

/// Ask the memory system for the first `max_lines` cache lines of `items` (a hint:
/// no effect on results).
#[inline(always)]
pub(crate) fn prefetch<T>(items: &[T], max_lines: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let lines = std::mem::size_of_val(items).div_ceil(64).min(max_lines);
        let base = items.as_ptr() as *const i8;
        for l in 0..lines {
            // SAFETY: `_mm_prefetch` needs SSE, which every x86_64 processor has (it is
            // part of the x86_64 baseline the target is built for). A prefetch is a
            // hint: it reads nothing into the program and never faults, whatever the
            // address; the address is computed with `wrapping_add` (no pointer
            // arithmetic that must stay in bounds), and is inside `items` anyway.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(base.wrapping_add(64 * l)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (items, max_lines);
}
