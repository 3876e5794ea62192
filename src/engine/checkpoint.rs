//! Bed checkpoints: the state of a packing run between two iterations, from which
//! [`Bed::restore`](super::Bed::restore) continues exactly as the run that wrote it
//! (the same bed, byte for byte, for any thread count).
//!
//! A checkpoint is one JSON object (spec: `formats/checkpoint.md`):
//!
//! | field | meaning |
//! |---|---|
//! | `format` | `"cempack-checkpoint"` |
//! | `version` | 1 |
//! | `engine` | the engine id (`cempack-engine r<ENGINE_REVISION>`) that wrote it |
//! | `fingerprint` | 32 hex digits of SHA-256 of the run's parameters and bed ([`fingerprint`]) |
//! | `seed` | the master seed, for readers |
//! | `iteration` | iterations done |
//! | `moves` | unit moves done |
//! | `seconds` | wall seconds spent so far, over every piece of the run |
//! | `grains` | per particle, in id order: `[class, x, y, z]`, the size class (index into the bed's classes, largest first) and the reference voxel |
//! | `history` | per iteration: `[phi_bulk, mean_height, moved, phi_deep]`, the floats as the decimal digits of their IEEE-754 bits (JSON numbers do not bring every float back exactly) |
//!
//! What a checkpoint leaves out is rebuilt on restore and never changes a result: the
//! cell grid and neighbour lists (from the positions), the pair cache (filled again
//! as it is used) and the free-fall certificates (the skip is exact: a grain that is
//! computed moves as the skipped one would).
//!
//! ```
//! use cempack::engine::{checkpoint, Bed, BedSpec, GrainClass, PackParams};
//! let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
//!     digitisation: cempack::grain::Digitisation::Paper,
//!     classes: vec![GrainClass { size: 3, count: 10 }] };
//! let params = PackParams::default();
//! let mut bed = Bed::from_rsa(&params, &spec).unwrap();
//! bed.step();
//! let mut file = Vec::new();
//! checkpoint::write(&mut file, &bed.checkpoint(0.5)).unwrap();
//! let back = checkpoint::read(&file[..]).unwrap();
//! assert_eq!(back.iteration, 1);
//! assert_eq!(Bed::restore(&params, &spec, &back).unwrap().iteration(), 1);
//! ```

use super::{BedSpec, PackParams};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};

/// The `format` field of every checkpoint.
pub const FORMAT: &str = "cempack-checkpoint";
/// The `version` field this build reads and writes.
pub const VERSION: u32 = 1;

/// A packing run between two iterations (module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// The engine id of the build that wrote it.
    pub engine: String,
    /// [`fingerprint`] of the run's parameters and bed.
    pub fingerprint: String,
    /// Master seed (also inside the fingerprint).
    pub seed: u64,
    /// Iterations done.
    pub iteration: u64,
    /// Unit moves done.
    pub moves: u64,
    /// Wall seconds spent so far.
    pub seconds: f64,
    /// Per particle: size class and reference voxel.
    pub grains: Vec<[i64; 4]>,
    /// Per iteration: the bits of bulk phi and mean height, the moved count, the bits
    /// of deep phi.
    pub history: Vec<[u64; 4]>,
}

/// The identity of a run: 32 hex digits of SHA-256 of the parameters and the bed as
/// JSON (the thread count is not part of it: it never changes a result).
///
/// ```
/// use cempack::engine::{checkpoint::fingerprint, BedSpec, PackParams};
/// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
///     digitisation: cempack::grain::Digitisation::Paper, classes: vec![] };
/// let mut p = PackParams::default();
/// let a = fingerprint(&p, &spec);
/// p.threads = 2;
/// assert_eq!(fingerprint(&p, &spec), a);
/// p.cof = 0.7;
/// assert_ne!(fingerprint(&p, &spec), a);
/// ```
pub fn fingerprint(params: &PackParams, spec: &BedSpec) -> String {
    use sha2::Digest;
    let text = serde_json::to_string(&(params, spec)).unwrap_or_default();
    let hash = sha2::Sha256::digest(text.as_bytes());
    hash[..16].iter().map(|b| format!("{b:02x}")).collect()
}

