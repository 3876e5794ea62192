"""cempack: initial 3D microstructures of fresh cement paste, as NumPy arrays.

The Python face of the cempack library (the Rust crate in the same repository). It
mirrors the library pipeline (``cempack::pipeline``), not the command line:

- :func:`generate` runs one job (RSA or the packing engine) and returns a
  :class:`Microstructure`: the phase image, the particle-id image, the particle list
  and the summary, in memory; it writes the CLI's files only when ``out=`` is given.
- :func:`pack` runs the paper's discrete packing engine on a walled bed (``cempack
  pack``) and returns a :class:`Bed`. Periodic packed cells come from
  ``generate(method="pack")`` (``protocol="cell"``, the default).
- :func:`read_img`, :func:`write_img`, :func:`read_pimg`, :func:`write_pimg`,
  :func:`read_psd`, :func:`builtin_psd`, :func:`read_particles`: the library's readers and
  writers, taking and giving arrays.
- :mod:`cempack.analyze`: analyses over arrays (phase fractions, profiles, S(r),
  surface fractions, coordination).
- :class:`Phase`: the VCCTL 7.0 phase ids and names, an ``IntEnum``.

A job is given by keyword arguments and/or a dict or a config file with the keys of
the TOML config (``formats/config-toml.md``): ``wc=0.35`` or ``{"wc": 0.35}``;
underscores and dashes are the same (``solid_fraction`` = ``solid-fraction``). They are
read and checked by the library's own config reader, so a bad value raises
:class:`Error` (a ``ValueError``) with the message the CLI gives and ``file``, ``line``
and ``key`` set where they apply.

Images: an array of shape ``(nx, ny, nz)`` indexed ``[x, y, z]``, C order (z fastest,
the library's own layout, handed over without a copy); phases ``uint8`` (VCCTL 7.0 ids,
:class:`Phase`), particle ids ``uint32`` (0 = no particle).
"""

from __future__ import annotations

import enum
import json
import os
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, NamedTuple, Sequence, Union

import numpy as np

from . import _cempack
from ._cempack import Error

__all__ = [
    "AXES",
    "Bed",
    "Error",
    "ImageFile",
    "Microstructure",
    "Phase",
    "ProgressCallback",
    "builtin_psd",
    "generate",
    "pack",
    "read_img",
    "read_particles",
    "read_pimg",
    "read_psd",
    "write_img",
    "write_pimg",
]

__version__: str = _cempack.version()

#: Axis order of every image array: ``array[x, y, z]``.
AXES: tuple[str, str, str] = ("x", "y", "z")

#: ``progress(stage, done, total, message)``; notes (a calibration starting) come with
#: stage ``"note"``. Called at most every 0.1 s per run, from a worker thread holding
#: the GIL; an exception it raises stops the run and is raised by the call.
ProgressCallback = Callable[[str, int, int, str], Any]

PathLike = Union[str, "os.PathLike[str]"]
Config = Union[PathLike, Mapping[str, Any], None]
Progress = Union[ProgressCallback, bool, None]

#: dtype of a particle list: the columns of ``.particles.csv`` (formats/particles-csv.md).
PARTICLE_DTYPE = np.dtype(
    [
        ("id", np.uint32),
        ("phase", np.uint8),
        ("x", np.float64),
        ("y", np.float64),
        ("z", np.float64),
        ("diameter", np.uint32),
        ("voxels", np.uint32),
    ]
)


class Phase(enum.IntEnum):
    """VCCTL 7.0 phase ids (``formats/phases.md``); names as in VCCTL's ``vcctl.h``.

    ``Phase(7).key == "gypsum"``, ``Phase.from_key("silica-fume") is Phase.SFUME``.
    """

    POROSITY = 0
    C3S = 1
    C2S = 2
    C3A = 3
    C4AF = 4
    K2SO4 = 5
    NA2SO4 = 6
    GYPSUM = 7
    HEMIHYD = 8
    ANHYDRITE = 9
    SFUME = 10
    INERT = 11
    SLAG = 12
    INERTAGG = 13
    FLYASH = 18
    CACO3 = 33
    FREELIME = 37

    @property
    def key(self) -> str:
        """The name cempack uses in options and summaries (``gypsum``, ``fly-ash``)."""
        return _PHASE_INFO[int(self)][0]

    @property
    def density(self) -> float:
        """Density in g/cm^3."""
        return _PHASE_INFO[int(self)][2]

    @property
    def cemhyd3d(self) -> int | None:
        """The CEMHYD3D 3.0 id, if that program knows the phase."""
        return _PHASE_INFO[int(self)][3]

    @classmethod
    def from_key(cls, key: str) -> "Phase":
        """The phase of a cempack name (``cement``, ``gypsum``, ``silica-fume``)."""
        for id_, info in _PHASE_INFO.items():
            if info[0] == key:
                return cls(id_)
        raise Error(f"`{key}` is not a phase name")


