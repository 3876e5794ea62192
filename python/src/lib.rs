//! `cempack._cempack`: the Rust half of the Python package. The Python layer
//! (`cempack/__init__.py`) wraps these functions; the options, their checks, the runs and
//! the file readers and writers are the library's own (`cempack::pipeline`,
//! `cempack::io`), so errors and files are those of the command line.
//!
//! Long work runs on a local rayon pool of the job's `threads`, on a worker thread with
//! the GIL released; the calling thread waits, checks Python's signals every 50 ms and,
//! on Ctrl-C, asks the worker to stop: the worker's next progress report unwinds
//! (`resume_unwind`, no panic message), dropping the run's state as an error return
//! would (an output folder's lock and stage folder included).

use cempack::io::vcctl::{self, VoxelOrder, WriteOptions};
use cempack::pipeline::{self, config, Context, GenerateOptions, PackOptions};
use cempack::progress::Progress;
use cempack::{Lattice, Particle, ParticleImage, PhaseImage};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray3};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

create_exception!(
    cempack,
    Error,
    PyValueError,
    "A cempack error: bad input or a run that failed. `file`, `line` and `key` name \
     where (None when the error has no such place); `message` is what is wrong."
);

/// The name given to options passed as keyword arguments or a dict (no file).
const ARGUMENTS: &str = "<arguments>";

/// A library error as `cempack.Error`, with `file`, `line`, `key` and `message`.
fn py_err(e: cempack::Error) -> PyErr {
    use cempack::Error as E;
    let (file, line, key, message, text) = match &e {
        E::Parse {
            path,
            line,
            field,
            message,
        } => {
            let p = path.display().to_string();
            if p == ARGUMENTS || p == "<input>" {
                (
                    None,
                    None,
                    Some(field.clone()),
                    message.clone(),
                    format!("{field}: {message}"),
                )
            } else {
                (
                    Some(p),
                    Some(*line).filter(|&l| l > 0),
                    Some(field.clone()),
                    message.clone(),
                    e.to_string(),
                )
            }
        }
        E::Io { path, source } => (
            Some(path.display().to_string()),
            None,
            None,
            source.to_string(),
            e.to_string(),
        ),
        E::Invalid { field, message } => {
            let key = field.trim_start_matches("--");
            let key = key.split([' ', '`']).next().unwrap_or(key).trim();
            (
                None,
                None,
                Some(key.to_string()).filter(|k| !k.is_empty()),
                message.clone(),
                e.to_string(),
            )
        }
        _ => (None, None, None, e.to_string(), e.to_string()),
    };
    let err = Error::new_err(text);
    Python::attach(|py| {
        let v = err.value(py);
        let _ = v.setattr("file", file);
        let _ = v.setattr("line", line);
        let _ = v.setattr("key", key);
        let _ = v.setattr("message", message);
    });
    err
}

/// An error of the bindings themselves (a bad argument type), as `cempack.Error`.
fn arg_err(key: &str, message: impl Into<String>) -> PyErr {
    py_err(cempack::Error::Parse {
        path: ARGUMENTS.into(),
        line: 0,
        field: key.to_string(),
        message: message.into(),
    })
}

/// A Python value as a TOML value (None: the key is left out).
fn toml_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<Option<toml::Value>> {
    if v.is_none() {
        return Ok(None);
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(Some(toml::Value::Boolean(v.extract()?)));
    }
    if v.is_instance_of::<PyInt>() {
        let n: i64 = v
            .extract()
            .map_err(|_| arg_err(key, "integer out of range"))?;
        return Ok(Some(toml::Value::Integer(n)));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(Some(toml::Value::Float(v.extract()?)));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Some(toml::Value::String(v.extract()?)));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for item in v.try_iter()? {
            if let Some(x) = toml_value(key, &item?)? {
                out.push(x);
            }
        }
        return Ok(Some(toml::Value::Array(out)));
    }
    // Paths (os.PathLike) and NumPy scalars.
    let os = v.py().import("os")?;
    if let Ok(p) = os.call_method1("fspath", (v,)) {
        return Ok(Some(toml::Value::String(p.extract()?)));
    }
    if let Ok(x) = v.call_method0("item") {
        return toml_value(key, &x);
    }
    Err(arg_err(
        key,
        format!(
            "expected a number, string, bool, path or list, got {}",
            v.get_type().name()?
        ),
    ))
}

