//! The fuzz suite (issue 24, item 4): every reader of the library fed arbitrary bytes and
//! mutated copies of a small seed corpus (`fuzz/corpus/<reader>/`, plus seeds made here
//! at run time), asserting for each input
//!
//! - **no panic**: the reader returns `Ok` or `Err`;
//! - **bounded allocation**: the peak of the bytes allocated on the test's thread during
//!   the call, above what was allocated before it, stays under [`cap`]: 64 MiB + 16 x the
//!   input's size (a counting global allocator, [`Counting`], tracks per thread and only
//!   inside a fuzz case; any single request above 1 GiB inside a case saves the input and
//!   aborts the binary, since a failed allocation cannot be caught);
//! - **bounded time**: under [`TIME_LIMIT`] per input (a watchdog thread saves the input
//!   and aborts the binary when one input runs past [`HANG_LIMIT`]).
//!
//! Case counts: [`cases`] per strategy and reader (arbitrary bytes, mutated seeds);
//! `CEMPACK_FUZZ_CASES=N` sets them, `CEMPACK_FUZZ_SEED=N` changes the (otherwise fixed)
//! random stream. Each reader prints `fuzz: <reader>: N inputs ...` on stderr (see with
//! `cargo test --test it fuzz -- --nocapture`). Maintainers' notes: `fuzz/README.md`.

use cempack::engine::{checkpoint, Bed, BedSpec, GrainClass, PackParams};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------
// The counting allocator.

/// The global allocator of the test binary: the system allocator, counting the bytes of
/// the threads that are inside a fuzz case.
pub struct Counting;

thread_local! {
    static TRACKING: Cell<bool> = const { Cell::new(false) };
    static CURRENT: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
    /// Inside a fuzz case: panics are reported by the case, not by the panic hook.
    static QUIET: Cell<bool> = const { Cell::new(false) };
    /// Where the last panic of a fuzz case was.
    static PANIC_AT: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

/// Silence the panic hook inside fuzz cases (a shrinking run panics many times, and a
/// backtrace each time costs seconds); every other panic prints as before.
fn quiet_panics_in_cases() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if QUIET.with(|q| q.get()) {
                let at = info.location().map(|l| l.to_string()).unwrap_or_default();
                PANIC_AT.with(|p| *p.borrow_mut() = at);
            } else {
                default(info)
            }
        }));
    });
}

/// One request above this inside a fuzz case aborts the binary with the input saved.
const HARD_LIMIT: usize = 1 << 30;

#[global_allocator]
static ALLOCATOR: Counting = Counting;

#[inline]
fn note(delta: isize, request: usize) {
    let _ = TRACKING.try_with(|t| {
        if !t.get() {
            return;
        }
        if request > HARD_LIMIT {
            t.set(false);
            abort_with_case(&format!(
                "an allocation of {request} bytes (more than the hard limit of {HARD_LIMIT})"
            ));
        }
        let _ = CURRENT.try_with(|c| {
            let now = c.get() + delta;
            c.set(now);
            let _ = PEAK.try_with(|p| {
                if now > p.get() {
                    p.set(now)
                }
            });
        });
    });
}

// SAFETY: every call is forwarded to `System`; the bookkeeping touches only `Cell`s of
// `Copy` types in const-initialised thread-locals (no allocation, no destructor), and
// never unwinds (the over-limit path aborts).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size() as isize, layout.size());
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size() as isize, layout.size());
        System.alloc_zeroed(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note(-(layout.size() as isize), 0);
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size as isize - layout.size() as isize, new_size);
        System.realloc(ptr, layout, new_size)
    }
}

// ---------------------------------------------------------------------------------------
// Running one case.

/// Most an input may take.
const TIME_LIMIT: Duration = Duration::from_secs(1);
/// An input still running after this is a hang: the watchdog aborts the binary.
const HANG_LIMIT: Duration = Duration::from_secs(30);

/// The cap on the peak allocation of one call for an input of `len` bytes.
fn cap(len: usize) -> usize {
    (64 << 20) + 16 * len
}

/// The case each fuzzing thread is in: when it started, the reader, the input.
type Running = HashMap<std::thread::ThreadId, (Instant, &'static str, Vec<u8>)>;

fn running() -> &'static Mutex<Running> {
    static R: OnceLock<Mutex<Running>> = OnceLock::new();
    R.get_or_init(|| {
        std::thread::spawn(watchdog);
        Mutex::new(HashMap::new())
    })
}

fn watchdog() {
    loop {
        std::thread::sleep(Duration::from_millis(500));
        let hung = running().lock().ok().and_then(|m| {
            m.values()
                .find(|c| c.0.elapsed() > HANG_LIMIT)
                .map(|c| (c.1, c.2.clone()))
        });
        if let Some((reader, input)) = hung {
            let path = save_input(reader, &input);
            eprintln!(
                "fuzz: {reader}: an input runs for more than {HANG_LIMIT:?} (a hang); saved to {} ({} bytes): {}",
                path.display(),
                input.len(),
                preview(&input)
            );
            std::process::abort();
        }
    }
}