# id -> (key, VCCTL name, density, CEMHYD3D id), from the library's table.
_PHASE_INFO: dict[int, tuple[str, str, float, int | None]] = {
    row[0]: (row[1], row[2], row[3], row[4]) for row in _cempack.phase_table()
}


@dataclass(frozen=True)
class Microstructure:
    """One generated microstructure.

    ``phases``: ``uint8`` array of shape ``(nx, ny, nz)``, ``phases[x, y, z]``, VCCTL 7.0
    ids (:class:`Phase`), C order (z fastest). ``particle_ids``: ``uint32``, same shape,
    0 for no particle. ``particles``: the particle list, a structured array of
    :data:`PARTICLE_DTYPE` (centres in voxel coordinates). ``summary``: the summary the
    CLI writes as ``<name>.json`` (``formats/summary-json.md``). ``outputs``: the files
    written (empty without ``out=``). ``options``: the job's options as the library
    read them.
    """

    phases: np.ndarray
    particle_ids: np.ndarray
    particles: np.ndarray
    summary: dict[str, Any]
    outputs: list[str]
    options: dict[str, Any]
    axes: tuple[str, str, str] = field(default=AXES)
    #: Numbering of the arrays (the files follow the ``ids`` option).
    ids: str = "vcctl"

    @property
    def dims(self) -> tuple[int, int, int]:
        """Voxels along x, y, z."""
        return tuple(self.phases.shape)

    @property
    def resolution_um(self) -> float:
        """Micrometres per voxel."""
        return float(self.summary["resolution_um"])

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"Microstructure({'x'.join(map(str, self.dims))} at {self.resolution_um} um, "
            f"solid fraction {s['solid_fraction']:.4f}, w/c {s['wc_ratio']:.3f}, "
            f"{s['particles']} particles, seed {s['seed']})"
        )


@dataclass(frozen=True)
class Bed:
    """One packed bed (``cempack pack``).

    ``phases``/``particle_ids``: as :class:`Microstructure`'s (``None`` with
    ``no_image=True``), of the bed's box up to its top. ``record``: what ``bed.json``
    holds (``formats/bed-json.md``). ``particles``: the grains, :data:`PARTICLE_DTYPE`.
    """

    phases: np.ndarray | None
    particle_ids: np.ndarray | None
    particles: np.ndarray
    record: dict[str, Any]
    outputs: list[str]
    axes: tuple[str, str, str] = field(default=AXES)

    def __repr__(self) -> str:
        r = self.record
        return f"Bed({r['particles']} grains, box {'x'.join(map(str, r['box']))}, {r['iterations']} iterations, stop {r['stop_reason']})"


class ImageFile(NamedTuple):
    """An image read from a file: the array (``[x, y, z]``), its resolution and header."""

    voxels: np.ndarray
    resolution_um: float
    header: dict[str, Any]


def _particles(columns: Mapping[str, np.ndarray]) -> np.ndarray:
    n = len(columns["id"])
    out = np.empty(n, dtype=PARTICLE_DTYPE)
    for name in PARTICLE_DTYPE.names or ():
        out[name] = columns[name]
    return out


