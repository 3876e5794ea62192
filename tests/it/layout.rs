//! The shape of the source tree that keeps it maintainable: no import circles among
//! the library's modules, a thin command-line layer, no source file too long to read.
//! (Read from `src/` as text: the test fails when a change breaks one of the rules.)

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The library module a file belongs to: its top-level module, and `io::x` for the
/// format modules (one per format, each its own node). None for the binary.
fn module_of(path: &Path) -> Option<String> {
    let rel = path.strip_prefix(src()).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|l| l == "mod") {
        parts.pop();
    }
    match parts[0].as_str() {
        "lib" | "main" | "cli" => None,
        "io" if parts.len() > 1 => Some(format!("io::{}", parts[1])),
        _ => Some(parts[0].clone()),
    }
}

/// The modules named by `crate::a::b` and `crate::{a, b::c}` in `code`.
fn uses(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let name = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    let mut add = |path: &str| {
        let first = name(path);
        if first == "io" {
            let rest = &path[first.len()..];
            if let Some(r) = rest.strip_prefix("::") {
                let second = name(r);
                if !second.is_empty() && second.chars().next().unwrap().is_lowercase() {
                    out.insert(format!("io::{second}"));
                    return;
                }
            }
        }
        if !first.is_empty() && first != "self" {
            out.insert(first);
        }
    };
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + 7..];
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                add(item.trim());
            }
        } else {
            add(rest);
        }
    }
    out
}

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    sources(&src(), &mut files);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let Some(m) = module_of(&f) else { continue };
        let text = std::fs::read_to_string(&f).unwrap();
        // Unit tests may reach anywhere; doc comments and comments name without using.
        let code = text.split("#[cfg(test)]").next().unwrap();
        let code: String = code
            .lines()
            .map(|l| l.split("//").next().unwrap())
            .collect::<Vec<_>>()
            .join("\n");
        let entry = g.entry(m.clone()).or_default();
        for u in uses(&code) {
            if u != m && !m.starts_with(&format!("{u}::")) {
                entry.insert(u);
            }
        }
    }
    g
}

/// Modules that reach `from` again through their uses.
fn circle_through(g: &BTreeMap<String, BTreeSet<String>>, from: &str) -> Option<Vec<String>> {
    let mut stack = vec![(from.to_string(), vec![from.to_string()])];
    let mut seen = BTreeSet::new();
    while let Some((m, path)) = stack.pop() {
        for next in g.get(&m).into_iter().flatten() {
            if next == from {
                return Some(path.clone());
            }
            if seen.insert(next.clone()) {
                let mut p = path.clone();
                p.push(next.clone());
                stack.push((next.clone(), p));
            }
        }
    }
    None
}

#[test]
fn no_import_circles_among_the_library_modules() {
    let g = graph();
    assert!(g.len() > 20, "the scan found {} modules", g.len());
    assert!(g["pipeline"].contains("generate"), "the scan sees uses");
    let circles: Vec<_> = g.keys().filter_map(|m| circle_through(&g, m)).collect();
    assert!(circles.is_empty(), "import circles: {circles:?}");
}

#[test]
fn the_scan_finds_a_circle_when_there_is_one() {
    let mut g = graph();
    g.get_mut("psd").unwrap().insert("pipeline".into());
    assert!(circle_through(&g, "psd").is_some());
}

#[test]
fn the_cli_is_thin_and_no_file_is_too_long() {
    let mut files = Vec::new();
    sources(&src(), &mut files);
    let lines = |p: &Path| std::fs::read_to_string(p).unwrap().lines().count();
    let cli: usize = files
        .iter()
        .filter(|f| f.starts_with(src().join("cli")))
        .map(|f| lines(f))
        .sum();
    assert!(cli > 200 && cli < 1500, "src/cli holds {cli} lines");
    for f in &files {
        let n = lines(f);
        assert!(n <= 1000, "{} has {n} lines", f.display());
        if f.starts_with(src().join("engine")) {
            assert!(n <= 800, "the engine's {} has {n} lines", f.display());
        }
    }
}

/// Unsafe code lives in one module with its proofs; the crate denies it elsewhere.
#[test]
fn unsafe_code_only_in_engine_sys() {
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    assert!(lib.contains("#![deny(unsafe_code)]"));
    let mut files = Vec::new();
    sources(&src(), &mut files);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        if f.ends_with("engine/sys.rs") {
            assert!(text.contains("// SAFETY:"));
            continue;
        }
        let code: String = text
            .lines()
            .map(|l| l.split("//").next().unwrap())
            .collect();
        assert!(
            !code.contains("unsafe {")
                && !code.contains("unsafe impl")
                && !code.contains("unsafe fn"),
            "{} holds unsafe code",
            f.display()
        );
    }
}
