"""Analyses over image arrays (``cempack analyze``'s measures, the library's code).

Every function takes arrays indexed ``[x, y, z]`` as :func:`cempack.generate` returns
them (phases ``uint8``, particle ids ``uint32``; other integer arrays are converted
after a range check). The input is copied once into the library's image type.
"""

from __future__ import annotations

import json
from typing import Any, Iterable

import numpy as np

from . import Error, Phase, _cempack, _image

__all__ = [
    "coordination",
    "phase_fractions",
    "porosity_profile",
    "solid_fraction",
    "surface_fractions",
    "two_point",
    "wc_ratio",
]

_AXES = {"x": 0, "y": 1, "z": 2, 0: 0, 1: 1, 2: 2}


def _axis(axis: str | int) -> int:
    try:
        return _AXES[axis]
    except (KeyError, TypeError):
        raise Error(f"axis: `{axis}` is not an axis (x, y, z or 0, 1, 2)") from None


def _phase(id_: int) -> Phase | int:
    try:
        return Phase(id_)
    except ValueError:
        return id_


def phase_fractions(phases: Any) -> dict[Phase | int, float]:
    """Volume fraction of each phase present (pore included), keyed by :class:`Phase`."""
    counts, _ = _cempack.phase_counts(_image(phases, np.uint8, "phases"))
    n = float(sum(counts)) or 1.0
    return {_phase(i): c / n for i, c in enumerate(counts) if c}


def solid_fraction(phases: Any) -> float:
    """Fraction of voxels that are not pore."""
    counts, _ = _cempack.phase_counts(_image(phases, np.uint8, "phases"))
    n = float(sum(counts)) or 1.0
    return 1.0 - counts[0] / n


def wc_ratio(phases: Any) -> float:
    """The water/cement mass ratio the image holds (pore as water, the library's densities)."""
    return _cempack.phase_counts(_image(phases, np.uint8, "phases"))[1]


def porosity_profile(phases: Any, axis: str | int = "z") -> np.ndarray:
    """Porosity of each slice normal to ``axis``."""
    return _cempack.porosity_profile(_image(phases, np.uint8, "phases"), _axis(axis))


def two_point(
    phases: Any,
    ids: Iterable[int] = (0,),
    r_max: int | None = None,
    *,
    resolution_um: float = 1.0,
    threads: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Radially averaged two-point correlation S(r) of the phase set ``ids`` (FFT, the
    image periodic): ``(r_um, s)``; ``r_max`` in voxels, default half the smallest edge."""
    arr = _image(phases, np.uint8, "phases")
    if r_max is None:
        r_max = min(arr.shape) // 2
    return _cempack.two_point(arr, [int(i) for i in ids], int(r_max), float(resolution_um), int(threads))


def surface_fractions(phases: Any, ids: Iterable[int]) -> dict[Phase | int, float]:
    """Share of the solid-pore faces that each phase of ``ids`` holds."""
    rows = _cempack.surface_fractions(_image(phases, np.uint8, "phases"), [int(i) for i in ids])
    return {_phase(i): f for i, f in rows}


def coordination(particle_ids: Any, min_voxels: int = 1) -> dict[str, Any]:
    """Coordination numbers of the particles of a particle-id image (Moore and face
    contacts, histograms, rattlers), as ``cempack analyze`` reports them."""
    result: dict[str, Any] = json.loads(
        _cempack.coordination(_image(particle_ids, np.uint32, "particle_ids"), int(min_voxels))
    )
    return result