/// [`fingerprint`] of a bed that also holds body classes: the same as `fingerprint`
/// without them, else a digest of the parameters, the bed and every body class (its
/// runs, nominal diameter and count).
///
/// ```
/// use std::sync::Arc;
/// use cempack::engine::{checkpoint, BedSpec, BodyClass, PackParams};
/// use cempack::shape::{Ellipsoid, Rotation};
/// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
///     digitisation: cempack::grain::Digitisation::Paper, classes: vec![] };
/// let p = PackParams::default();
/// assert_eq!(checkpoint::fingerprint_with_bodies(&p, &spec, &[]), checkpoint::fingerprint(&p, &spec));
/// let body = Arc::new(Ellipsoid { axes: [3.0, 2.0, 1.0] }.body(1.0, &Rotation::identity()));
/// let one = [BodyClass { body, diameter: 4, count: 8 }];
/// assert_ne!(checkpoint::fingerprint_with_bodies(&p, &spec, &one), checkpoint::fingerprint(&p, &spec));
/// ```
pub fn fingerprint_with_bodies(
    params: &PackParams,
    spec: &BedSpec,
    bodies: &[crate::engine::BodyClass],
) -> String {
    use sha2::Digest;
    if bodies.is_empty() {
        return fingerprint(params, spec);
    }
    let mut h = sha2::Sha256::new();
    h.update(
        serde_json::to_string(&(params, spec))
            .unwrap_or_default()
            .as_bytes(),
    );
    for c in bodies {
        h.update(format!("body {} {} {}:", c.diameter, c.count, c.body.runs.len()).as_bytes());
        for r in &c.body.runs {
            for v in r {
                h.update(v.to_le_bytes());
            }
        }
    }
    let hash = h.finalize();
    hash[..16].iter().map(|b| format!("{b:02x}")).collect()
}

/// Write `ck` as JSON.
///
/// ```
/// use cempack::engine::checkpoint::{write, Checkpoint, FORMAT, VERSION};
/// let ck = Checkpoint { format: FORMAT.into(), version: VERSION, engine: "e".into(),
///     fingerprint: "f".into(), seed: 1, iteration: 0, moves: 0, seconds: 0.0,
///     grains: vec![[0, 1, 2, 3]], history: vec![] };
/// let mut out = Vec::new();
/// write(&mut out, &ck).unwrap();
/// assert!(String::from_utf8(out).unwrap().contains("\"grains\":[[0,1,2,3]]"));
/// ```
pub fn write<W: Write>(w: W, ck: &Checkpoint) -> Result<()> {
    serde_json::to_writer(w, ck).map_err(|e| match e.io_error_kind() {
        Some(kind) => Error::io("<output>", std::io::Error::new(kind, e.to_string())),
        None => Error::invalid("checkpoint", e.to_string()),
    })
}

/// Read a checkpoint; an error names the line and what is wrong (the caller names the
/// file with [`Error::in_file`]). A file of another format or version is refused.
///
/// ```
/// let bad = br#"{"format":"something else"}"#;
/// let e = cempack::engine::checkpoint::read(&bad[..]).unwrap_err().to_string();
/// assert!(e.contains("format"), "{e}");
/// ```
pub fn read<R: Read>(r: R) -> Result<Checkpoint> {
    let v: serde_json::Value = serde_json::from_reader(r)
        .map_err(|e| Error::parse(e.line(), "checkpoint", e.to_string()))?;
    let format = v.get("format").and_then(|f| f.as_str()).unwrap_or("");
    if format != FORMAT {
        return Err(Error::parse(
            0,
            "format",
            format!("{format:?} is not {FORMAT:?}: not a cempack checkpoint"),
        ));
    }
    let version = v.get("version").and_then(|f| f.as_u64());
    if version != Some(VERSION as u64) {
        let got = version.map_or("missing".to_string(), |n| n.to_string());
        return Err(Error::parse(
            0,
            "version",
            format!("{got}: this build reads version {VERSION}"),
        ));
    }
    serde_json::from_value(v).map_err(|e| Error::parse(0, "checkpoint", e.to_string()))
}

/// A run through [`run`]: the result, where it went on from, and its wall time.
#[derive(Debug)]
pub struct Checkpointed {
    /// The packed bed.
    pub result: super::PackResult,
    /// The iteration of the checkpoint it went on from (`None`: it started afresh).
    pub resumed_from: Option<u64>,
    /// Wall seconds over every piece of the run.
    pub seconds: f64,
}