/// Save the input of this thread's case and abort (called by the allocator, tracking
/// off).
fn abort_with_case(what: &str) -> ! {
    let id = std::thread::current().id();
    let case = running()
        .try_lock()
        .ok()
        .and_then(|m| m.get(&id).map(|c| (c.1, c.2.clone())));
    match case {
        Some((reader, input)) => {
            let path = save_input(reader, &input);
            eprintln!(
                "fuzz: {reader}: {what}; input saved to {} ({} bytes): {}",
                path.display(),
                input.len(),
                preview(&input)
            );
        }
        None => eprintln!("fuzz: {what} (input unknown)"),
    }
    std::process::abort();
}

/// `CEMPACK_FUZZ_LOG=1`: each input is written to `fuzz-failures/last-<reader>.bin`
/// before its case runs (what a stack overflow, which aborts unannounced, ran on).
fn log_inputs() -> bool {
    static L: OnceLock<bool> = OnceLock::new();
    *L.get_or_init(|| std::env::var_os("CEMPACK_FUZZ_LOG").is_some())
}

fn failures_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-failures")
}

fn save_input(reader: &str, input: &[u8]) -> PathBuf {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    input.hash(&mut h);
    let dir = failures_dir();
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join(format!("{reader}-{:016x}.bin", h.finish()));
    let _ = std::fs::write(&path, input);
    path
}

/// The first bytes of an input, escaped.
fn preview(input: &[u8]) -> String {
    let n = input.len().min(600);
    let mut s = format!("b\"{}\"", input[..n].escape_ascii());
    if n < input.len() {
        s.push_str(&format!("... ({} more bytes)", input.len() - n));
    }
    s
}

/// An input as proptest shows it: escaped bytes.
#[derive(Clone)]
pub struct Input(pub Vec<u8>);

impl std::fmt::Debug for Input {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&preview(&self.0))
    }
}

/// Inputs per reader seen in this run.
fn counts() -> &'static Mutex<HashMap<&'static str, u64>> {
    static C: OnceLock<Mutex<HashMap<&'static str, u64>>> = OnceLock::new();
    C.get_or_init(|| Mutex::new(HashMap::new()))
}

/// Call `f` on `input` as a fuzz case of `reader`: no panic, allocation under
/// [`cap`], time under [`TIME_LIMIT`].
pub fn run_case(
    reader: &'static str,
    input: &[u8],
    f: &dyn Fn(&[u8]),
) -> Result<(), TestCaseError> {
    quiet_panics_in_cases();
    let id = std::thread::current().id();
    running()
        .lock()
        .unwrap()
        .insert(id, (Instant::now(), reader, input.to_vec()));
    *counts().lock().unwrap().entry(reader).or_default() += 1;
    if log_inputs() {
        let _ = std::fs::create_dir_all(failures_dir());
        let _ = std::fs::write(failures_dir().join(format!("last-{reader}.bin")), input);
    }
    CURRENT.with(|c| c.set(0));
    PEAK.with(|p| p.set(0));
    QUIET.with(|q| q.set(true));
    TRACKING.with(|t| t.set(true));
    let start = Instant::now();
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(input)));
    let elapsed = start.elapsed();
    TRACKING.with(|t| t.set(false));
    QUIET.with(|q| q.set(false));
    let peak = PEAK.with(|p| p.get()).max(0) as usize;
    running().lock().unwrap().remove(&id);
    let fail = |what: String| {
        let path = save_input(reader, input);
        TestCaseError::fail(format!(
            "{reader}: {what}; input saved to {} ({} bytes): {}",
            path.display(),
            input.len(),
            preview(input)
        ))
    };
    if let Err(p) = r {
        let msg = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        let at = PANIC_AT.with(|p| p.borrow().clone());
        return Err(fail(format!("panicked: {msg} (at {at})")));
    }
    if peak > cap(input.len()) {
        return Err(fail(format!(
            "allocated {peak} bytes at the peak, above the cap of {} (64 MiB + 16 x the input)",
            cap(input.len())
        )));
    }
    if elapsed > TIME_LIMIT {
        return Err(fail(format!(
            "took {elapsed:?}, above the limit of {TIME_LIMIT:?}"
        )));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Inputs.

/// Cases per strategy and reader: `CEMPACK_FUZZ_CASES`, else 1000.
fn cases() -> u32 {
    std::env::var("CEMPACK_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000)
}

fn runner(salt: u64) -> TestRunner {
    let seed: u64 = std::env::var("CEMPACK_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(24);
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&salt.to_le_bytes());
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        max_shrink_iters: 2000,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &key))
}