class _Tqdm:
    """Progress as tqdm bars, one per stage."""

    def __init__(self, tqdm: Any) -> None:
        self._tqdm = tqdm
        self._bar: Any = None
        self._stage: str | None = None

    def __call__(self, stage: str, done: int, total: int, message: str) -> None:
        if stage == "note":
            self._tqdm.write(message, file=sys.stderr)
            return
        if stage != self._stage:
            self.close()
            self._bar = self._tqdm(total=total, desc=stage, leave=False, file=sys.stderr)
            self._stage = stage
        self._bar.total = total
        self._bar.n = done
        self._bar.set_postfix_str(message, refresh=False)
        self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        self._bar = None
        self._stage = None


class _Lines:
    """Progress as lines on stderr (no tqdm installed)."""

    def __call__(self, stage: str, done: int, total: int, message: str) -> None:
        if stage == "note":
            print(f"cempack: {message}", file=sys.stderr)
        else:
            pct = 100.0 * done / total if total else 0.0
            print(f"\rcempack {stage}: {pct:5.1f}% {message}".ljust(60), end="", file=sys.stderr)
            if done >= total:
                print(file=sys.stderr)

    def close(self) -> None:
        pass


def _reporter(progress: Progress) -> Any:
    if progress is None or progress is False:
        return None
    if progress is True:
        try:
            import tqdm  # type: ignore[import-untyped, import-not-found, unused-ignore]
        except ImportError:
            return _Lines()
        return _Tqdm(tqdm.tqdm)
    if callable(progress):
        return progress
    raise TypeError("progress must be None, True or a callable (stage, done, total, message)")


def _job(config: Config, options: Mapping[str, Any]) -> tuple[str | None, dict[str, Any]]:
    """The config file (if any) and the options dict (a config dict under the keywords)."""
    if config is None:
        return None, dict(options)
    if isinstance(config, Mapping):
        merged: dict[str, Any] = {}
        for k, v in config.items():
            merged[str(k).replace("_", "-")] = v
        for k, v in options.items():
            merged[k.replace("_", "-")] = v
        return None, merged
    return os.fspath(config), dict(options)


def _run(fn: Callable[..., Any], config_file: str | None, options: dict[str, Any], progress: Progress) -> Any:
    reporter = _reporter(progress)
    try:
        return fn(config_file, options, reporter)
    finally:
        if isinstance(reporter, (_Tqdm, _Lines)):
            reporter.close()


def generate(config: Config = None, *, progress: Progress = None, **options: Any) -> Microstructure:
    """Generate one microstructure (``cempack generate`` as a library call).

    ``config``: a TOML/JSON config file (read as ``--config`` is; relative PSD files
    resolve against its folder) or a dict of config keys; keyword ``options`` override
    it key by key, as flags override a config file. With no options at all this is the
    CLI's default job: cement140 with its clinker phases and calcium sulfates, w/c 0.40,
    100^3 at 1 um, ``method="auto"``, seed 1.

    Files (``.img``, ``.pimg``, ``.particles.csv``, ``.json``, exports) are written only
    when ``out`` is given (a keyword, a dict key or the config file's ``out``), by the
    library's writers, byte for byte as the CLI writes them; ``force=True`` replaces an
    earlier run's. ``threads`` (default 1) sizes the local thread pool; the result is
    the same for any count.

    ``progress``: ``True`` for tqdm bars (lines on stderr without tqdm), or a
    :data:`ProgressCallback`. The GIL is released while the job runs; Ctrl-C stops it
    (``KeyboardInterrupt``) and leaves no partial output set.
    """
    config_file, opts = _job(config, options)
    # As the CLI's --calibration-cache, the folder of tables calibrated on the fly may
    # come from CEMPACK_CACHE.
    if "calibration-cache" not in opts and "calibration_cache" not in opts and os.environ.get("CEMPACK_CACHE"):
        opts["calibration-cache"] = os.environ["CEMPACK_CACHE"]
    summary, phases, ids, columns, outputs, used = _run(_cempack.generate, config_file, opts, progress)
    return Microstructure(
        phases=phases,
        particle_ids=ids,
        particles=_particles(columns),
        summary=json.loads(summary),
        outputs=list(outputs),
        options=json.loads(used),
    )