/// Options of type `T` from a dict of keys (`solid_fraction` or `solid-fraction`), read
/// as the TOML config reads them (same types, unknown keys, ranges); the keys given.
fn options_of<T: DeserializeOwned>(
    options: &Bound<'_, PyDict>,
    validate: impl Fn(&T) -> cempack::Result<()>,
) -> PyResult<(T, Vec<String>)> {
    let mut table = toml::Table::new();
    let mut keys = Vec::new();
    for (k, v) in options.iter() {
        let key: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err("option names must be strings"))?;
        let key = key.replace('_', "-");
        if let Some(value) = toml_value(&key, &v)? {
            keys.push(key.clone());
            table.insert(key, value);
        }
    }
    let text = toml::to_string(&table).map_err(|e| arg_err("options", e.to_string()))?;
    let path = Path::new(ARGUMENTS);
    let o: T = config::from_toml(&text, path).map_err(py_err)?;
    validate(&o).map_err(|e| py_err(config::locate(e, &text, path)))?;
    Ok((o, keys))
}

/// Whether an options file sets `key` (TOML or JSON by extension).
fn file_sets(path: &Path, text: &str, key: &str) -> bool {
    if path.extension().is_some_and(|x| x == "json") {
        serde_json::from_str::<serde_json::Value>(text)
            .ok()
            .and_then(|v| v.as_object().map(|m| m.contains_key(key)))
            .unwrap_or(false)
    } else {
        toml::from_str::<toml::Table>(text)
            .map(|t| t.contains_key(key))
            .unwrap_or(false)
    }
}

/// Options from an optional config file (read and checked as `--config` is) overridden
/// by the given keys, the file's folder, and whether `out` was set by either.
fn merged<T: Serialize + DeserializeOwned>(
    config_file: Option<PathBuf>,
    options: &Bound<'_, PyDict>,
    validate: impl Fn(&T) -> cempack::Result<()> + Copy,
    over: impl Fn(&T, &T, &dyn Fn(&str) -> bool) -> cempack::Result<T>,
) -> PyResult<(T, Option<PathBuf>, bool)> {
    let (given, keys) = options_of::<T>(options, validate)?;
    let Some(path) = config_file else {
        let out = keys.iter().any(|k| k == "out");
        return Ok((given, None, out));
    };
    let (file, text): (T, String) = config::read_file(&path).map_err(py_err)?;
    validate(&file).map_err(|e| py_err(config::locate(e, &text, &path)))?;
    let m = over(&file, &given, &|k: &str| keys.iter().any(|g| g == k)).map_err(py_err)?;
    validate(&m).map_err(py_err)?;
    let out = keys.iter().any(|k| k == "out") || file_sets(&path, &text, "out");
    Ok((m, path.parent().map(Path::to_path_buf), out))
}

/// The worker's marker payload when it stops for Ctrl-C or a failing callback.
struct Cancelled;

/// Progress to a Python callable `(stage, done, total, message)`, at most every 0.1 s
/// (and at each stage's end); notes come as stage `"note"`. Every report also checks
/// whether the run is to stop.
struct Reporter {
    callback: Option<Py<PyAny>>,
    cancel: AtomicBool,
    last: Mutex<Option<Instant>>,
    failure: Mutex<Option<PyErr>>,
}

impl Reporter {
    fn new(callback: Option<Py<PyAny>>) -> Self {
        Reporter {
            callback,
            cancel: AtomicBool::new(false),
            last: Mutex::new(None),
            failure: Mutex::new(None),
        }
    }

    fn stop_if_asked(&self) {
        if self.cancel.load(Ordering::Relaxed) {
            resume_unwind(Box::new(Cancelled));
        }
    }

    fn call(&self, stage: &str, done: u64, total: u64, message: &str) {
        let Some(cb) = &self.callback else { return };
        let r = Python::attach(|py| cb.call1(py, (stage, done, total, message)).map(|_| ()));
        if let Err(e) = r {
            if let Ok(mut f) = self.failure.lock() {
                f.get_or_insert(e);
            }
            self.cancel.store(true, Ordering::Relaxed);
            resume_unwind(Box::new(Cancelled));
        }
    }
}