/// Number-like replacements: huge, negative, not a number, overflowing.
const NUMBERS: &[&str] = &[
    "1e308",
    "-1e308",
    "1e309",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "infinity",
    "-1",
    "-0",
    "0",
    "0.0",
    "1e-308",
    "5e-324",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "99999999999999999999999999",
    "100000",
    "1000000",
    "2147483648",
    "1e30",
    "1e-9",
    "0x10",
    "1_000",
    "",
    "3",
    "1.5",
    "65536",
];

/// Header sizes that overflow or that no file of the corpus holds (only through
/// [`huge_sizes`]).
const HUGE_DIMS: &[&str] = &[
    "100000",
    "4294967296",
    "18446744073709551615",
    "2097152",
    "65536",
    "1000",
];

/// Whether inputs that give huge sizes are run (`CEMPACK_FUZZ_HUGE_SIZES=0` skips
/// them): `.img`/`.pimg` headers announcing more voxels than [`SMALL_HEADER_VOXELS`],
/// and configs with a number above [`SMALL_NUMBER`] for [`fuzz_config_resolved`]. Those
/// are the checked voxel counts and the sizes checked before shapes are built of issue
/// 24, item 1.
fn huge_sizes() -> bool {
    std::env::var("CEMPACK_FUZZ_HUGE_SIZES").map_or(true, |v| v != "0")
}

/// With [`huge_sizes`] off, headers announcing more voxels than this are skipped.
const SMALL_HEADER_VOXELS: u128 = 1 << 22;

/// Tokens the readers look for, to splice into inputs.
const TOKENS: &[&str] = &[
    "Version:",
    "X_Size:",
    "Y_Size:",
    "Z_Size:",
    "Image_Size:",
    "Image_Resolution:",
    "#THAMES:",
    "Resolution:",
    "\n",
    "\r\n",
    ",",
    ";",
    "\t",
    " ",
    "#",
    "=",
    "\"",
    "[",
    "]",
    "[sweep]",
    "[generate]",
    "[pack]",
    "{",
    "}",
    ":",
    "%",
    "\u{feff}",
    "\u{fffd}",
    "\0",
    "Diameter (um)",
    "radius [mm]",
    "size (nm)",
    "cumulative passing (%)",
    "retained",
    "number",
    "id,phase,x,y,z,diameter_voxels,voxels",
    "replicates = ",
    "seed = ",
    "jobs = ",
    "\"grains\":",
    "\"points\":",
    "\"history\":",
    "e",
    "-",
    ".",
    "9",
];

/// One change to a seed.
#[derive(Debug, Clone)]
enum Mutation {
    Flip(Index, u8),
    Set(Index, u8),
    Insert(Index, Vec<u8>),
    Token(Index, Index),
    Delete(Index, usize),
    Truncate(Index),
    Duplicate(Index, usize, Index),
    Number(Index, Index),
    /// A header size of an image replaced by a huge value ([`huge_sizes`]).
    HeaderDims(Index, Index),
}

fn mutation(images: bool) -> BoxedStrategy<Mutation> {
    let idx = any::<Index>;
    let common = prop_oneof![
        (idx(), 0u8..8).prop_map(|(i, b)| Mutation::Flip(i, b)),
        (idx(), any::<u8>()).prop_map(|(i, b)| Mutation::Set(i, b)),
        (idx(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, b)| Mutation::Insert(i, b)),
        (idx(), idx()).prop_map(|(i, t)| Mutation::Token(i, t)),
        (idx(), 1usize..64).prop_map(|(i, n)| Mutation::Delete(i, n)),
        idx().prop_map(Mutation::Truncate),
        (idx(), 1usize..256, idx()).prop_map(|(i, n, j)| Mutation::Duplicate(i, n, j)),
        (idx(), idx()).prop_map(|(i, r)| Mutation::Number(i, r)),
        (idx(), idx()).prop_map(|(i, r)| Mutation::Number(i, r)),
    ];
    if images && huge_sizes() {
        prop_oneof![
            8 => common,
            1 => (idx(), idx()).prop_map(|(i, r)| Mutation::HeaderDims(i, r)),
        ]
        .boxed()
    } else {
        common.boxed()
    }
}

/// The spans of the numeric tokens of `b` (digits with signs, points and exponents).
fn numbers(b: &[u8]) -> Vec<(usize, usize)> {
    let numeric = |c: u8| c.is_ascii_digit() || matches!(c, b'.' | b'-' | b'+' | b'e' | b'E');
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if numeric(b[i]) {
            let s = i;
            while i < b.len() && numeric(b[i]) {
                i += 1;
            }
            if b[s..i].iter().any(u8::is_ascii_digit) {
                out.push((s, i));
            }
        } else {
            i += 1;
        }
    }
    out
}

