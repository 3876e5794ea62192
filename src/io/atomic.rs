//! Atomic output: write to a temporary file beside the target, rename when complete.
//!
//! A reader never sees a half-written output: if the writer fails or the process dies,
//! only a `.<name>.tmp-<pid>` file is left (and removed on error).

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The temporary path used while `path` is being written.
///
/// ```
/// let t = cempack::io::atomic::temp_path(std::path::Path::new("out/a.img"));
/// assert!(t.to_string_lossy().starts_with("out/.a.img.tmp-"));
/// ```
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Write `path` atomically through `body`, which gets a buffered writer.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("cempack-doc-atomic-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let p = dir.join("x.txt");
/// cempack::io::atomic::write_file(&p, |w| { use std::io::Write; w.write_all(b"hi")?; Ok(()) }).unwrap();
/// assert_eq!(std::fs::read(&p).unwrap(), b"hi");
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_file<F>(path: &Path, body: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<()>,
{
    write(path, body, false)
}

/// [`write_file`], with the data on the disk before the rename (`fsync`): after a
/// crash of the machine, too, `path` holds the old or the new contents, never an empty
/// file. For checkpoints, which replace the only copy of a run's state.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("cempack-doc-synced-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let p = dir.join("x.txt");
/// cempack::io::atomic::write_file_synced(&p, |w| { use std::io::Write; w.write_all(b"hi")?; Ok(()) }).unwrap();
/// assert_eq!(std::fs::read(&p).unwrap(), b"hi");
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_file_synced<F>(path: &Path, body: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<()>,
{
    write(path, body, true)
}

fn write<F>(path: &Path, body: F, sync: bool) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<()>,
{
    let tmp = temp_path(path);
    let run = || -> Result<()> {
        let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        body(&mut w).map_err(|e| e.in_file(path))?;
        w.flush().map_err(|e| Error::io(path, e))?;
        let file = w
            .into_inner()
            .map_err(|e| Error::io(path, e.into_error()))?;
        if sync {
            file.sync_all().map_err(|e| Error::io(path, e))?;
        }
        drop(file);
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    };
    let r = run();
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}
