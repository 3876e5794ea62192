//! Transparent huge pages for the heap of the commands that run the packing engine.
//!
//! The engine reads its neighbour lists, grid cells and pair tables in random order;
//! with 4 KiB pages most of those reads also miss the TLB. Its large tables are advised
//! by the library (`cempack::engine`, `madvise` on tables of 2 MiB and more), but on the
//! beds of a default job they are small, and the time goes to many small vectors on
//! glibc's heap. For the commands that run the engine, the binary asks glibc
//! (`cempack::engine::heap_in_huge_pages`) to grow its main heap in steps of 256 MiB of
//! address space (`M_TOP_PAD`; pages are only taken when touched) and advises that
//! range for huge pages, the effect of glibc's
//! `glibc.malloc.hugetlb=1` tunable without setting it in the environment (which would
//! need a restart of the process and leak to the programs it starts). Where memory
//! sits, never what it holds: results are byte-identical with it off
//! (`CEMPACK_HUGE_PAGES=0`). Linux with glibc only; elsewhere nothing happens.

/// Ask for huge pages on the heap (see the module); call before the engine starts.
pub fn huge_pages_for_the_engine() {
    cempack::engine::heap_in_huge_pages();
}