/// The spans of the values of an image header's size keywords.
fn header_dim_values(b: &[u8]) -> Vec<(usize, usize)> {
    let head = &b[..b.len().min(512)];
    let mut out = Vec::new();
    for key in [&b"X_Size:"[..], b"Y_Size:", b"Z_Size:", b"Image_Size:"] {
        if let Some(k) = head.windows(key.len()).position(|w| w == key) {
            let mut s = k + key.len();
            while s < head.len() && head[s] == b' ' {
                s += 1;
            }
            let mut e = s;
            while e < head.len() && !head[e].is_ascii_whitespace() {
                e += 1;
            }
            out.push((s, e));
        }
    }
    out
}

fn apply(seed: &[u8], muts: &[Mutation]) -> Vec<u8> {
    let mut b = seed.to_vec();
    let at = |i: &Index, len: usize| if len == 0 { 0 } else { i.index(len + 1) };
    for m in muts {
        match m {
            Mutation::Flip(i, bit) if !b.is_empty() => {
                let k = i.index(b.len());
                b[k] ^= 1 << bit;
            }
            Mutation::Set(i, v) if !b.is_empty() => {
                let k = i.index(b.len());
                b[k] = *v;
            }
            Mutation::Insert(i, bytes) => {
                let k = at(i, b.len());
                b.splice(k..k, bytes.iter().copied());
            }
            Mutation::Token(i, t) => {
                let k = at(i, b.len());
                let tok = TOKENS[t.index(TOKENS.len())].as_bytes();
                b.splice(k..k, tok.iter().copied());
            }
            Mutation::Delete(i, n) if !b.is_empty() => {
                let k = i.index(b.len());
                let e = (k + n).min(b.len());
                b.drain(k..e);
            }
            Mutation::Truncate(i) => {
                let k = at(i, b.len());
                b.truncate(k);
            }
            Mutation::Duplicate(i, n, j) if !b.is_empty() => {
                let k = i.index(b.len());
                let e = (k + n).min(b.len());
                let span = b[k..e].to_vec();
                let d = at(j, b.len());
                b.splice(d..d, span);
            }
            Mutation::Number(i, r) => {
                let spans = numbers(&b);
                if !spans.is_empty() {
                    let (s, e) = spans[i.index(spans.len())];
                    b.splice(s..e, NUMBERS[r.index(NUMBERS.len())].bytes());
                }
            }
            Mutation::HeaderDims(i, r) => {
                let spans = header_dim_values(&b);
                if !spans.is_empty() {
                    let (s, e) = spans[i.index(spans.len())];
                    b.splice(s..e, HUGE_DIMS[r.index(HUGE_DIMS.len())].bytes());
                }
            }
            _ => {}
        }
    }
    b
}

/// Bytes without structure, and soups of the readers' tokens and numbers.
fn arbitrary() -> BoxedStrategy<Input> {
    let soup = prop::collection::vec(
        prop_oneof![
            any::<Index>().prop_map(|i| TOKENS[i.index(TOKENS.len())].as_bytes().to_vec()),
            any::<Index>().prop_map(|i| NUMBERS[i.index(NUMBERS.len())].as_bytes().to_vec()),
            prop::collection::vec(any::<u8>(), 1..4),
        ],
        0..64,
    )
    .prop_map(|parts| Input(parts.concat()));
    prop_oneof![
        prop::collection::vec(any::<u8>(), 0..1024).prop_map(Input),
        soup,
    ]
    .boxed()
}

fn mutated(seeds: &'static [Vec<u8>], images: bool) -> BoxedStrategy<Input> {
    (
        0..seeds.len(),
        prop::collection::vec(mutation(images), 1..6),
    )
        .prop_map(move |(k, muts)| Input(apply(&seeds[k], &muts)))
        .boxed()
}

/// The corpus files of `reader` (`fuzz/corpus/<reader>/`).
fn corpus(reader: &str) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(reader);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

