//! Whole output sets: a folder lock, a staging folder, a completion record moved last.
//!
//! A run that writes several files into one folder (`generate`, `pack`) goes through
//! an [`OutputSet`]:
//!
//! 1. **Lock.** `OUT/.cempack.lock` is locked (an advisory `flock`-style lock held by the
//!    open file, [`std::fs::File::try_lock`]) for the whole run and records the run's pid;
//!    the run removes it when it ends. A second run into the same folder is refused with
//!    that pid. The operating system drops the lock when a run dies, even by `kill -9`, so
//!    a crashed run never leaves it stuck: its file stays, unlocked, and the next run
//!    takes it.
//! 2. **Staging.** Every file is written into `OUT/.cempack-stage-<pid>/` under its final
//!    name. When all are written the run writes `.complete` there.
//! 3. **Commit.** The completion record of the old set (the summary, `NAME.json`) is
//!    removed, every staged file is renamed into `OUT`, the summary last, and the stage
//!    folder is removed.
//!
//! A run killed before step 3 leaves the old set untouched (its stage folder is removed
//! by the next run). One killed inside step 3 leaves a set without its summary; the next
//! run that takes the lock finishes the move (the staged set was complete), and readers
//! refuse a file of such a set in the meantime ([`check_not_pending`]). Leftover
//! `.NAME.tmp-PID` files of dead runs are removed when the lock is taken.

use crate::error::{Error, Result};
use std::fs::{File, OpenOptions};
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file of an output folder.
pub const LOCK_FILE: &str = ".cempack.lock";
/// Prefix of staging folders.
pub const STAGE_PREFIX: &str = ".cempack-stage-";
/// The marker a stage folder gets when every file of the set is in it.
pub const COMPLETE_MARKER: &str = ".complete";

/// An output set being written: holds the folder's lock until dropped.
#[derive(Debug)]
pub struct OutputSet {
    dir: PathBuf,
    stage: PathBuf,
    lock: Option<File>,
    committed: bool,
    created: bool,
}

/// Open and lock `lock_path`. The file is removed by the holder when it is done, so a
/// lock taken on a file that has meanwhile been unlinked is dropped and taken again.
fn take_lock(dir: &Path, lock_path: &Path) -> Result<File> {
    for _ in 0..20 {
        let lock = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(lock_path)
            .map_err(|e| Error::io(lock_path, e))?;
        match lock.try_lock() {
            Ok(()) => {
                if same_file(&lock, lock_path) {
                    return Ok(lock);
                }
            }
            Err(std::fs::TryLockError::WouldBlock) => {
                // The holder writes `pid N` just after taking the lock: a read in between
                // finds it partly written, so read again once before saying "unknown".
                let holder = (0..2)
                    .find_map(|k| {
                        if k > 0 {
                            std::thread::sleep(std::time::Duration::from_millis(50));
                        }
                        let text = std::fs::read_to_string(lock_path).ok()?;
                        let pid = text.trim().strip_prefix("pid ")?.parse::<u32>().ok()?;
                        Some(format!("pid {pid}"))
                    })
                    .unwrap_or_else(|| "pid unknown".into());
                let holder = holder.as_str();
                return Err(Error::invalid(
                    "--out",
                    format!(
                        "{} is in use by another cempack run ({}); wait for it to finish or \
                         choose another --out",
                        dir.display(),
                        holder
                    ),
                ));
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(Error::invalid(
                    "--out",
                    format!("cannot lock {}: {e}", lock_path.display()),
                ))
            }
        }
    }
    Err(Error::invalid(
        "--out",
        format!(
            "cannot lock {}: it keeps being replaced",
            lock_path.display()
        ),
    ))
}

