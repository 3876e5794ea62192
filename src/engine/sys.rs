//! The engine's only code that the compiler cannot check: a prefetch hint and, on
//! Linux, `madvise`. Each call says why it is sound; the rest of the crate denies
//! `unsafe` code.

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

/// A transparent huge page: 2 MiB, which backs only a 2 MiB-aligned range that lies
/// wholly inside the advised range (smaller tables are left alone).
const HUGE_MIN: usize = 2 << 20;

/// Ask the kernel to back `table`'s memory with transparent huge pages (Linux:
/// `madvise(MADV_HUGEPAGE)` on the whole pages inside it), where the table is large
/// enough to hold a whole huge page. Call it right after the allocation, before the
/// table is filled: the pages then fault in huge. A hint: where memory sits, never what
/// it holds; ignored where the kernel has no transparent huge pages, and not given
/// with `CEMPACK_HUGE_PAGES=0` in the environment (for measurements).
pub(crate) fn advise_huge_pages<T>(table: &[T]) {
    let bytes = std::mem::size_of_val(table);
    if bytes < HUGE_MIN || !huge_pages_wanted() {
        return;
    }
    #[cfg(target_os = "linux")]
    {
        const PAGE: usize = 4096;
        let start = (table.as_ptr() as usize).next_multiple_of(PAGE);
        let end = (table.as_ptr() as usize + bytes) / PAGE * PAGE;
        if end > start {
            // SAFETY: `madvise` with `MADV_HUGEPAGE` changes no memory and no mapping's
            // contents or permissions: it marks the range for the kernel's choice of
            // page size (it may split the mapping's kernel record, which is invisible
            // to the program). The range is page-aligned as `madvise` requires and lies
            // inside `table`'s live allocation (rounded inwards), so no memory outside
            // it is touched even in that sense; any error (no THP in the kernel: EINVAL)
            // leaves everything as it was, and the result is ignored.
            let _ = unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE)
            };
        }
    }
}

/// False when `CEMPACK_HUGE_PAGES=0` is set (read once).
fn huge_pages_wanted() -> bool {
    static WANTED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *WANTED.get_or_init(|| std::env::var_os("CEMPACK_HUGE_PAGES").is_none_or(|v| v != "0"))
}

/// `vec![value; n]`, its memory advised ([`advise_huge_pages`]) before it is filled.
pub(crate) fn huge_vec<T: Clone>(n: usize, value: T) -> Vec<T> {
    let mut v = Vec::with_capacity(n);
    advise_huge_pages(v.spare_capacity_mut());
    v.resize(n, value);
    v
}

/// Address space the heap grows by at a time.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const TOP_PAD: usize = 256 << 20;

/// Ask glibc to grow its main heap in steps of 256 MiB of address space (`M_TOP_PAD`;
/// pages are only taken when touched) and advise that range for transparent huge pages:
/// the effect of glibc's `glibc.malloc.hugetlb=1` tunable without setting it in the
/// environment. A process-wide setting for a program that is about to run the engine
/// on beds whose many small vectors sit on the heap (the `cempack` binary calls it for
/// the commands that run the engine); the library never calls it. Where memory sits,
/// never what it holds; not done with `CEMPACK_HUGE_PAGES=0`; Linux with glibc only.
///
/// ```
/// cempack::engine::heap_in_huge_pages();
/// let v = vec![1u32; 1000];
/// assert_eq!(v.iter().sum::<u32>(), 1000);
/// ```
pub fn heap_in_huge_pages() {
    if !huge_pages_wanted() {
        return;
    }
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    advise_heap();
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn advise_heap() {
    // SAFETY: `mallopt` sets allocator parameters and is safe to call at any time
    // from any thread (glibc takes its arena lock); values that are out of range are
    // refused by glibc with a return of 0 and change nothing.
    unsafe {
        libc::mallopt(libc::M_TOP_PAD, TOP_PAD as libc::c_int);
        libc::mallopt(libc::M_TRIM_THRESHOLD, (2 * TOP_PAD) as libc::c_int);
    }
    // Small blocks (below glibc's mmap threshold, so they come from the heap) until the
    // heap has grown once, by the new pad; then they are freed again.
    let mut blocks = Vec::new();
    let mut range = heap_range();
    while blocks.len() < 64 && !matches!(range, Some((a, b)) if b - a >= TOP_PAD / 2) {
        blocks.push(std::hint::black_box(Vec::<u8>::with_capacity(96 << 10)));
        range = heap_range();
    }
    drop(blocks);
    let Some((start, end)) = range else {
        return;
    };
    const HUGE: usize = 2 << 20;
    let (start, end) = (start.next_multiple_of(HUGE), end / HUGE * HUGE);
    if end > start {
        // SAFETY: `madvise(MADV_HUGEPAGE)` changes no memory, mapping contents or
        // permissions, only the kernel's choice of page size for the range; the range
        // is page-aligned and inside the heap mapping read from /proc/self/maps, so it
        // touches nothing outside it; an error (no THP in the kernel) changes nothing
        // and is ignored.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

/// The `[heap]` mapping of this process (start, end), from /proc/self/maps.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn heap_range() -> Option<(usize, usize)> {
    let maps = std::fs::read_to_string("/proc/self/maps").ok()?;
    let line = maps.lines().find(|l| l.ends_with("[heap]"))?;
    let range = line.split_whitespace().next()?;
    let (a, b) = range.split_once('-')?;
    Some((
        usize::from_str_radix(a, 16).ok()?,
        usize::from_str_radix(b, 16).ok()?,
    ))
}