/// A scratch folder for the readers that take a path.
fn scratch(reader: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-{reader}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run `f` on `cases()` arbitrary inputs and `cases()` mutated seeds, then print how many
/// inputs `reader` saw. `skip` leaves out inputs another item of issue 24 is about.
fn fuzz(
    reader: &'static str,
    seeds: Vec<Vec<u8>>,
    images: bool,
    skip: fn(&[u8]) -> bool,
    f: &dyn Fn(&[u8]),
) {
    let start = Instant::now();
    assert!(!seeds.is_empty(), "{reader}: no seeds");
    let seeds: &'static [Vec<u8>] = Box::leak(seeds.into_boxed_slice());
    // Every seed as it is, first.
    for s in seeds {
        if let Err(e) = run_case(reader, s, f) {
            panic!("{e}");
        }
    }
    let skipped = std::sync::atomic::AtomicU64::new(0);
    let body = |Input(b): Input| {
        if skip(&b) {
            skipped.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return Ok(());
        }
        run_case(reader, &b, f)
    };
    let salt = reader
        .bytes()
        .fold(0u64, |h, c| h.wrapping_mul(31).wrapping_add(c as u64));
    if let Err(e) = runner(salt).run(&arbitrary(), body) {
        panic!("{reader} (arbitrary bytes): {e}");
    }
    if let Err(e) = runner(salt ^ 1).run(&mutated(seeds, images), body) {
        panic!("{reader} (mutated corpus): {e}");
    }
    let n = counts().lock().unwrap().get(reader).copied().unwrap_or(0);
    let skipped = skipped.into_inner();
    eprintln!(
        "fuzz: {reader}: {n} inputs ({} seeds, {} arbitrary and {} mutated cases{}) in {:.1} s",
        seeds.len(),
        cases(),
        cases(),
        if skipped > 0 {
            format!(", {skipped} skipped")
        } else {
            String::new()
        },
        start.elapsed().as_secs_f64()
    );
}

fn no_skip(_: &[u8]) -> bool {
    false
}

// ---------------------------------------------------------------------------------------
// The readers.

/// The voxel count an image header announces, as the reader would take it (`None`:
/// headerless or not a header).
fn header_voxels(b: &[u8]) -> Option<u128> {
    let text = String::from_utf8_lossy(&b[..b.len().min(4096)]);
    let mut t = text.split_ascii_whitespace().filter(|w| *w != "#THAMES:");
    if t.next() != Some("Version:") {
        return None;
    }
    let mut n: u128 = 1;
    let mut any = false;
    while let Some(w) = t.next() {
        let cube = w == "Image_Size:";
        if matches!(w, "X_Size:" | "Y_Size:" | "Z_Size:") || cube {
            let v: u128 = t.next()?.parse().ok()?;
            n = n.saturating_mul(if cube { v.saturating_pow(3) } else { v });
            any = true;
            if cube {
                break;
            }
        } else if w == "Image_Resolution:" {
            break;
        }
    }
    any.then_some(n)
}

/// With [`huge_sizes`] off: skip images whose header announces many voxels.
fn skip_huge_header(b: &[u8]) -> bool {
    !huge_sizes() && header_voxels(b).is_some_and(|n| n > SMALL_HEADER_VOXELS)
}

/// A headerless CEMHYD3D 3.0 image: 100^3 values.
fn headerless_img() -> Vec<u8> {
    let mut s = String::with_capacity(2_100_000);
    for i in 0..1_000_000u32 {
        let v = match i % 97 {
            0 => 2,
            1..=40 => 1,
            41 => 5,
            _ => 0,
        };
        s.push_str(&v.to_string());
        s.push('\n');
    }
    s.into_bytes()
}

#[test]
fn fuzz_img() {
    use cempack::io::vcctl::{read_img, VoxelOrder};
    let mut seeds = corpus("img");
    seeds.push(headerless_img());
    fuzz("img", seeds, true, skip_huge_header, &|b| {
        let _ = read_img(b, None);
        let _ = read_img(b, Some(VoxelOrder::XFastest));
    });
}

#[test]
fn fuzz_pimg() {
    use cempack::io::vcctl::{read_pimg, VoxelOrder};
    let mut seeds = corpus("pimg");
    seeds.extend(corpus("img"));
    fuzz("pimg", seeds, true, skip_huge_header, &|b| {
        let _ = read_pimg(b, None);
        let _ = read_pimg(b, Some(VoxelOrder::XFastest));
    });
}

#[test]
fn fuzz_psd_table() {
    use cempack::grain::Digitisation;
    fuzz("psd-table", corpus("psd-table"), false, no_skip, &|b| {
        if let Ok(p) = cempack::io::psd_table::read(b) {
            let _ = p.classes(Digitisation::Genmic, 1.0);
            let _ = p.classes(Digitisation::Paper, 0.5);
            let _ = p.truncated(50.0);
            let _ = p.median_um();
        }
    });
}

#[test]
fn fuzz_pfc() {
    fuzz("pfc", corpus("pfc"), false, no_skip, &|b| {
        if let Ok(f) = cempack::io::pfc::read(b) {
            let _ = f.volume(cempack::phase::C3A) + f.surface(cempack::phase::K2SO4);
            let _ = f.has_alkali_sulfates();
        }
    });
}

#[test]
fn fuzz_correlation() {
    fuzz("correlation", corpus("correlation"), false, no_skip, &|b| {
        if let Ok(c) = cempack::io::correlation::read(b) {
            for r in [0.0, 0.5, 1.0, 2.5, 1e9, f64::NAN] {
                let _ = c.normalised(r);
                let _ = c.interpolate(r);
            }
            let _ = (c.s0(), c.max_r_um());
            let _ = cempack::io::correlation::write(&mut Vec::new(), &c);
        }
    });
}

#[test]
fn fuzz_particles_csv() {
    fuzz(
        "particles-csv",
        corpus("particles-csv"),
        false,
        no_skip,
        &|b| {
            let _ = cempack::io::particles::read(b);
        },
    );
}

/// The full key set of the options, as TOML (seeds made at run time).
fn options_toml() -> (Vec<u8>, Vec<u8>) {
    let g = toml::to_string(&cempack::pipeline::GenerateOptions::default()).unwrap();
    let p = toml::to_string(&cempack::pipeline::PackOptions::default()).unwrap();
    (g.into_bytes(), p.into_bytes())
}

#[test]
fn fuzz_config_toml() {
    use cempack::pipeline::{config, GenerateOptions, PackOptions};
    let mut seeds = corpus("config-toml");
    seeds.extend(corpus("pack-toml"));
    let (g, p) = options_toml();
    seeds.extend([g, p]);
    fuzz("config-toml", seeds, false, no_skip, &|b| {
        let text = String::from_utf8_lossy(b);
        let path = Path::new("fuzz.toml");
        if let Ok(o) = config::from_toml::<GenerateOptions>(&text, path) {
            let _ = o.validate().map_err(|e| config::locate(e, &text, path));
        }
        if let Ok(o) = config::from_toml::<PackOptions>(&text, path) {
            let _ = o.validate().map_err(|e| config::locate(e, &text, path));
        }
    });
}

#[test]
fn fuzz_config_json() {
    use cempack::pipeline::{config, GenerateOptions};
    let dir = scratch("config-json");
    let mut seeds = corpus("config-json");
    seeds.push(serde_json::to_vec(&GenerateOptions::default()).unwrap());
    let file = dir.join("job.json");
    fuzz("config-json", seeds, false, no_skip, &|b| {
        std::fs::write(&file, b).unwrap();
        if let Ok((o, _)) = config::read_file::<GenerateOptions>(&file) {
            let _ = o.validate();
        }
    });
}

#[test]
fn fuzz_batch_plan() {
    let dir = scratch("batch-plan");
    std::fs::write(dir.join("jobs.csv"), &corpus("jobs-csv")[0]).unwrap();
    let plan = dir.join("plan.toml");
    let seeds: Vec<Vec<u8>> = corpus("batch-plan")
        .into_iter()
        .filter(|s| !s.starts_with(b"psd,"))
        .collect();
    fuzz("batch-plan", seeds, false, no_skip, &|b| {
        std::fs::write(&plan, b).unwrap();
        let _ = cempack::study::batch::plan_jobs(&plan);
    });
}

#[test]
fn fuzz_jobs_csv() {
    let dir = scratch("jobs-csv");
    let plan = dir.join("plan.toml");
    std::fs::write(
        &plan,
        "seed = 5\njobs = \"jobs.csv\"\n[generate]\nmethod = \"rsa\"\nsize = \"30\"\nmax-diameter-um = 22\n",
    )
    .unwrap();
    let csv = dir.join("jobs.csv");
    fuzz("jobs-csv", corpus("jobs-csv"), false, no_skip, &|b| {
        std::fs::write(&csv, b).unwrap();
        let _ = cempack::study::batch::plan_jobs(&plan);
    });
}

/// The bed the checkpoint inputs are restored into.
fn checkpoint_bed() -> (PackParams, BedSpec) {
    let spec = BedSpec {
        dims: [20, 20, 40],
        resolution_um: 1.0,
        digitisation: cempack::grain::Digitisation::Paper,
        classes: vec![GrainClass { size: 3, count: 10 }],
    };
    (PackParams::default(), spec)
}

/// A checkpoint of [`checkpoint_bed`] after a few iterations (made now: the
/// fingerprint and engine id follow the build).
fn checkpoint_seed() -> Vec<u8> {
    let (params, spec) = checkpoint_bed();
    let mut bed = Bed::from_rsa(&params, &spec).unwrap();
    for _ in 0..3 {
        bed.step();
    }
    let mut out = Vec::new();
    checkpoint::write(&mut out, &bed.checkpoint(0.25)).unwrap();
    out
}

#[test]
fn fuzz_checkpoint() {
    let (params, spec) = checkpoint_bed();
    let mut seeds = corpus("checkpoint");
    let made = checkpoint_seed();
    if std::env::var_os("CEMPACK_FUZZ_WRITE_CORPUS").is_some() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/checkpoint");
        std::fs::write(dir.join("bed.ckpt.json"), &made).unwrap();
    }
    seeds.push(made);
    fuzz("checkpoint", seeds, false, no_skip, &|b| {
        if let Ok(ck) = checkpoint::read(b) {
            let _ = Bed::restore(&params, &spec, &ck);
        }
    });
}

