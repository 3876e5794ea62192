#!/usr/bin/env python3
"""A parameter sweep on Dask: PSDs x w/c x seeds, one cempack.generate job each.

    python examples/python/sweep.py --psd cement140 cement141 --wc 0.35 0.45 \\
        --seeds 1 2 3 --size 50 --csv sweep.csv                 # a LocalCluster
    python examples/python/sweep.py ... --scheduler tcp://head:8786   # any scheduler
                                                                 # (dask-jobqueue's SLURM/PBS, Kubernetes)

Each job runs ``cempack.generate`` on a worker (the GIL is released while it runs, so
a worker's threads run jobs side by side) and sends back one row of its summary; the
rows are written to a CSV with the standard library's ``csv`` (no pandas needed) and,
when pandas is installed, returned as a DataFrame too. ``--keep DIR`` also writes each
job's files into ``DIR/<psd>-wc<w>-s<seed>/`` (the CLI's files). A job's result depends
only on its options and seed, never on the worker, thread count or order.

Needs ``pip install ./python "dask[distributed]"``.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import itertools
import os
import sys
from typing import Any, Iterable, Iterator, Mapping, Sequence

#: The summary fields each row keeps (formats/summary-json.md), after the job's keys.
SUMMARY_FIELDS = (
    "solid_fraction",
    "porosity",
    "wc_ratio",
    "particles",
    "method",
    "wall_seconds",
)
JOB_FIELDS = ("name", "psd", "wc", "seed", "size")


def plan(
    psds: Iterable[str],
    wcs: Iterable[float],
    seeds: Iterable[int],
    **common: Any,
) -> list[dict[str, Any]]:
    """Every combination of a PSD, a w/c and a seed as a job (generate's keys), with the
    options ``common`` to all of them (``size``, ``method``, ``max_diameter_um``, ...)."""
    jobs = []
    for psd, wc, seed in itertools.product(psds, wcs, seeds):
        stem = os.path.splitext(os.path.basename(str(psd)))[0]
        job = {"psd": psd, "wc": float(wc), "seed": int(seed), **common}
        job["name"] = f"{stem}-wc{float(wc):g}-s{int(seed)}"
        jobs.append(job)
    return jobs


def run_job(job: Mapping[str, Any], keep: str | None = None) -> dict[str, Any]:
    """Run one job (on a worker) and return its row: the job's keys and the summary's."""
    import cempack

    options = {k: v for k, v in job.items() if k != "name"}
    if keep is not None:
        options["out"] = os.path.join(keep, job["name"])
        options["force"] = True
    m = cempack.generate(**options)
    row = {k: job.get(k, m.summary.get(k)) for k in JOB_FIELDS}
    row["size"] = "x".join(map(str, m.summary["dims"]))
    for k in SUMMARY_FIELDS:
        row[k] = m.summary[k]
    row["warnings"] = len(m.summary.get("warnings", []))
    return row


def sweep(jobs: Sequence[Mapping[str, Any]], client: Any, keep: str | None = None) -> list[dict[str, Any]]:
    """Map the jobs over a ``dask.distributed`` client; rows in the plan's order."""
    futures = client.map(run_job, list(jobs), keep=keep, pure=False)
    rows: list[dict[str, Any]] = client.gather(futures)
    return rows


def write_csv(rows: Sequence[Mapping[str, Any]], path: str) -> None:
    """The rows as a CSV (header from the first row)."""
    if not rows:
        raise ValueError("no rows to write")
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def to_frame(rows: Sequence[Mapping[str, Any]]) -> Any:
    """The rows as a pandas DataFrame, or None without pandas."""
    try:
        import pandas as pd  # type: ignore[import-untyped, import-not-found, unused-ignore]
    except ImportError:
        return None
    return pd.DataFrame(list(rows))


@contextlib.contextmanager
def client_for(scheduler: str | None, workers: int = 2, threads: int = 1) -> Iterator[Any]:
    """A client of the scheduler at ``scheduler``, else of a new LocalCluster of
    ``workers`` processes (both closed on exit)."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler) as client:
            yield client
    else:
        with LocalCluster(
            n_workers=workers, threads_per_worker=threads, processes=True, dashboard_address=None
        ) as cluster, Client(cluster) as client:
            yield client


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--psd", nargs="+", default=["cement140"], help="built-in PSD names or PSD table files")
    p.add_argument("--wc", nargs="+", type=float, default=[0.40], help="w/c ratios")
    p.add_argument("--seeds", nargs="+", type=int, default=[1], help="seeds")
    p.add_argument("--size", default="50", help="box: N or NXxNYxNZ voxels (default 50)")
    p.add_argument("--method", default="auto", choices=["auto", "rsa", "pack"])
    p.add_argument("--max-diameter-um", type=float, default=None, help="fold the PSD above this diameter")
    p.add_argument("--no-clinker", action="store_true", help="keep the cement one phase")
    p.add_argument("--csv", default="sweep.csv", help="where the rows go (default sweep.csv)")
    p.add_argument("--keep", default=None, metavar="DIR", help="also write each job's files under DIR")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="a running Dask scheduler (default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    p.add_argument("--threads-per-worker", type=int, default=1, help="LocalCluster threads per worker (default 1)")
    a = p.parse_args(argv)
    common: dict[str, Any] = {"size": a.size, "method": a.method}
    if a.max_diameter_um is not None:
        common["max_diameter_um"] = a.max_diameter_um
    if a.no_clinker:
        common["no_clinker"] = True
    jobs = plan(a.psd, a.wc, a.seeds, **common)
    with client_for(a.scheduler, a.workers, a.threads_per_worker) as client:
        rows = sweep(jobs, client, keep=a.keep)
    write_csv(rows, a.csv)
    print(f"{len(rows)} jobs -> {a.csv}", file=sys.stderr)
    frame = to_frame(rows)
    if frame is not None:
        print(frame.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