impl Progress for Reporter {
    fn update(&self, stage: &str, done: u64, total: u64, message: &str) {
        self.stop_if_asked();
        if self.callback.is_none() {
            return;
        }
        let due = {
            let Ok(mut last) = self.last.lock() else {
                return;
            };
            let now = Instant::now();
            let due = done >= total
                || last.is_none_or(|t| now.duration_since(t) >= Duration::from_millis(100));
            if due {
                *last = Some(now);
            }
            due
        };
        if due {
            self.call(stage, done, total, message);
        }
    }

    fn note(&self, message: &str) {
        self.stop_if_asked();
        self.call("note", 0, 0, message);
    }
}

/// Run `work` on a local pool of `threads` threads with the GIL released; Ctrl-C (and an
/// exception in the progress callback) stops it at its next progress report.
fn run_released<T: Send>(
    py: Python<'_>,
    threads: usize,
    reporter: &Reporter,
    work: impl FnOnce(&Reporter) -> cempack::Result<T> + Send,
) -> PyResult<T> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .stack_size(8 << 20)
        .thread_name(|i| format!("cempack-{i}"))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start {threads} threads: {e}")))?;
    let finished = (Mutex::new(false), Condvar::new());
    let mut interrupt: Option<PyErr> = None;
    let joined = std::thread::scope(|s| {
        let worker = std::thread::Builder::new()
            .name("cempack-job".into())
            .stack_size(8 << 20)
            .spawn_scoped(s, || {
                let r = catch_unwind(AssertUnwindSafe(|| pool.install(|| work(reporter))));
                let (lock, cv) = &finished;
                if let Ok(mut f) = lock.lock() {
                    *f = true;
                }
                cv.notify_all();
                r
            });
        let worker = match worker {
            Ok(w) => w,
            Err(e) => {
                return Err(PyRuntimeError::new_err(format!(
                    "cannot start a thread: {e}"
                )))
            }
        };
        loop {
            let done = py.detach(|| {
                let (lock, cv) = &finished;
                let Ok(f) = lock.lock() else { return true };
                match cv.wait_timeout_while(f, Duration::from_millis(50), |f| !*f) {
                    Ok((f, _)) => *f,
                    Err(_) => true,
                }
            });
            if done {
                break;
            }
            if interrupt.is_none() {
                if let Err(e) = py.check_signals() {
                    reporter.cancel.store(true, Ordering::Relaxed);
                    interrupt = Some(e);
                }
            }
        }
        Ok(worker.join())
    })?;
    let failure = reporter.failure.lock().ok().and_then(|mut f| f.take());
    match joined {
        Ok(Ok(Ok(v))) => match interrupt {
            // Ctrl-C during the last moments: the work is done, the interrupt still counts.
            Some(e) => Err(e),
            None => Ok(v),
        },
        Ok(Ok(Err(e))) => Err(interrupt.or(failure).unwrap_or_else(|| py_err(e))),
        Ok(Err(payload)) | Err(payload) => {
            if payload.is::<Cancelled>() {
                Err(interrupt
                    .or(failure)
                    .unwrap_or_else(|| pyo3::exceptions::PyKeyboardInterrupt::new_err(())))
            } else {
                let what = payload
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown".into());
                Err(PyRuntimeError::new_err(format!(
                    "cempack panicked (a bug; please report it): {what}"
                )))
            }
        }
    }
}

/// An image as an array of shape (nx, ny, nz), index [x, y, z], C order: the library's
/// own z-fastest layout, moved without a copy.
fn image_array<T: numpy::Element>(
    py: Python<'_>,
    dims: [usize; 3],
    voxels: Vec<T>,
) -> PyResult<Bound<'_, PyArray3<T>>> {
    let a = Array3::from_shape_vec((dims[0], dims[1], dims[2]), voxels)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// The particle list as columns: id, phase, x, y, z, diameter, voxels.