#[test]
fn fuzz_calibration_table() {
    let dir = scratch("calibration-table");
    let file = dir.join("table.json");
    let params = PackParams::default();
    fuzz(
        "calibration-table",
        corpus("calibration-table"),
        false,
        no_skip,
        &|b| {
            std::fs::write(&file, b).unwrap();
            if let Ok(t) = cempack::pack_method::read_table(&file) {
                let _ = t.check_current("paper");
                let _ = t.check_settings(&params);
                let _ = t.check_protocol(false, None);
                let _ = t.check_protocol(true, None);
                let _ = t.range();
                for phi in [0.0, 0.5, 0.55, 0.6, 0.64, 1.0, f64::NAN] {
                    let _ = t.cof_for(phi);
                }
            }
        },
    );
}

/// The command line's value parsers (sizes, memory, friction lists, slices, export
/// formats, solid phases, `--phase`).
#[test]
fn fuzz_option_values() {
    let seeds: Vec<Vec<u8>> = [
        "100x100x200",
        "50",
        "8G",
        "512MiB",
        "0,0.1,0.5,1",
        "xy:50",
        "yz",
        "npy,vti,raw",
        "c3s,c2s",
        "gypsum:0.05",
        "flyash:0.2:cement141",
        "x-fastest",
        "paper",
    ]
    .iter()
    .map(|s| s.as_bytes().to_vec())
    .collect();
    fuzz("option-values", seeds, false, no_skip, &|b| {
        let s = String::from_utf8_lossy(b);
        let _ = cempack::pipeline::parse_size(&s);
        let _ = cempack::pipeline::parse_memory(&s);
        let _ = cempack::pipeline::parse_cofs(&s);
        let _ = cempack::render::slice::Slice::parse(&s, [10, 20, 30]);
        let _ = cempack::export::Format::parse_list(&s);
        let _ = cempack::export::SolidPhases::parse(&s);
        let _ = cempack::mix::parse_phase_arg(&s);
        let _ = cempack::io::vcctl::VoxelOrder::parse(&s);
        let _ = cempack::grain::Digitisation::parse(&s);
    });
}

