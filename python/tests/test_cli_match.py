"""The arrays and files of cempack.generate/pack, byte for byte against the CLI's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cempack

FILES = ("microstructure.img", "microstructure.pimg", "microstructure.particles.csv")


def parse_img_text(path: Path) -> np.ndarray:
    """An independent reader of a VCCTL 7.0 .img/.pimg (five header lines, one value a
    line, x outermost and z fastest): the array [x, y, z]."""
    lines = path.read_text().split("\n")
    head = dict(l.split(":", 1) for l in lines[:5])
    dims = [int(head[k]) for k in ("X_Size", "Y_Size", "Z_Size")]
    values = np.array([int(v) for v in lines[5:] if v.strip()], dtype=np.int64)
    return values.reshape(dims)


def same_files(a: Path, b: Path, names=FILES) -> None:
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n


def summary_without_times(s: dict) -> dict:
    s = {k: v for k, v in s.items() if k not in ("wall_seconds", "outputs")}
    s["config"] = {k: v for k, v in s["config"].items() if k not in ("out", "threads")}
    for r in (s.get("packing") or {}).get("rounds", []):
        r.pop("seconds", None)
    return s


@pytest.mark.parametrize(
    "flags,kwargs",
    [
        ([], {}),  # the default job: cement140, clinker phases, sulfates, w/c 0.40, 100^3, auto (packed)
        (
            ["--size", "40", "--method", "rsa", "--wc", "0.45", "--seed", "7", "--max-diameter-um", "12"],
            dict(size=40, method="rsa", wc=0.45, seed=7, max_diameter_um=12),
        ),
        (
            ["--size", "36", "--method", "pack", "--cof", "0.2", "--seed", "11", "--max-diameter-um", "12", "--threads", "2"],
            dict(size=36, method="pack", cof=0.2, seed=11, max_diameter_um=12, threads=1),
        ),
    ],
    ids=["default", "rsa", "pack"],
)
def test_generate_matches_the_cli_byte_for_byte(run_cli, tmp_path: Path, flags, kwargs) -> None:
    run_cli("generate", "--out", "cli", "-q", *flags)
    cli = tmp_path / "cli"
    # Arrays, without writing: the CLI's images read by an independent reader.
    m = cempack.generate(**kwargs)
    assert np.array_equal(parse_img_text(cli / "microstructure.img"), m.phases)
    assert np.array_equal(parse_img_text(cli / "microstructure.pimg"), m.particle_ids)
    # The library's writers on the arrays give the CLI's bytes.
    cempack.write_img(tmp_path / "a.img", m.phases)
    cempack.write_pimg(tmp_path / "a.pimg", m.particle_ids)
    assert (tmp_path / "a.img").read_bytes() == (cli / "microstructure.img").read_bytes()
    assert (tmp_path / "a.pimg").read_bytes() == (cli / "microstructure.pimg").read_bytes()
    # Files, with out=: the same bytes, the same summary but for times and paths.
    w = cempack.generate(**kwargs, out=tmp_path / "py")
    same_files(cli, tmp_path / "py")
    import json

    assert summary_without_times(w.summary) == summary_without_times(json.loads((cli / "microstructure.json").read_text()))
    assert summary_without_times(m.summary) == summary_without_times(w.summary)


def test_pack_matches_the_cli_byte_for_byte(run_cli, tmp_path: Path) -> None:
    args = ["--radius", "3", "--count", "60", "--size", "22x22x50", "--cof", "0.3", "--seed", "4", "--max-iterations", "1200"]
    run_cli("pack", "--out", "cli", *args)
    b = cempack.pack(radius=3, count=60, size="22x22x50", cof=0.3, seed=4, max_iterations=1200, out=tmp_path / "py")
    same_files(tmp_path / "cli", tmp_path / "py", ("bed.img", "bed.pimg", "bed.particles.csv"))
    mem = cempack.pack(radius=3, count=60, size="22x22x50", cof=0.3, seed=4, max_iterations=1200)
    assert np.array_equal(parse_img_text(tmp_path / "cli" / "bed.img"), mem.phases)
    assert np.array_equal(parse_img_text(tmp_path / "cli" / "bed.pimg"), mem.particle_ids)
    import json

    cli_record = json.loads((tmp_path / "cli" / "bed.json").read_text())
    for r in (cli_record, b.record, mem.record):
        r.pop("wall_seconds")
    assert b.record == cli_record == mem.record