fn particle_columns<'py>(py: Python<'py>, ps: &[Particle]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(
        "id",
        PyArray1::from_vec(py, ps.iter().map(|p| p.id).collect()),
    )?;
    d.set_item(
        "phase",
        PyArray1::from_vec(py, ps.iter().map(|p| p.phase).collect()),
    )?;
    for (k, name) in ["x", "y", "z"].iter().enumerate() {
        d.set_item(
            *name,
            PyArray1::from_vec(py, ps.iter().map(|p| p.centre[k]).collect()),
        )?;
    }
    d.set_item(
        "diameter",
        PyArray1::from_vec(py, ps.iter().map(|p| p.diameter).collect()),
    )?;
    d.set_item(
        "voxels",
        PyArray1::from_vec(py, ps.iter().map(|p| p.voxels).collect()),
    )?;
    Ok(d)
}

fn json<T: Serialize>(v: &T) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// `generate`: (summary JSON, phases, particle ids, particle columns, outputs, options JSON).
#[pyfunction]
#[pyo3(signature = (config_file, options, progress=None))]
fn generate<'py>(
    py: Python<'py>,
    config_file: Option<PathBuf>,
    options: &Bound<'py, PyDict>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let (o, base, write) = merged::<GenerateOptions>(
        config_file,
        options,
        GenerateOptions::validate,
        |f, g, given| f.overridden_by(g, given),
    )?;
    if !write && (o.export.is_some() || o.render) {
        let key = if o.render { "render" } else { "export" };
        return Err(arg_err(key, "writes files beside the image: give out="));
    }
    let reporter = Reporter::new(progress);
    let (outcome, g) = run_released(py, o.threads, &reporter, |r| {
        let ctx = Context {
            base: base.clone(),
            ..Context::new(r)
        };
        pipeline::generate_keeping(&o, &ctx, write)
    })?;
    let placement = g.placement;
    let dims = placement.phases.lattice.dims;
    let particles = particle_columns(py, &placement.particles)?;
    let phases = image_array(py, dims, placement.phases.voxels)?;
    let ids = image_array(py, dims, placement.particles_image.ids)?;
    let summary = json(&outcome.summary)?;
    (summary, phases, ids, particles, outcome.outputs, json(&o)?).into_pyobject(py)
}

/// `pack`: (record JSON, phases or None, particle ids or None, particle columns, outputs).
#[pyfunction]
#[pyo3(signature = (config_file, options, progress=None))]
fn pack<'py>(
    py: Python<'py>,
    config_file: Option<PathBuf>,
    options: &Bound<'py, PyDict>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let (o, _base, write) = merged::<PackOptions>(
        config_file,
        options,
        PackOptions::validate,
        |f, g, given| config::merge(f, g, given),
    )?;
    if o.checkpoint.is_some() && !write {
        return Err(arg_err(
            "checkpoint",
            "a checkpoint needs an output folder: give out=",
        ));
    }
    let reporter = Reporter::new(progress);
    type Images = Option<(PhaseImage, ParticleImage)>;
    let (record, images, particles, outputs): (
        pipeline::BedRecord,
        Images,
        Vec<Particle>,
        Vec<String>,
    ) = run_released(py, o.threads, &reporter, |r| {
        if write {
            // The library's own run and writers (files as `cempack pack` writes
            // them), then the arrays read back from them.
            let record = pipeline::pack(&o, r)?;
            let dir = &o.out;
            let mut outputs = vec![];
            let images = if o.no_image {
                None
            } else {
                let (_, img) = vcctl::read_img_file(&dir.join("bed.img"), None)?;
                let (_, pimg) = vcctl::read_pimg_file(&dir.join("bed.pimg"), None)?;
                outputs.push(dir.join("bed.img").display().to_string());
                outputs.push(dir.join("bed.pimg").display().to_string());
                Some((img, pimg))
            };
            let csv = dir.join("bed.particles.csv");
            let f = std::fs::File::open(&csv).map_err(|e| cempack::Error::io(&csv, e))?;
            let particles = cempack::io::particles::read(std::io::BufReader::new(f))
                .map_err(|e| e.in_file(&csv))?;
            outputs.push(csv.display().to_string());
            outputs.push(dir.join("bed.json").display().to_string());
            Ok((record, images, particles, outputs))
        } else {
            let started = Instant::now();
            let bed = o.bed()?;
            let params = o.params();
            let result = cempack::engine::run(&params, &bed.spec, r)?;
            let images = (!o.no_image).then(|| result.bed_images());
            let record = pipeline::BedRecord {
                cempack_version: cempack::VERSION.into(),
                command: "pack".into(),
                seed: o.seed,
                mode: params.mode.name().into(),
                box_: bed.spec.dims,
                resolution_um: o.resolution_um,
                particles: result.particles.len(),
                grains: pipeline::BedGrains {
                    source: bed.source.clone(),
                    digitisation: bed.spec.digitisation.name().into(),
                    classes: result.classes.clone(),
                    excluded_voxels: bed.excluded_voxels,
                    min_diameter: o.min_diameter.max(2),
                },
                iterations: result.iterations,
                stop_reason: result.stop_reason,
                moves: result.moves,
                moving_fraction: result.moving_fraction,
                measures: result.measures.clone(),
                pair_entries: result.pair_entries,
                image_dims: images.as_ref().map(|i| i.0.lattice.dims),
                params: params.clone(),
                threads: o.threads,
                resumed_from_iteration: None,
                wall_seconds: started.elapsed().as_secs_f64(),
            };
            Ok((record, images, result.particles, vec![]))
        }
    })?;
    let columns = particle_columns(py, &particles)?;
    let (phases, ids) = match images {
        Some((img, pimg)) => {
            let dims = img.lattice.dims;
            (
                Some(image_array(py, dims, img.voxels)?),
                Some(image_array(py, dims, pimg.ids)?),
            )
        }
        None => (None, None),
    };
    (json(&record)?, phases, ids, columns, outputs).into_pyobject(py)
}

