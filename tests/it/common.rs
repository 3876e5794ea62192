//! Shared test helpers.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// The repository's `fixtures/` folder.
pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

/// A fresh empty folder under the target dir, unique per test name.
pub fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run the `cempack` binary.
pub fn cempack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cempack"))
        .args(args)
        // Tables calibrated on the fly go to the target dir, never to the user's cache.
        .env(
            "CEMPACK_CACHE",
            PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cempack-cache"),
        )
        .output()
        .expect("run cempack")
}

/// Stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Hex SHA-256 of bytes.
pub fn sha256(bytes: &[u8]) -> String {
    use sha2::Digest;
    let d = sha2::Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}