// ---------------------------------------------------------------------------------------
// The harness itself.

/// The allocator sees a case's allocations and the cap holds them to account.
#[test]
fn harness_catches_a_large_allocation_and_a_panic() {
    let big = run_case("harness", b"x", &|_| {
        let v = vec![1u8; 80 << 20];
        std::hint::black_box(&v);
    });
    assert!(
        big.unwrap_err().to_string().contains("above the cap"),
        "the cap"
    );
    let panic = run_case("harness", b"y", &|_| panic!("boom"));
    assert!(panic.unwrap_err().to_string().contains("panicked: boom"));
    assert!(run_case("harness", b"z", &|b| {
        std::hint::black_box(b.to_vec());
    })
    .is_ok());
}

#[test]
fn header_voxels_reads_every_form() {
    assert_eq!(
        header_voxels(b"Version: 7.0\nX_Size: 2\nY_Size: 3\nZ_Size: 4\n"),
        Some(24)
    );
    assert_eq!(
        header_voxels(b"Version: 3.0\nImage_Size: 10\n1\n"),
        Some(1000)
    );
    assert_eq!(
        header_voxels(
            b"#THAMES: Version: 5\n#THAMES: X_Size: 4294967296\n#THAMES: Y_Size: 4294967296\n"
        ),
        Some(1 << 64)
    );
    assert_eq!(header_voxels(b"1\n2\n"), None);
}

// ---------------------------------------------------------------------------------------
// What the suite found, as fixed cases (each fixed in the library).

/// A reader of the suite, by name, for the fixed cases.
fn call(reader: &str, b: &[u8]) {
    use cempack::grain::Digitisation;
    match reader {
        "psd-table" => {
            if let Ok(p) = cempack::io::psd_table::read(b) {
                let _ = p.classes(Digitisation::Paper, 0.5);
            }
        }
        "correlation" => {
            if let Ok(c) = cempack::io::correlation::read(b) {
                let _ = c.normalised(f64::NAN);
            }
        }
        other => panic!("no reader {other}"),
    }
}

#[test]
fn fuzz_regressions() {
    let cases: &[(&str, &[u8])] = &[
        // `Psd::classes` (paper rule): `2 * r as u32` overflowed for a diameter past 2^32 voxels.
        (
            "psd-table",
            b"Diameter (um),Cumulative passing (%)\n1,5\n18446744073709551615,100\n",
        ),
        ("psd-table", b"0.239\t0.000409\n4294967295\t0.006509\n"),
        // `Correlation::interpolate(NaN)` indexed point -1.
        ("correlation", b"2\n0 0.356035\n1 0.290914\n"),
    ];
    for (reader, input) in cases {
        let reader: &'static str = Box::leak(reader.to_string().into_boxed_str());
        let r = run_case(reader, input, &|b| call(reader, b));
        assert!(r.is_ok(), "{r:?}");
    }
}