fn order_of(order: Option<&str>) -> PyResult<Option<VoxelOrder>> {
    order
        .map(|s| {
            serde_json::from_value(serde_json::Value::String(s.to_string())).map_err(|_| {
                arg_err(
                    "order",
                    format!("`{s}` is not a voxel order (z-fastest, x-fastest)"),
                )
            })
        })
        .transpose()
}

fn write_options(order: &str, ids: &str) -> PyResult<WriteOptions> {
    let ids = serde_json::from_value(serde_json::Value::String(ids.to_string())).map_err(|_| {
        arg_err(
            "ids",
            format!("`{ids}` is not a numbering (vcctl, cemhyd3d)"),
        )
    })?;
    Ok(WriteOptions {
        order: order_of(Some(order))?.unwrap_or_default(),
        ids,
    })
}

fn header_dict<'py>(py: Python<'py>, h: &vcctl::ImgHeader) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(
        "kind",
        serde_json::to_value(h.kind)
            .ok()
            .and_then(|v| v.as_str().map(String::from)),
    )?;
    d.set_item("version", &h.version)?;
    d.set_item("dims", h.dims.to_vec())?;
    d.set_item("resolution_um", h.resolution_um)?;
    Ok(d)
}

/// `read_img`: (phases, header dict).
#[pyfunction]
#[pyo3(signature = (path, order=None))]
fn read_img<'py>(
    py: Python<'py>,
    path: PathBuf,
    order: Option<&str>,
) -> PyResult<Bound<'py, PyTuple>> {
    let order = order_of(order)?;
    let (h, img) = py
        .detach(|| vcctl::read_img_file(&path, order))
        .map_err(py_err)?;
    let header = header_dict(py, &h)?;
    (image_array(py, img.lattice.dims, img.voxels)?, header).into_pyobject(py)
}

/// `read_pimg`: (particle ids, header dict).
#[pyfunction]
#[pyo3(signature = (path, order=None))]
fn read_pimg<'py>(
    py: Python<'py>,
    path: PathBuf,
    order: Option<&str>,
) -> PyResult<Bound<'py, PyTuple>> {
    let order = order_of(order)?;
    let (h, p) = py
        .detach(|| vcctl::read_pimg_file(&path, order))
        .map_err(py_err)?;
    let header = header_dict(py, &h)?;
    (image_array(py, p.lattice.dims, p.ids)?, header).into_pyobject(py)
}

/// A 3-D array's voxels in the library's order (C order of (x, y, z)) and its dims.
fn voxels_of<T: numpy::Element + Copy>(a: &PyReadonlyArray3<'_, T>) -> ([usize; 3], Vec<T>) {
    let v = a.as_array();
    let s = v.shape();
    let dims = [s[0], s[1], s[2]];
    let data = match v.as_slice() {
        Some(x) => x.to_vec(),
        None => v.iter().copied().collect(),
    };
    (dims, data)
}