def pack(config: Config = None, *, progress: Progress = None, **options: Any) -> Bed:
    """Pack a walled bed with the paper's discrete packing engine (``cempack pack``).

    Options are those of ``cempack pack`` (``radius``, ``count``, ``size``, ``cof``,
    ``psd``, ``bed_height``, ``mode``, ``seed``, ``threads``, ...), given as for
    :func:`generate`. ``radius`` or ``diameter`` with ``count`` (mono-sized grains), or a
    PSD with ``bed_height``. ``out`` writes ``bed.img``, ``bed.pimg``,
    ``bed.particles.csv`` and ``bed.json`` as the CLI does (the arrays are then read back
    from those files); ``checkpoint`` needs ``out``.
    """
    config_file, opts = _job(config, options)
    record, phases, ids, columns, outputs = _run(_cempack.pack, config_file, opts, progress)
    return Bed(
        phases=phases,
        particle_ids=ids,
        particles=_particles(columns),
        record=json.loads(record),
        outputs=list(outputs),
    )


def _image(a: Any, dtype: type, what: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 3:
        raise Error(f"{what}: expected a 3-D array indexed [x, y, z], got {arr.ndim} dimensions")
    if arr.dtype != dtype:
        if arr.dtype.kind not in "iub":
            raise Error(f"{what}: expected integer values, got dtype {arr.dtype}")
        info = np.iinfo(dtype)
        if arr.size and (arr.min() < info.min or arr.max() > info.max):
            raise Error(f"{what}: values must lie in {info.min}..{info.max} for {np.dtype(dtype).name}")
        arr = arr.astype(dtype)
    return np.ascontiguousarray(arr)


def read_img(path: PathLike, order: str | None = None) -> ImageFile:
    """Read a phase image ``.img`` (VCCTL 7.0, older VCCTL, CEMHYD3D 3.0 headerless,
    THAMES): ``uint8`` array ``[x, y, z]``. ``order`` (``z-fastest``/``x-fastest``)
    overrides the header's default voxel order."""
    voxels, header = _cempack.read_img(os.fspath(path), order)
    return ImageFile(voxels, float(header["resolution_um"]), header)


def read_pimg(path: PathLike, order: str | None = None) -> ImageFile:
    """Read a particle-id image ``.pimg``: ``uint32`` array ``[x, y, z]``."""
    voxels, header = _cempack.read_pimg(os.fspath(path), order)
    return ImageFile(voxels, float(header["resolution_um"]), header)


def write_img(
    path: PathLike,
    phases: Any,
    resolution_um: float = 1.0,
    *,
    order: str = "z-fastest",
    ids: str = "vcctl",
    force: bool = False,
) -> None:
    """Write a phase image ``[x, y, z]`` as a VCCTL 7.0 ``.img`` (``ids="cemhyd3d"``: the
    CEMHYD3D 3.0 form) with the library's writer, atomically. An existing file is
    replaced only with ``force=True``."""
    _cempack.write_img(os.fspath(path), _image(phases, np.uint8, "phases"), float(resolution_um), order, ids, force)


def write_pimg(
    path: PathLike,
    particle_ids: Any,
    resolution_um: float = 1.0,
    *,
    order: str = "z-fastest",
    ids: str = "vcctl",
    force: bool = False,
) -> None:
    """Write a particle-id image ``[x, y, z]`` as a ``.pimg`` (see :func:`write_img`)."""
    _cempack.write_pimg(
        os.fspath(path), _image(particle_ids, np.uint32, "particle_ids"), float(resolution_um), order, ids, force
    )


def read_psd(path: PathLike) -> np.ndarray:
    """Read a PSD table (VCCTL two-column or a lab CSV/TSV export,
    ``formats/psd-table.md``): a ``float64`` array of shape ``(n, 2)``, columns
    diameter in um and volume fraction, as the library normalises them."""
    return _cempack.read_psd(os.fspath(path))


def builtin_psd(name: str) -> np.ndarray:
    """A built-in PSD (``cement140``, ``cement141``, ``cement152``), as :func:`read_psd`."""
    return _cempack.builtin_psd(name)


def read_particles(path: PathLike) -> np.ndarray:
    """Read a particle list ``.particles.csv``: a structured array of :data:`PARTICLE_DTYPE`."""
    return _particles(_cempack.read_particles(os.fspath(path)))


from . import analyze  # noqa: E402  (uses the names above)