/// True when the open `file` is still the file at `path` (not unlinked meanwhile).
fn same_file(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.ino() == b.ino() && a.dev() == b.dev(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

/// True when process `pid` is alive (Linux: `/proc/PID`; elsewhere assumed alive).
fn alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

impl OutputSet {
    /// Lock `dir` (created if missing), tidy what dead runs left there, and open a stage
    /// folder. Refused while another run holds the folder.
    ///
    /// ```
    /// let dir = std::env::temp_dir().join(format!("cempack-doc-set-{}", std::process::id()));
    /// let set = cempack::io::output_set::OutputSet::begin(&dir).unwrap();
    /// // A second set in the same folder is refused while the first is open.
    /// assert!(cempack::io::output_set::OutputSet::begin(&dir).is_err());
    /// std::fs::write(set.stage_dir().join("a.txt"), b"new").unwrap();
    /// set.commit(&["a.txt"]).unwrap();
    /// assert_eq!(std::fs::read(dir.join("a.txt")).unwrap(), b"new");
    /// # std::fs::remove_dir_all(&dir).unwrap();
    /// ```
    pub fn begin(dir: &Path) -> Result<OutputSet> {
        if dir.exists() && !dir.is_dir() {
            return Err(Error::invalid(
                "--out",
                format!("{} is a file, not a folder", dir.display()),
            ));
        }
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let lock_path = dir.join(LOCK_FILE);
        let mut lock = take_lock(dir, &lock_path)?;
        let _ = lock.set_len(0);
        let _ = lock.rewind();
        let _ = writeln!(lock, "pid {}", std::process::id());
        let _ = lock.flush();
        recover(dir)?;
        let stage = dir.join(format!("{STAGE_PREFIX}{}", std::process::id()));
        if stage.exists() {
            std::fs::remove_dir_all(&stage).map_err(|e| Error::io(&stage, e))?;
        }
        std::fs::create_dir(&stage).map_err(|e| Error::io(&stage, e))?;
        Ok(OutputSet {
            dir: dir.to_path_buf(),
            stage,
            lock: Some(lock),
            committed: false,
            created,
        })
    }

    /// The folder the files of the set are written into.
    pub fn stage_dir(&self) -> &Path {
        &self.stage
    }

    /// The output folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Move every staged file into the folder, `last` (the completion records, the
    /// summary) after all others; returns the final paths.
    pub fn commit(mut self, last: &[&str]) -> Result<Vec<PathBuf>> {
        File::create(self.stage.join(COMPLETE_MARKER)).map_err(|e| Error::io(&self.stage, e))?;
        let moved = finish(&self.stage, &self.dir, last)?;
        self.committed = true;
        Ok(moved)
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.stage);
        }
        // The lock file goes while it is still locked; then the lock is released.
        let _ = std::fs::remove_file(self.dir.join(LOCK_FILE));
        drop(self.lock.take());
        // A failed run leaves no folder it made (removed only when empty).
        if !self.committed && self.created {
            let _ = std::fs::remove_dir(&self.dir);
        }
    }
}

/// A test hook: abort the process after this many renames of a commit (kill-9 tests).
fn abort_after_moves() -> Option<usize> {
    std::env::var("CEMPACK_TEST_ABORT_AFTER_MOVES")
        .ok()?
        .parse()
        .ok()
}

/// The commit of a complete stage folder: old records out, files in, records last.
fn finish(stage: &Path, dir: &Path, last: &[&str]) -> Result<Vec<PathBuf>> {
    let mut names: Vec<String> = std::fs::read_dir(stage)
        .map_err(|e| Error::io(stage, e))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != COMPLETE_MARKER)
        .collect();
    names.sort();
    // The records go last; when a set is finished after a crash the names are those
    // ending in `.json` (the summaries).
    let is_last = |n: &str| last.contains(&n) || (last.is_empty() && n.ends_with(".json"));
    names.sort_by_key(|n| is_last(n));
    for n in names.iter().filter(|n| is_last(n)) {
        let old = dir.join(n);
        if old.exists() {
            std::fs::remove_file(&old).map_err(|e| Error::io(&old, e))?;
        }
    }
    let abort_at = abort_after_moves();
    let mut out = Vec::new();
    for (k, n) in names.iter().enumerate() {
        if abort_at == Some(k) {
            std::process::abort();
        }
        let to = dir.join(n);
        let from = stage.join(n);
        if to.is_dir() {
            std::fs::remove_dir_all(&to).map_err(|e| Error::io(&to, e))?;
        }
        std::fs::rename(&from, &to).map_err(|e| Error::io(&to, e))?;
        out.push(to);
    }
    std::fs::remove_dir_all(stage).map_err(|e| Error::io(stage, e))?;
    Ok(out)
}

