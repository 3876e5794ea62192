"""Readers and writers over arrays, round-tripping with the files the Rust code writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cempack

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"


def test_img_and_pimg_round_trip_in_both_voxel_orders(tmp_path: Path) -> None:
    m = cempack.generate(size="12x16x20", method="rsa", max_diameter_um=6, no_clinker=True)
    assert m.phases.shape == (12, 16, 20)
    for order in ("z-fastest", "x-fastest"):
        cempack.write_img(tmp_path / f"{order}.img", m.phases, 0.5, order=order)
        cempack.write_pimg(tmp_path / f"{order}.pimg", m.particle_ids, 0.5, order=order)
        img = cempack.read_img(tmp_path / f"{order}.img", order=order)
        pimg = cempack.read_pimg(tmp_path / f"{order}.pimg", order=order)
        assert np.array_equal(img.voxels, m.phases) and np.array_equal(pimg.voxels, m.particle_ids)
        assert img.resolution_um == 0.5 and img.header["dims"] == [12, 16, 20]
    # The two orders hold the same values in other sequences.
    z = (tmp_path / "z-fastest.img").read_text().split("\n")[5:]
    x = (tmp_path / "x-fastest.img").read_text().split("\n")[5:]
    assert z != x and sorted(z) == sorted(x)


def test_reads_the_fixture_images_of_every_header_kind() -> None:
    for name, kind in [("tiny_v7.img", "v7"), ("tiny_image_size.img", "image-size"), ("tiny_thames.img", "thames")]:
        img = cempack.read_img(FIXTURES / name)
        assert img.header["kind"] == kind
        assert img.voxels.ndim == 3 and img.voxels.dtype == np.uint8


def test_writer_checks_and_force(tmp_path: Path) -> None:
    a = np.zeros((4, 4, 4), dtype=np.uint8)
    a[1, 2, 3] = cempack.Phase.GYPSUM
    p = tmp_path / "a.img"
    cempack.write_img(p, a)
    with pytest.raises(cempack.Error, match="exists"):
        cempack.write_img(p, a)
    cempack.write_img(p, a.astype(np.int32), force=True)
    assert np.array_equal(cempack.read_img(p).voxels, a)
    # A non-contiguous view is written in [x, y, z] order too.
    big = np.zeros((4, 8, 4), dtype=np.uint8)
    big[:, ::2, :] = a
    cempack.write_img(tmp_path / "v.img", big[:, ::2, :])
    assert np.array_equal(cempack.read_img(tmp_path / "v.img").voxels, a)
    with pytest.raises(cempack.Error, match="3-D"):
        cempack.write_img(tmp_path / "b.img", np.zeros((4, 4), dtype=np.uint8))
    with pytest.raises(cempack.Error, match="0..255"):
        cempack.write_img(tmp_path / "b.img", np.full((2, 2, 2), 300))


def test_psd_tables() -> None:
    psd = cempack.read_psd(FIXTURES / "cement140.psd")
    assert psd.ndim == 2 and psd.shape[1] == 2 and psd.dtype == np.float64
    assert psd[:, 1].sum() == pytest.approx(1.0)
    assert np.all(np.diff(psd[:, 0]) > 0)
    assert np.allclose(cempack.builtin_psd("cement140"), psd)
    lab = cempack.read_psd(FIXTURES / "lab_passing.csv")
    assert lab[:, 1].sum() == pytest.approx(1.0)


def test_particle_list_round_trip_with_the_rust_writer(tmp_path: Path) -> None:
    m = cempack.generate(size=20, method="rsa", max_diameter_um=6, out=tmp_path / "o")
    ps = cempack.read_particles(tmp_path / "o" / "microstructure.particles.csv")
    assert ps.dtype == cempack.PARTICLE_DTYPE and np.array_equal(ps, m.particles)
