"""diskpile report: figures, results.json, report.md/html, determinism and the CLI."""

from __future__ import annotations

import base64
import json
import math
import re

import matplotlib.image as mpimg
import pytest

from diskpile.analysis import Options
from diskpile.cli.main import main
from diskpile.report import FIGURES, write_report
from diskpile.report.report import TABLE

SMALL = Options(0.75, 0.75, 0.75)


@pytest.fixture(scope="module")
def report(reference, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return out, write_report(reference.path, out, SMALL)


def test_every_file_written(report):
    out, paths = report
    for name in ("results.json", "report.md", "report.html"):
        assert (out / name).stat().st_size > 0
    for name in FIGURES:
        for ext in ("png", "pdf"):
            p = out / "figures" / f"{name}.{ext}"
            assert p.stat().st_size > 0 and paths[f"{name}.{ext}"] == p
    assert (out / "figures" / "fig1_pile.pdf").read_bytes().startswith(b"%PDF")
    assert not list(out.rglob(".*tmp*"))


def test_pngs_are_images(report):
    out, _ = report
    for name in FIGURES:
        img = mpimg.imread(out / "figures" / f"{name}.png")
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200


def test_html_embeds_pngs(report):
    out, _ = report
    text = (out / "report.html").read_text()
    imgs = re.findall(r"<img[^>]*>", text)
    assert len(imgs) == len(FIGURES)
    for tag in imgs:
        m = re.search(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", tag)
        assert m, tag[:80]
        assert base64.b64decode(m.group(1)).startswith(b"\x89PNG\r\n\x1a\n")


def test_table_values_finite(report):
    out, _ = report
    results = json.loads((out / "results.json").read_text())
    md = (out / "report.md").read_text()
    for _, _, key, lit in TABLE:
        for k in (key, lit):
            if k is None:
                continue
            v = results[k]
            if isinstance(v, (int, float)):
                assert math.isfinite(v), k
            assert f"`{key}`" in md
    assert "Errata" in md and "Fig. 2 caption" in md


def test_deterministic(report, reference, tmp_path):
    out, _ = report
    write_report(reference.path, tmp_path, SMALL)
    for name in FIGURES:
        for ext in ("png", "pdf"):
            assert (tmp_path / "figures" / f"{name}.{ext}").read_bytes() == \
                (out / "figures" / f"{name}.{ext}").read_bytes(), f"{name}.{ext}"


def test_cli(reference, tmp_path, capsys):
    assert main(["report", str(reference.path), "--out", str(tmp_path / "r"),
                 "--slice-dmax", "0.75", "--margin-dmax", "0.75"]) == 0
    assert (tmp_path / "r" / "report.html").exists()
    capsys.readouterr()
    bad = tmp_path / "bad.h5"
    bad.write_text("not a run file")
    assert main(["report", str(bad), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("diskpile: error:") and len(err.splitlines()) == 1
