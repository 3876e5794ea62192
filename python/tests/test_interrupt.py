"""Ctrl-C stops a run cleanly; the GIL is released while a job runs."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np

import cempack

SCRIPT = textwrap.dedent(
    """
    import sys, cempack
    def progress(stage, done, total, message):
        print("progress", stage, flush=True)
    try:
        cempack.pack(radius=4, count=1500, size="60x60", out=sys.argv[1], progress=progress)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(3)
    print("finished", flush=True)
    """
)


def test_ctrl_c_interrupts_a_run_and_leaves_no_output(tmp_path: Path) -> None:
    out = tmp_path / "out"
    p = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert p.stdout is not None
    # Wait for the engine to start (about 9 s of work), then press Ctrl-C.
    for line in p.stdout:
        if line.startswith("progress pack"):
            break
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    rest, err = p.communicate(timeout=60)
    assert p.returncode == 3 and "interrupted" in rest, (rest, err)
    assert time.monotonic() - t0 < 5, "the run stopped late"
    # The output set's lock and stage folder are gone with the folder the run made.
    assert not out.exists(), list(out.rglob("*"))


def test_the_gil_is_released_while_a_job_runs() -> None:
    # This thread keeps running Python while the engine packs a bed in another one.
    result: list[cempack.Bed] = []
    job = threading.Thread(target=lambda: result.append(cempack.pack(radius=4, count=300, size="30x30")))
    t0 = time.monotonic()
    job.start()
    ticks = 0
    while job.is_alive():
        ticks += 1
        time.sleep(0.001)
    elapsed = time.monotonic() - t0
    assert result and result[0].record["particles"] == 300
    # Held, the GIL would let this loop run about once per switch interval (5 ms) at
    # best; released, it runs every millisecond or so.
    assert elapsed > 0.2 and ticks > 0.4 * elapsed / 0.0011, (ticks, elapsed)


def test_two_python_threads_run_jobs_side_by_side_with_the_same_results() -> None:
    jobs = [dict(size=30, method="rsa", max_diameter_um=10, seed=s) for s in (1, 2)]
    results: dict[int, cempack.Microstructure] = {}

    def run(i: int) -> None:
        results[i] = cempack.generate(**jobs[i])

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i in range(2):
        assert np.array_equal(results[i].phases, cempack.generate(**jobs[i]).phases)