fn lattice_of(dims: [usize; 3], resolution_um: f64) -> PyResult<Lattice> {
    cempack::lattice::checked_voxels(dims, "array").map_err(py_err)?;
    cempack::lattice::check_resolution(resolution_um, "resolution_um").map_err(py_err)?;
    Ok(Lattice::periodic(dims, resolution_um))
}

/// `write_img`: the library's writer, through an atomic write; refuses to replace a
/// file unless `force`.
#[pyfunction]
#[pyo3(signature = (path, phases, resolution_um=1.0, order="z-fastest", ids="vcctl", force=false))]
fn write_img(
    py: Python<'_>,
    path: PathBuf,
    phases: PyReadonlyArray3<'_, u8>,
    resolution_um: f64,
    order: &str,
    ids: &str,
    force: bool,
) -> PyResult<()> {
    let w = write_options(order, ids)?;
    let (dims, voxels) = voxels_of(&phases);
    let img = PhaseImage {
        lattice: lattice_of(dims, resolution_um)?,
        voxels,
    };
    py.detach(|| {
        cempack::export::check_writable(&path, force)?;
        cempack::io::atomic::write_file(&path, |f| vcctl::write_img(f, &img, w))
    })
    .map_err(py_err)
}

/// `write_pimg`: as `write_img`, for particle ids.
#[pyfunction]
#[pyo3(signature = (path, ids, resolution_um=1.0, order="z-fastest", numbering="vcctl", force=false))]
fn write_pimg(
    py: Python<'_>,
    path: PathBuf,
    ids: PyReadonlyArray3<'_, u32>,
    resolution_um: f64,
    order: &str,
    numbering: &str,
    force: bool,
) -> PyResult<()> {
    let w = write_options(order, numbering)?;
    let (dims, voxels) = voxels_of(&ids);
    let p = ParticleImage {
        lattice: lattice_of(dims, resolution_um)?,
        ids: voxels,
    };
    py.detach(|| {
        cempack::export::check_writable(&path, force)?;
        cempack::io::atomic::write_file(&path, |f| vcctl::write_pimg(f, &p, w))
    })
    .map_err(py_err)
}

fn psd_array<'py>(py: Python<'py>, psd: &cempack::Psd) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = psd.points.iter().flat_map(|&(d, f)| [d, f]).collect();
    let a = Array2::from_shape_vec((psd.points.len(), 2), flat)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// `read_psd`: a PSD table file (VCCTL two-column or a lab CSV/TSV) as an (n, 2) array.
#[pyfunction]
fn read_psd(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let psd = cempack::io::psd_table::read_file(&path).map_err(py_err)?;
    psd_array(py, &psd)
}

/// `builtin_psd`: a built-in PSD table (cement140, cement141, cement152).
#[pyfunction]
fn builtin_psd<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let psd = cempack::io::psd_table::builtin(name).ok_or_else(|| {
        py_err(cempack::Error::invalid(
            format!("--psd `{name}`"),
            "is not a built-in PSD (cement140, cement141, cement152)",
        ))
    })?;
    psd_array(py, &psd)
}

/// `read_particles`: a `.particles.csv` particle list as columns.
#[pyfunction]
fn read_particles(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let ps = py
        .detach(|| {
            let f = std::fs::File::open(&path).map_err(|e| cempack::Error::io(&path, e))?;
            cempack::io::particles::read(std::io::BufReader::new(f)).map_err(|e| e.in_file(&path))
        })
        .map_err(py_err)?;
    particle_columns(py, &ps)
}

/// The phase table: (id, key, VCCTL name, density, CEMHYD3D id).
#[pyfunction]
fn phase_table() -> Vec<(u8, &'static str, &'static str, f64, Option<u8>)> {
    cempack::phase::TABLE
        .iter()
        .map(|p| (p.id, p.key, p.vcctl_name, p.density, p.cemhyd3d))
        .collect()
}

fn phase_image(phases: &PyReadonlyArray3<'_, u8>, resolution_um: f64) -> PyResult<PhaseImage> {
    let (dims, voxels) = voxels_of(phases);
    Ok(PhaseImage {
        lattice: lattice_of(dims, resolution_um)?,
        voxels,
    })
}

