//! Transparent huge pages for the process's heap, through glibc's malloc.
//!
//! The packing engine reads hundreds of megabytes of pair tables, grid cells and
//! neighbour lists in random order; in 4 KiB pages most of those reads miss the TLB as
//! well as the cache. Linux gives a process 2 MiB pages only where it asks for them
//! (`/sys/kernel/mm/transparent_hugepage/enabled` is `madvise` on most distributions),
//! and glibc's malloc asks (`madvise(MADV_HUGEPAGE)` on its heap and mapped blocks) when
//! the tunable `glibc.malloc.hugetlb=1` is set. Tunables are read only when a process
//! starts, so [`reexec`] starts the binary again, once, in the same process (same pid,
//! arguments and environment) with the tunable added to `GLIBC_TUNABLES`.
//!
//! Only where memory sits changes, never what is computed: outputs are byte-identical
//! with or without it (tested). Where the kernel has no transparent huge pages, or glibc
//! is older than 2.35, the tunable is ignored. `CEMPACK_HUGE_PAGES=0` turns it off; a
//! `GLIBC_TUNABLES` that already names the tunable is left as it is.

/// The glibc tunable that makes malloc advise huge pages.
pub const TUNABLE: &str = "glibc.malloc.hugetlb";

/// Starts this binary again with [`TUNABLE`]`=1` in `GLIBC_TUNABLES`, unless it is
/// there already or `CEMPACK_HUGE_PAGES=0`. Returns only if nothing was done or the
/// exec failed; the process then goes on with ordinary pages.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn reexec() {
    use std::os::unix::process::CommandExt;

    if std::env::var_os("CEMPACK_HUGE_PAGES").is_some_and(|v| v == "0") {
        return;
    }
    let value = match std::env::var_os("GLIBC_TUNABLES") {
        None => format!("{TUNABLE}=1"),
        Some(v) => match v.to_str() {
            Some(v) if v.contains(TUNABLE) => return,
            Some("") => format!("{TUNABLE}=1"),
            Some(v) => format!("{v}:{TUNABLE}=1"),
            // Not UTF-8: leave the user's setting alone.
            None => return,
        },
    };
    let mut args = std::env::args_os();
    let Some(arg0) = args.next() else { return };
    // The binary's own path (not `/proc/self/exe`, which would rename the process
    // `exe` in `ps`); if its file was removed since, the exec fails and we go on.
    let Ok(exe) = std::env::current_exe() else {
        return;
    };
    let _failed = std::process::Command::new(exe)
        .arg0(arg0)
        .args(args)
        .env("GLIBC_TUNABLES", value)
        .exec();
}

/// Elsewhere there is nothing to do.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn reexec() {}
