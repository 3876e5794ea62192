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
//! is older than 2.35, the tunable is ignored. It is not done when
//! - `CEMPACK_HUGE_PAGES=0` (set it to run cempack under tools that do not follow an
//!   exec, such as valgrind; valgrind's own preload is also recognised);
//! - `GLIBC_TUNABLES` already names the tunable, or is not UTF-8 (left as it is);
//! - the binary was started through the dynamic loader (`ld-linux.so cempack ...`);
//! - this process is the one started again (`CEMPACK_HUGE_PAGES_STARTED` is set: the
//!   guard does not rely on glibc keeping the tunable, which it drops for setuid
//!   binaries).

/// Starts this binary again with `glibc.malloc.hugetlb=1` in `GLIBC_TUNABLES`, unless
/// one of the cases of the module doc applies. Returns only if nothing was done or the
/// exec failed; the process then goes on with ordinary pages.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn reexec() {
    use std::os::unix::process::CommandExt;
    const TUNABLE: &str = "glibc.malloc.hugetlb";
    // Marks the process started again.
    const STARTED: &str = "CEMPACK_HUGE_PAGES_STARTED";

    if std::env::var_os(STARTED).is_some()
        || std::env::var_os("CEMPACK_HUGE_PAGES").is_some_and(|v| v == "0")
        || std::env::var("LD_PRELOAD").is_ok_and(|v| v.contains("vgpreload"))
    {
        return;
    }
    let value = match std::env::var_os("GLIBC_TUNABLES") {
        None => format!("{TUNABLE}=1"),
        Some(v) => match v.to_str() {
            Some(v) if v.contains(TUNABLE) => return,
            Some("") => format!("{TUNABLE}=1"),
            Some(v) => format!("{v}:{TUNABLE}=1"),
            None => return,
        },
    };
    let mut args = std::env::args_os();
    let Some(arg0) = args.next() else { return };
    // The binary's file (`/proc/self/exe`, resolved: executing that link itself would
    // rename the process `exe` in `ps`); if the file was removed since, the exec fails
    // and we go on. Started through the loader, this is the loader, whose own
    // arguments are gone from `args`: then do nothing.
    let Ok(exe) = std::env::current_exe() else {
        return;
    };
    let name = |p: &std::path::Path| p.file_name().map(|n| n.to_owned());
    if name(&exe) != name(std::path::Path::new(&arg0)) {
        return;
    }
    let _failed = std::process::Command::new(exe)
        .arg0(arg0)
        .args(args)
        .env("GLIBC_TUNABLES", value)
        .env(STARTED, "1")
        .exec();
}

/// Elsewhere there is nothing to do.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn reexec() {}