/// Tidy a locked folder: finish the commit of a complete stage folder of a dead run,
/// remove incomplete ones and the temporary files of dead runs.
fn recover(dir: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let path = e.path();
        if let Some(pid) = name.strip_prefix(STAGE_PREFIX) {
            if pid.parse::<u32>().ok() == Some(std::process::id()) {
                continue;
            }
            if path.join(COMPLETE_MARKER).exists() {
                finish(&path, dir, &[])?;
            } else {
                std::fs::remove_dir_all(&path).map_err(|e| Error::io(&path, e))?;
            }
        } else if let Some(pid) = temp_file_pid(&name) {
            if !alive(pid) {
                let _ = std::fs::remove_file(&path);
            }
        }
    }
    Ok(())
}

/// The pid in a temporary file name `.NAME.tmp-PID` ([`super::atomic::temp_path`]).
fn temp_file_pid(name: &str) -> Option<u32> {
    if !name.starts_with('.') {
        return None;
    }
    name.rsplit_once(".tmp-")?.1.parse().ok()
}

/// Refuse to read `path` while it belongs to a set whose commit a killed run left
/// unfinished (its stage folder is complete and not locked): the folder would mix two
/// sets. The next run into the folder finishes the move.
///
/// ```
/// let p = std::env::temp_dir().join("cempack-no-such-folder/x.img");
/// assert!(cempack::io::output_set::check_not_pending(&p).is_ok());
/// ```
pub fn check_not_pending(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let Some(name) = path.file_name() else {
        return Ok(());
    };
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let stage = e.path();
        let n = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = n.strip_prefix(STAGE_PREFIX) else {
            continue;
        };
        if stage.join(COMPLETE_MARKER).exists() && !locked(dir) {
            let staged_here = std::fs::read_dir(&stage)
                .map(|r| r.flatten().any(|f| f.file_name() == name))
                .unwrap_or(false);
            let record_missing = std::fs::read_dir(&stage)
                .map(|r| {
                    r.flatten().any(|f| {
                        let f = f.file_name().to_string_lossy().into_owned();
                        f.ends_with(".json") && !dir.join(&f).exists()
                    })
                })
                .unwrap_or(false);
            if staged_here || record_missing {
                return Err(Error::invalid(
                    "input",
                    format!(
                        "{} belongs to an output set that a killed run (pid {pid}) was moving \
                         into place, so the folder mixes two sets; run the same command into \
                         {} again (it finishes the move) or remove {}",
                        path.display(),
                        dir.display(),
                        stage.display()
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// True while a live run holds the folder's lock.
fn locked(dir: &Path) -> bool {
    let Ok(f) = File::open(dir.join(LOCK_FILE)) else {
        return false;
    };
    match f.try_lock_shared() {
        Ok(()) => {
            let _ = f.unlock();
            false
        }
        Err(_) => true,
    }
}

/// Check an output file before a long run: refused when it exists unless `force`, and
/// always when it is one of the command's `inputs` (no command overwrites its input).
/// `flag` names the option that gave the path.
///
/// ```
/// use std::path::Path;
/// use cempack::io::output_set::check_target;
/// let dir = std::env::temp_dir().join(format!("cempack-doc-target-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let a = dir.join("a.img");
/// std::fs::write(&a, b"x").unwrap();
/// assert!(check_target(&a, &[], false, "--out").is_err());
/// assert!(check_target(&a, &[], true, "--out").is_ok());
/// assert!(check_target(&a, &[&a], true, "--out").unwrap_err().to_string().contains("input"));
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn check_target(out: &Path, inputs: &[&Path], force: bool, flag: &str) -> Result<()> {
    let canon = |p: &Path| -> Option<PathBuf> {
        if let Ok(c) = p.canonicalize() {
            return Some(c);
        }
        let parent = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        Some(parent.canonicalize().ok()?.join(p.file_name()?))
    };
    let o = canon(out);
    for i in inputs {
        if o.is_some() && canon(i) == o {
            return Err(Error::invalid(
                flag,
                format!(
                    "{} is also this command's input: it would be overwritten while it is read; \
                     write to another file",
                    out.display()
                ),
            ));
        }
    }
    if out.exists() && !force {
        return Err(Error::invalid(
            flag,
            format!("{} exists; pass --force to replace it", out.display()),
        ));
    }
    Ok(())
}
