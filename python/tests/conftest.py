"""Shared fixtures: the repository, the CLI binary to compare with, a private cache."""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FIXTURES = REPO / "fixtures"

# Tables calibrated on the fly go to a folder of this session, for the CLI runs too
# (both read CEMPACK_CACHE), never into the user's ~/.cache.
os.environ["CEMPACK_CACHE"] = tempfile.mkdtemp(prefix="cempack-pytest-cache-")


@pytest.fixture(scope="session")
def cli() -> Path:
    """The `cempack` binary: $CEMPACK_CLI (.ci/run passes it), else the repository's
    target/release/cempack. A missing binary fails the tests that need it (no skip)."""
    p = Path(os.environ.get("CEMPACK_CLI") or REPO / "target" / "release" / "cempack")
    assert p.is_file(), f"the cempack CLI is not at {p}: build it with `cargo build --release` at the repository root or set CEMPACK_CLI"
    return p


@pytest.fixture
def run_cli(cli: Path, tmp_path: Path):
    """Run the CLI in tmp_path; returns the CompletedProcess (check=True unless told)."""

    def run(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
        r = subprocess.run([str(cli), *args], cwd=tmp_path, capture_output=True, text=True)
        if check:
            assert r.returncode == 0, r.stderr
        return r

    return run


@pytest.fixture
def in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Run the test in an empty folder (to see that nothing is written)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path