/// Voxel counts of each phase id (256 entries) and the w/c they make.
#[pyfunction]
fn phase_counts(phases: PyReadonlyArray3<'_, u8>) -> PyResult<(Vec<u64>, f64)> {
    let img = phase_image(&phases, 1.0)?;
    let c = img.counts();
    Ok((c.to_vec(), cempack::mix::wc_from_counts(&c)))
}

/// Porosity of each slice normal to `axis` (0 x, 1 y, 2 z).
#[pyfunction]
fn porosity_profile<'py>(
    py: Python<'py>,
    phases: PyReadonlyArray3<'py, u8>,
    axis: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    if axis > 2 {
        return Err(arg_err(
            "axis",
            format!("{axis}: must be 0 (x), 1 (y) or 2 (z)"),
        ));
    }
    let img = phase_image(&phases, 1.0)?;
    let p = py.detach(|| cempack::analysis::profile::porosity_profile(&img, axis));
    Ok(PyArray1::from_vec(py, p))
}

/// A curve: (abscissae, values).
type Curve<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// Two-point correlation S(r) of a phase set (FFT, periodic): (r in um, S).
#[pyfunction]
#[pyo3(signature = (phases, ids, r_max, resolution_um=1.0, threads=1))]
fn two_point<'py>(
    py: Python<'py>,
    phases: PyReadonlyArray3<'py, u8>,
    ids: Vec<u8>,
    r_max: usize,
    resolution_um: f64,
    threads: usize,
) -> PyResult<Curve<'py>> {
    let img = phase_image(&phases, resolution_um)?;
    let reporter = Reporter::new(None);
    let t = run_released(py, threads, &reporter, |_| {
        Ok(cempack::analysis::correlation::two_point(&img, &ids, r_max))
    })?;
    Ok((PyArray1::from_vec(py, t.r_um), PyArray1::from_vec(py, t.s)))
}

/// Surface-area fractions of the given phases (the share of solid-pore faces).
#[pyfunction]
fn surface_fractions(phases: PyReadonlyArray3<'_, u8>, ids: Vec<u8>) -> PyResult<Vec<(u8, f64)>> {
    let img = phase_image(&phases, 1.0)?;
    Ok(cempack::analysis::surface::surface_fractions(&img, &ids))
}

/// Coordination of the particles of a particle-id image, as JSON.
#[pyfunction]
#[pyo3(signature = (ids, min_voxels=1))]
fn coordination(
    py: Python<'_>,
    ids: PyReadonlyArray3<'_, u32>,
    min_voxels: u32,
) -> PyResult<String> {
    let (dims, voxels) = voxels_of(&ids);
    let p = ParticleImage {
        lattice: lattice_of(dims, 1.0)?,
        ids: voxels,
    };
    let c = py.detach(|| cempack::analysis::coordination::coordination(&p, min_voxels));
    json(&c)
}

/// The library's version.
#[pyfunction]
fn version() -> &'static str {
    cempack::VERSION
}

#[pymodule]
fn _cempack(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("Error", m.py().get_type::<Error>())?;
    m.add_function(wrap_pyfunction!(generate, m)?)?;
    m.add_function(wrap_pyfunction!(pack, m)?)?;
    m.add_function(wrap_pyfunction!(read_img, m)?)?;
    m.add_function(wrap_pyfunction!(read_pimg, m)?)?;
    m.add_function(wrap_pyfunction!(write_img, m)?)?;
    m.add_function(wrap_pyfunction!(write_pimg, m)?)?;
    m.add_function(wrap_pyfunction!(read_psd, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_psd, m)?)?;
    m.add_function(wrap_pyfunction!(read_particles, m)?)?;
    m.add_function(wrap_pyfunction!(phase_table, m)?)?;
    m.add_function(wrap_pyfunction!(phase_counts, m)?)?;
    m.add_function(wrap_pyfunction!(porosity_profile, m)?)?;
    m.add_function(wrap_pyfunction!(two_point, m)?)?;
    m.add_function(wrap_pyfunction!(surface_fractions, m)?)?;
    m.add_function(wrap_pyfunction!(coordination, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
