//! The table of bad inputs (`fixtures/bad-inputs.toml`, issue 24): every command and
//! reader, each case checked for its exit code, the first line of its message, a bound on
//! its time, and that it leaves nothing beside its inputs.

use crate::common::{fixture, scratch};
use std::collections::BTreeSet;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, serde::Deserialize)]
struct Table {
    case: Vec<Case>,
}

#[derive(Debug, serde::Deserialize)]
struct Case {
    name: String,
    args: Vec<String>,
    #[serde(default = "two")]
    code: i32,
    first: String,
    #[serde(default)]
    files: std::collections::BTreeMap<String, String>,
}

fn two() -> i32 {
    2
}

fn content(v: &str) -> Vec<u8> {
    if let Some(p) = v.strip_prefix("@gzip:") {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(&std::fs::read(fixture(p)).unwrap()).unwrap();
        e.finish().unwrap()
    } else if let Some(h) = v.strip_prefix("@bytes:") {
        (0..h.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&h[i..i + 2], 16).unwrap())
            .collect()
    } else if let Some(p) = v.strip_prefix("@fixture:") {
        std::fs::read(fixture(p)).unwrap()
    } else {
        v.as_bytes().to_vec()
    }
}

/// Every path under `dir` (files and folders), relative.
fn tree(dir: &Path) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            out.insert(p.strip_prefix(dir).unwrap().display().to_string());
            if p.is_dir() {
                stack.push(p);
            }
        }
    }
    out
}

/// Run one case; `Err` says what is wrong.
fn run(c: &Case, root: &Path) -> Result<(), String> {
    let dir = root.join(&c.name);
    std::fs::create_dir_all(&dir).unwrap();
    for (name, v) in &c.files {
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, content(v)).unwrap();
    }
    let before = tree(&dir);
    let t0 = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_cempack"))
        .args(&c.args)
        .current_dir(&dir)
        .env("CEMPACK_CACHE", root.join(".cache"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            return Err("hangs (over 60 s)".into());
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let mut err = String::new();
    use std::io::Read;
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let first = err.lines().next().unwrap_or("");
    if status.code() != Some(c.code) {
        return Err(format!("exit {:?}, not {}: {first}", status.code(), c.code));
    }
    if !first.starts_with(&c.first) {
        return Err(format!(
            "first line\n    {first}\n  expected to start with\n    {}",
            c.first
        ));
    }
    let left: Vec<String> = tree(&dir).difference(&before).cloned().collect();
    if !left.is_empty() {
        return Err(format!("left {left:?}"));
    }
    Ok(())
}

#[test]
fn every_bad_input_exits_2_with_its_message_and_leaves_nothing() {
    let text = std::fs::read_to_string(fixture("bad-inputs.toml")).unwrap();
    let table: Table = toml::from_str(&text).unwrap();
    assert!(table.case.len() >= 150, "{} cases", table.case.len());
    let names: BTreeSet<&str> = table.case.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names.len(), table.case.len(), "case names are unique");
    // Every command of the binary has cases.
    for cmd in [
        "generate",
        "pack",
        "calibrate",
        "batch",
        "analyze",
        "convert",
        "render",
        "distribute",
        "reproduce-paper",
    ] {
        assert!(
            table
                .case
                .iter()
                .any(|c| c.args.first().map(String::as_str) == Some(cmd)),
            "no case for {cmd}"
        );
    }
    let root = scratch("bad-inputs");
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..4 {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(c) = table.case.get(i) else { break };
                if let Err(e) = run(c, &root) {
                    failures.lock().unwrap().push(format!("{}: {e}", c.name));
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    assert!(
        failures.is_empty(),
        "{} of {} cases fail:\n{}",
        failures.len(),
        table.case.len(),
        failures.join("\n")
    );
}
