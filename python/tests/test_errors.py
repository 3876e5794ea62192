"""Bad input: cempack.Error (a ValueError) with the library's message, file, line, key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cempack

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures"


@pytest.mark.parametrize(
    "kwargs,key,text",
    [
        (dict(wc=-0.3), "wc", "wc: -0.3: must be a water/solids mass ratio above 0 and at most 100"),
        (dict(wc="lots"), "wc", 'wc: invalid type: string "lots", expected f64'),
        (dict(colour="blue"), "colour", "colour: unknown key; the keys are the command's flags"),
        (dict(size="0x3"), "size", "size: `0x3`: expected N or NXxNYxNZ"),
        (dict(method="magic"), "method", "method: unknown variant `magic`"),
        (dict(threads=0), "threads", "threads: 0: must be at least 1"),
        (dict(solid_fraction=1.5), "solid-fraction", "solid-fraction: 1.5: must lie between 0 and 1"),
        (dict(wc=object()), "wc", "wc: expected a number, string, bool, path or list"),
    ],
)
def test_keyword_errors_name_the_key(kwargs, key, text) -> None:
    with pytest.raises(cempack.Error) as e:
        cempack.generate(**kwargs)
    assert isinstance(e.value, ValueError)
    assert str(e.value).startswith(text), str(e.value)
    assert (e.value.file, e.value.line, e.value.key) == (None, None, key)


def test_config_file_errors_name_file_line_and_key_as_the_cli(run_cli, tmp_path: Path) -> None:
    cfg = tmp_path / "job.toml"
    for body, line, key in [
        ('size = 30\nwc = -0.3\n', 2, "wc"),
        ('wc = 0.4\n\ncolour = "blue"\n', 3, "colour"),
        ('seed = 2\nsize = 30\nmax-diameter-um = "big"\n', 3, "max-diameter-um"),
    ]:
        cfg.write_text(body)
        with pytest.raises(cempack.Error) as e:
            cempack.generate(cfg)
        assert (e.value.file, e.value.line, e.value.key) == (str(cfg), line, key)
        # The CLI's message for the same file, word for word.
        r = run_cli("generate", "--config", str(cfg), "--out", "o", check=False)
        assert r.returncode == 2 and r.stderr.strip() == f"error: {e.value}", (r.stderr, str(e.value))


def test_bad_psd_file_names_file_line_and_field(run_cli) -> None:
    bad = FIXTURES / "bad_nan.psd"
    with pytest.raises(cempack.Error) as e:
        cempack.generate(psd=str(bad), size=20)
    assert (e.value.file, e.value.line, e.value.key) == (str(bad), 2, "size")
    assert "`NaN` is not a finite number" in e.value.message
    with pytest.raises(cempack.Error) as e2:
        cempack.read_psd(bad)
    assert str(e2.value) == str(e.value)
    r = run_cli("generate", "--psd", str(bad), "--size", "20", "--out", "o", check=False)
    assert r.stderr.strip() == f"error: {e.value}"


def test_bad_image_files_name_the_file_and_line() -> None:
    with pytest.raises(cempack.Error) as e:
        cempack.read_img(FIXTURES / "short.img")
    assert e.value.file == str(FIXTURES / "short.img") and e.value.line == 12
    assert "ends after 7 values" in str(e.value)
    with pytest.raises(cempack.Error) as e:
        cempack.read_img(FIXTURES / "no-such.img")
    assert e.value.file == str(FIXTURES / "no-such.img")


def test_run_errors_and_pack_errors() -> None:
    with pytest.raises(cempack.Error, match="larger than the box's smallest edge"):
        cempack.generate(size=20, method="rsa")
    with pytest.raises(cempack.Error) as e:
        cempack.pack(radius=3)
    assert e.value.key == "count" and "give --count N or --bed-height H" in str(e.value)
    with pytest.raises(cempack.Error) as e:
        cempack.pack(radius=3, count=10, checkpoint="c.ckpt")
    assert e.value.key == "checkpoint"
    with pytest.raises(cempack.Error):
        cempack.analyze.porosity_profile(np.zeros((2, 2, 2), np.uint8), "w")
    # Exports and pictures are files: they need out=.
    with pytest.raises(cempack.Error) as e:
        cempack.generate(size=20, method="rsa", max_diameter_um=6, export="npy")
    assert e.value.key == "export" and "out=" in str(e.value)