/// A plan of 100,000 replicates (or a sweep whose product is as large) is refused before
/// its jobs are made: it took minutes and grew without bound.
#[test]
fn fuzz_regression_plan_size() {
    let dir = scratch("plan-size");
    let plan = dir.join("plan.toml");
    for text in [
        "replicates = 100000\n[generate]\nsize = 30\n",
        "replicates = 1000000\n[generate]\nsize = 30\n[sweep]\nwc = [0.3, 0.4]\n",
        "replicates = 200\n[generate]\nsize = 30\n[sweep]\nwc = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2]\nmax-diameter-um = [5, 6, 7, 8, 9, 10, 11, 12, 13, 14]\n",
    ] {
        std::fs::write(&plan, text).unwrap();
        let r = run_case("batch-plan", text.as_bytes(), &|_| {
            let _ = cempack::study::batch::plan_jobs(&plan);
        });
        assert!(r.is_ok(), "{r:?}");
    }
    // A value with a `\` (here a Windows path in a sweep, and a cell of a jobs CSV) made
    // the job's name recurse without end: a stack overflow.
    std::fs::write(
        &plan,
        "[generate]\nsize = 30\n[sweep]\npsd = [\"C:\\\\data\\\\x.psd\", \"a\\\\b\"]\n",
    )
    .unwrap();
    let e = cempack::study::batch::plan_jobs(&plan)
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.psd"), "{e}");
    std::fs::write(dir.join("jobs.csv"), "psd,wc\ncement140,0.4\\\\5\n").unwrap();
    std::fs::write(&plan, "jobs = \"jobs.csv\"\n[generate]\nsize = 30\n").unwrap();
    assert!(cempack::study::batch::plan_jobs(&plan).is_err());
    std::fs::write(&plan, "replicates = 100000\n[generate]\nsize = 30\n").unwrap();
    let e = cempack::study::batch::plan_jobs(&plan)
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("the plan makes 100000 jobs (1 parameter points x 100000 replicates); a plan may make at most 10000: split it into several plans"),
        "{e}"
    );
}

/// The keys whose values size grains or boxes.
const SIZE_KEYS: &[&str] = &[
    "radius",
    "diameter",
    "diameter-um",
    "max-diameter-um",
    "median-um",
    "x0-um",
    "size",
    "box",
    "bed-height",
    "count",
    "min-diameter",
];

/// With [`huge_sizes`] off, a size key's number above this skips the input.
const SMALL_NUMBER: f64 = 200.0;

/// With [`huge_sizes`] off: skip configs whose sizes (a number above [`SMALL_NUMBER`],
/// not finite or too long to read, on the line of a [`SIZE_KEYS`] key) or resolution
/// (below 0.05 um) ask for grains or boxes beyond what the box checks of item 1 refuse.
fn skip_huge_numbers(b: &[u8]) -> bool {
    if huge_sizes() {
        return false;
    }
    b.split(|&c| c == b'\n').any(|line| {
        let Some(eq) = line.iter().position(|&c| c == b'=') else {
            return false;
        };
        let key = String::from_utf8_lossy(&line[..eq]);
        let key = key.trim().trim_matches('"');
        // TOML integers may hold `_` and be written in hex, octal or binary.
        let value: Vec<u8> = line[eq..].iter().copied().filter(|&c| c != b'_').collect();
        let radix = value.windows(2).any(|w| matches!(w, b"0x" | b"0o" | b"0b"));
        let vals: Vec<Option<f64>> = numbers(&value)
            .iter()
            .map(|&(s, e)| String::from_utf8_lossy(&value[s..e]).parse::<f64>().ok())
            .chain(radix.then_some(None))
            .collect();
        if key.starts_with("resolution") {
            return vals.iter().any(|v| !v.is_some_and(|v| v.abs() >= 0.05));
        }
        SIZE_KEYS.contains(&key)
            && vals
                .iter()
                .any(|v| !v.is_some_and(|v| v.abs() <= SMALL_NUMBER))
    })
}

/// A config read on to what a run resolves from it: the generate job (PSDs, cement,
/// phases, the box) and the pack bed (its classes and counts).
#[test]
fn fuzz_config_resolved() {
    use cempack::pipeline::{config, GenerateOptions, PackOptions};
    let mut seeds = corpus("config-toml");
    seeds.extend(corpus("pack-toml"));
    fuzz("config-resolved", seeds, false, skip_huge_numbers, &|b| {
        let text = String::from_utf8_lossy(b);
        let path = Path::new("fuzz.toml");
        if let Ok(o) = config::from_toml::<GenerateOptions>(&text, path) {
            let _ = cempack::pipeline::job_of(&o, None);
        }
        if let Ok(o) = config::from_toml::<PackOptions>(&text, path) {
            let _ = o.bed();
        }
    });
}
