"""examples/python/sweep.py on a Dask LocalCluster of 2 workers, 8 jobs."""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

import cempack

SWEEP = Path(__file__).resolve().parents[2] / "examples" / "python" / "sweep.py"


def load_sweep():
    spec = importlib.util.spec_from_file_location("sweep", SWEEP)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_sweep_of_8_jobs_on_a_local_cluster_of_2_workers(tmp_path: Path) -> None:
    sweep = load_sweep()
    common = dict(size=30, method="rsa", max_diameter_um=10)
    jobs = sweep.plan(["cement140", "cement141"], [0.35, 0.45], [1, 2], **common)
    assert len(jobs) == 8 and len({j["name"] for j in jobs}) == 8
    with sweep.client_for(None, workers=2, threads=1) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        rows = sweep.sweep(jobs, client, keep=str(tmp_path / "keep"))
    assert [r["name"] for r in rows] == [j["name"] for j in jobs]
    # Each row is the job's own summary, as a direct call gives it.
    for job, row in zip(jobs, rows):
        m = cempack.generate(**{k: v for k, v in job.items() if k != "name"})
        assert row["solid_fraction"] == m.summary["solid_fraction"]
        assert row["particles"] == m.summary["particles"]
        assert abs(row["wc_ratio"] - job["wc"]) < 0.01
    # Each kept folder holds the job's files (the CLI's files).
    assert len(list((tmp_path / "keep").glob("*/microstructure.img"))) == 8
    path = tmp_path / "sweep.csv"
    sweep.write_csv(rows, str(path))
    with open(path, newline="") as f:
        back = list(csv.DictReader(f))
    assert [r["name"] for r in back] == [r["name"] for r in rows]
    assert [float(r["solid_fraction"]) for r in back] == [r["solid_fraction"] for r in rows]
    frame = sweep.to_frame(rows)
    try:
        import pandas  # noqa: F401
    except ImportError:
        assert frame is None
    else:
        assert list(frame["name"]) == [r["name"] for r in rows]


def test_sweep_script_runs_from_the_command_line(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, str(SWEEP), "--psd", "cement140", "--wc", "0.4", "0.5", "--seeds", "3",
         "--size", "24", "--method", "rsa", "--max-diameter-um", "8", "--workers", "2",
         "--csv", str(tmp_path / "s.csv")],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "s.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["name"] for r in rows] == ["cement140-wc0.4-s3", "cement140-wc0.5-s3"]
