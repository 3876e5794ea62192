"""cempack.generate and cempack.pack: arrays, summaries, determinism, threads, progress."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import cempack
from cempack import Phase

# A small RSA job: 30^3, the PSD folded at 10 um, one cement phase and its sulfates.
SMALL = dict(size=30, method="rsa", max_diameter_um=10, no_clinker=True, seed=3)


def test_rsa_job_gives_arrays_and_summary_and_writes_nothing(in_tmp: Path) -> None:
    m = cempack.generate(**SMALL)
    assert list(in_tmp.iterdir()) == []
    assert m.outputs == []
    assert m.phases.shape == (30, 30, 30) and m.phases.dtype == np.uint8
    assert m.particle_ids.shape == (30, 30, 30) and m.particle_ids.dtype == np.uint32
    assert m.phases.flags["C_CONTIGUOUS"] and m.axes == ("x", "y", "z")
    s = m.summary
    assert s["method"] == "rsa" and s["seed"] == 3 and s["dims"] == [30, 30, 30]
    assert "out" not in s["config"] and s["outputs"] == []
    # The summary's counts are the array's.
    counts = np.bincount(m.phases.ravel(), minlength=256)
    for row in s["phases"]:
        assert counts[row["id"]] == row["voxels"], row
    assert s["solid_fraction"] == pytest.approx(np.count_nonzero(m.phases) / m.phases.size)
    assert s["solid_fraction"] == pytest.approx(cempack.analyze.solid_fraction(m.phases))
    assert cempack.analyze.wc_ratio(m.phases) == pytest.approx(s["wc_ratio"])
    # The sulfates of cement140 beside one cement phase.
    present = set(np.unique(m.phases))
    assert {Phase.POROSITY, Phase.C3S, Phase.GYPSUM} <= present and Phase.C2S not in present
    # The particle list is the particle image's.
    assert len(m.particles) == s["particles"]
    ids, sizes = np.unique(m.particle_ids[m.particle_ids > 0], return_counts=True)
    assert np.array_equal(np.sort(m.particles["id"]), ids)
    by_id = dict(zip(ids.tolist(), sizes.tolist()))
    assert all(by_id[int(p["id"])] == p["voxels"] for p in m.particles)
    # A particle's voxels are of its phase.
    p = m.particles[0]
    assert np.all(m.phases[m.particle_ids == p["id"]] == p["phase"])


def test_arrays_are_the_library_buffers_not_copies() -> None:
    m = cempack.generate(**SMALL)
    # A NumPy array over the Rust Vec: NumPy does not own the data.
    assert not m.phases.flags["OWNDATA"] and not m.particle_ids.flags["OWNDATA"]
    assert m.phases.base is not None and type(m.phases.base).__name__ == "PySliceContainer"


def test_same_seed_same_arrays_other_seed_other_arrays() -> None:
    a = cempack.generate(**SMALL)
    b = cempack.generate(**SMALL)
    c = cempack.generate(**{**SMALL, "seed": 4})
    assert np.array_equal(a.phases, b.phases) and np.array_equal(a.particle_ids, b.particle_ids)
    assert not np.array_equal(a.phases, c.phases)


def test_packed_cell_is_the_same_for_any_thread_count() -> None:
    job = dict(size=30, method="pack", cof=0.3, max_diameter_um=10, seed=2)
    one = cempack.generate(**job, threads=1)
    two = cempack.generate(**job, threads=2)
    assert one.summary["method"] == "pack" and one.summary["packing"]["cof_used"] == 0.3
    assert np.array_equal(one.phases, two.phases)
    assert np.array_equal(one.particle_ids, two.particle_ids)
    assert np.array_equal(one.particles, two.particles)
    # The default clinker phases of cement140 are laid out.
    assert {Phase.C3S, Phase.C2S, Phase.C3A, Phase.C4AF} <= set(np.unique(one.phases))


def test_kwargs_dict_and_config_file_give_one_job(tmp_path: Path) -> None:
    by_kwargs = cempack.generate(**SMALL)
    by_dict = cempack.generate({"size": 30, "method": "rsa", "max-diameter-um": 10, "no-clinker": True, "seed": 9}, seed=3)
    cfg = tmp_path / "job.toml"
    cfg.write_text('size = 30\nmethod = "rsa"\nmax-diameter-um = 10\nno-clinker = true\nseed = 9\n')
    by_file = cempack.generate(cfg, seed=3)
    for m in (by_dict, by_file):
        assert np.array_equal(m.phases, by_kwargs.phases)
        assert m.options["seed"] == 3
    # A relative PSD file resolves against the config file's folder.
    (tmp_path / "my.psd").write_bytes((Path(__file__).parents[2] / "fixtures" / "cement141.psd").read_bytes())
    cfg.write_text('psd = "my.psd"\nsize = 30\nmethod = "rsa"\nmax-diameter-um = 10\n')
    m = cempack.generate(cfg)
    assert m.summary["config"]["psd"] == "my.psd"


def test_out_writes_the_files_and_they_hold_the_arrays(tmp_path: Path) -> None:
    out = tmp_path / "paste"
    m = cempack.generate(**SMALL, out=out, name="p")
    names = sorted(p.name for p in out.iterdir())
    assert names == ["p.img", "p.json", "p.particles.csv", "p.pimg"]
    assert m.outputs == [str(out / n) for n in ["p.img", "p.pimg", "p.particles.csv", "p.json"]]
    assert np.array_equal(cempack.read_img(out / "p.img").voxels, m.phases)
    assert np.array_equal(cempack.read_pimg(out / "p.pimg").voxels, m.particle_ids)
    assert np.array_equal(cempack.read_particles(out / "p.particles.csv"), m.particles)
    written = json.loads((out / "p.json").read_text())
    assert {k: v for k, v in written.items() if k != "wall_seconds"} == {
        k: v for k, v in m.summary.items() if k != "wall_seconds"
    }
    # A second run into the folder is refused without force, allowed with it.
    with pytest.raises(cempack.Error, match="force"):
        cempack.generate(**SMALL, out=out, name="p")
    cempack.generate(**SMALL, out=out, name="p", force=True)
    # Exports go beside the image, as the CLI's.
    m = cempack.generate(**SMALL, out=out, name="p", force=True, export="npy")
    assert (out / "p.npy").is_file() and str(out / "p.npy") in m.outputs


def test_progress_callback_reports_stages_and_its_exception_stops_the_run(tmp_path: Path) -> None:
    calls: list[tuple[str, int, int, str]] = []
    cempack.generate(**SMALL, progress=lambda *a: calls.append(a))
    assert any(c[0] == "rsa" for c in calls)
    last = [c for c in calls if c[0] == "rsa"][-1]
    assert last[1] == last[2]

    def fail(stage: str, done: int, total: int, message: str) -> None:
        raise RuntimeError("stop here")

    out = tmp_path / "never"
    with pytest.raises(RuntimeError, match="stop here"):
        cempack.generate(**SMALL, out=out, progress=fail)
    # The run left nothing behind (the output set's stage and lock are dropped).
    assert not out.exists()


def test_progress_true_draws_without_tqdm_or_with_it(capsys: pytest.CaptureFixture[str]) -> None:
    cempack.generate(**SMALL, progress=True)
    assert "rsa" in capsys.readouterr().err


def test_pack_bed_of_mono_spheres(in_tmp: Path) -> None:
    b = cempack.pack(radius=3, count=80, size="24x24x60", seed=5, max_iterations=1500)
    assert list(in_tmp.iterdir()) == []
    r = b.record
    assert r["command"] == "pack" and r["particles"] == 80 == len(b.particles)
    assert b.phases is not None and b.phases.shape == tuple(r["image_dims"])
    assert b.phases.shape[:2] == (24, 24)
    # Every grain is whole in the image: its voxel count is the sphere's.
    ids, sizes = np.unique(b.particle_ids[b.particle_ids > 0], return_counts=True)
    assert len(ids) == 80 and len(set(sizes.tolist())) == 1
    assert np.count_nonzero(b.phases) == sizes.sum()
    # Deterministic for any thread count.
    b2 = cempack.pack(radius=3, count=80, size="24x24x60", seed=5, max_iterations=1500, threads=2)
    assert np.array_equal(b.phases, b2.phases) and np.array_equal(b.particles, b2.particles)
    assert {k: v for k, v in b2.record.items() if k not in ("wall_seconds", "threads")} == {
        k: v for k, v in r.items() if k not in ("wall_seconds", "threads")
    }


def test_pack_writes_with_out_and_arrays_match_files(tmp_path: Path) -> None:
    b = cempack.pack(radius=3, count=40, size="20x20x40", seed=1, max_iterations=800, out=tmp_path / "bed")
    assert sorted(p.name for p in (tmp_path / "bed").iterdir()) == ["bed.img", "bed.json", "bed.particles.csv", "bed.pimg"]
    mem = cempack.pack(radius=3, count=40, size="20x20x40", seed=1, max_iterations=800)
    assert np.array_equal(b.phases, mem.phases) and np.array_equal(b.particle_ids, mem.particle_ids)
    assert np.array_equal(b.particles, mem.particles)


def test_phase_enum_is_the_library_table() -> None:
    table = cempack._cempack.phase_table()
    assert [(int(p), p.name) for p in Phase] == [(row[0], row[2]) for row in table]
    assert Phase(7).key == "gypsum" and Phase.from_key("silica-fume") is Phase.SFUME
    assert Phase.C3S.density == 3.15 and Phase.K2SO4.cemhyd3d is None
    assert isinstance(Phase.GYPSUM, int) and Phase.GYPSUM == 7


def test_analyze_functions_over_arrays() -> None:
    m = cempack.generate(**SMALL)
    f = cempack.analyze.phase_fractions(m.phases)
    assert sum(f.values()) == pytest.approx(1.0) and f[Phase.POROSITY] == pytest.approx(m.summary["porosity"])
    prof = cempack.analyze.porosity_profile(m.phases, "z")
    assert prof.shape == (30,)
    assert prof == pytest.approx((m.phases == 0).mean(axis=(0, 1)))
    r, s = cempack.analyze.two_point(m.phases, [0])
    assert s[0] == pytest.approx(m.summary["porosity"]) and r[1] == 1.0
    sf = cempack.analyze.surface_fractions(m.phases, [1, 7, 8, 9])
    assert sum(sf.values()) == pytest.approx(1.0)
    c = cempack.analyze.coordination(m.particle_ids, 2)
    assert c["particles"] > 0 and c["mean_moore"] >= c["mean_face"]
    # Any integer array is taken after a range check.
    assert cempack.analyze.solid_fraction(m.phases.astype(np.int64)) == pytest.approx(m.summary["solid_fraction"])