/// [`super::run`] with a checkpoint file: when `resume` is set and `file` exists, the
/// run goes on from it (a checkpoint of another run, engine or format is an error
/// that names the file); the state is written to `file` after the first iteration
/// that ends `every` or more after the run started or after the last checkpoint
/// (atomically and synced: an interruption leaves the last complete checkpoint). The
/// file is left in place: the caller removes it ([`remove`]) once the outputs of the
/// run are written, so that no interruption loses the run. The bed is the one
/// [`super::run`] gives, byte for byte. (`rsa` mode has no iterations, hence no
/// checkpoint.)
///
/// ```
/// use cempack::engine::{checkpoint, BedSpec, GrainClass, PackParams};
/// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
///     digitisation: cempack::grain::Digitisation::Paper,
///     classes: vec![GrainClass { size: 3, count: 10 }] };
/// let mut params = PackParams::default();
/// params.stop.max_iterations = 30;
/// let dir = std::env::temp_dir().join(format!("cempack-doc-ck-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let file = dir.join("bed.ckpt.json");
/// let every = std::time::Duration::ZERO;
/// let r = checkpoint::run(&params, &spec, &cempack::progress::Silent, &file, every, true).unwrap();
/// assert_eq!((r.result.iterations, r.resumed_from), (30, None));
/// assert!(file.exists());
/// // ... write the outputs of the run, then:
/// checkpoint::remove(&file).unwrap();
/// assert!(!file.exists());
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn run(
    params: &PackParams,
    spec: &BedSpec,
    progress: &dyn crate::progress::Progress,
    file: &std::path::Path,
    every: std::time::Duration,
    resume: bool,
) -> Result<Checkpointed> {
    use super::Bed;
    let t0 = std::time::Instant::now();
    let (mut bed, before, resumed_from) = if resume && file.exists() {
        let f = std::fs::File::open(file).map_err(|e| Error::io(file, e))?;
        let ck = read(std::io::BufReader::new(f)).map_err(|e| e.in_file(file))?;
        let bed = Bed::restore(params, spec, &ck).map_err(|e| match e {
            Error::Invalid { field, message } if field == "checkpoint" => Error::parse(
                0,
                "checkpoint",
                format!("{message}; delete the file to start the run afresh"),
            )
            .in_file(file),
            other => other,
        })?;
        (bed, ck.seconds, Some(ck.iteration))
    } else {
        (Bed::from_rsa(params, spec)?, 0.0, None)
    };
    let mut last = std::time::Instant::now();
    bed.run_with(progress, |b| {
        if last.elapsed() < every {
            return Ok(());
        }
        let ck = b.checkpoint(before + t0.elapsed().as_secs_f64());
        crate::io::atomic::write_file_synced(file, |w| write(&mut *w, &ck))?;
        last = std::time::Instant::now();
        Ok::<(), Error>(())
    })?;
    let result = bed.finish();
    Ok(Checkpointed {
        result,
        resumed_from,
        seconds: before + t0.elapsed().as_secs_f64(),
    })
}

/// Remove the checkpoint `file` of a run whose outputs are written (nothing to do when
/// there is none).
///
/// ```
/// let f = std::env::temp_dir().join(format!("cempack-doc-rm-{}.json", std::process::id()));
/// std::fs::write(&f, "{}").unwrap();
/// cempack::engine::checkpoint::remove(&f).unwrap();
/// cempack::engine::checkpoint::remove(&f).unwrap();
/// assert!(!f.exists());
/// ```
pub fn remove(file: &std::path::Path) -> Result<()> {
    match std::fs::remove_file(file) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::io(file, e)),
        _ => Ok(()),
    }
}

/// The interval of `--checkpoint-every SECONDS`: an error for a negative, infinite or
/// too large number.
///
/// ```
/// use cempack::engine::checkpoint::interval;
/// assert_eq!(interval(300.0).unwrap().as_secs(), 300);
/// assert!(interval(-1.0).is_err() && interval(1e30).is_err() && interval(f64::NAN).is_err());
/// ```
pub fn interval(seconds: f64) -> Result<std::time::Duration> {
    std::time::Duration::try_from_secs_f64(seconds).map_err(|_| {
        Error::invalid(
            "checkpoint-every",
            format!("{seconds} is not a number of seconds from 0 to 1e18"),
        )
    })
}
