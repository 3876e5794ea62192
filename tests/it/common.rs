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
    cempack_env(args, &[])
}

/// Run the `cempack` binary with extra environment variables.
pub fn cempack_env(args: &[&str], envs: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cempack"))
        .args(args)
        .envs(envs.iter().copied())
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

/// Start `cempack` with `args`, and kill it as soon as one of the checkpoint files
/// that `checkpoints()` lists is past iteration `past` (fails when the process ends
/// first, or after 300 s).
pub fn kill_past_checkpoint(args: &[String], checkpoints: impl Fn() -> Vec<PathBuf>, past: u64) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_cempack"))
        .args(args)
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start cempack");
    let t0 = std::time::Instant::now();
    let at = |f: &PathBuf| {
        std::fs::read(f)
            .ok()
            .and_then(|t| cempack::engine::checkpoint::read(&t[..]).ok())
            .map_or(0, |c| c.iteration)
    };
    while !checkpoints().iter().any(|f| at(f) > past) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it was killed"
        );
        assert!(t0.elapsed().as_secs() < 300, "no checkpoint after 300 s");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
}
