"""Type stubs of the Rust extension ``cempack._cempack`` (wrapped by ``cempack``)."""

from typing import Any, Callable, Optional

import numpy as np
import numpy.typing as npt

class Error(ValueError):
    """A cempack error; ``file``, ``line`` and ``key`` name where (None when unknown)."""

    file: Optional[str]
    line: Optional[int]
    key: Optional[str]
    message: str

_Progress = Optional[Callable[[str, int, int, str], Any]]
_Columns = dict[str, npt.NDArray[Any]]

def generate(
    config_file: Optional[str], options: dict[str, Any], progress: _Progress = None
) -> tuple[str, npt.NDArray[np.uint8], npt.NDArray[np.uint32], _Columns, list[str], str]: ...
def pack(
    config_file: Optional[str], options: dict[str, Any], progress: _Progress = None
) -> tuple[str, Optional[npt.NDArray[np.uint8]], Optional[npt.NDArray[np.uint32]], _Columns, list[str]]: ...
def read_img(path: str, order: Optional[str] = None) -> tuple[npt.NDArray[np.uint8], dict[str, Any]]: ...
def read_pimg(path: str, order: Optional[str] = None) -> tuple[npt.NDArray[np.uint32], dict[str, Any]]: ...
def write_img(
    path: str,
    phases: npt.NDArray[np.uint8],
    resolution_um: float = 1.0,
    order: str = "z-fastest",
    ids: str = "vcctl",
    force: bool = False,
) -> None: ...
def write_pimg(
    path: str,
    ids: npt.NDArray[np.uint32],
    resolution_um: float = 1.0,
    order: str = "z-fastest",
    numbering: str = "vcctl",
    force: bool = False,
) -> None: ...
def read_psd(path: str) -> npt.NDArray[np.float64]: ...
def builtin_psd(name: str) -> npt.NDArray[np.float64]: ...
def read_particles(path: str) -> _Columns: ...
def phase_table() -> list[tuple[int, str, str, float, Optional[int]]]: ...
def phase_counts(phases: npt.NDArray[np.uint8]) -> tuple[list[int], float]: ...
def porosity_profile(phases: npt.NDArray[np.uint8], axis: int) -> npt.NDArray[np.float64]: ...
def two_point(
    phases: npt.NDArray[np.uint8], ids: list[int], r_max: int, resolution_um: float = 1.0, threads: int = 1
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def surface_fractions(phases: npt.NDArray[np.uint8], ids: list[int]) -> list[tuple[int, float]]: ...
def coordination(ids: npt.NDArray[np.uint32], min_voxels: int = 1) -> str: ...
def version() -> str: ...
