"""diskpile report: figures, results.json, report.md/html, determinism, reuse and the CLI."""

from __future__ import annotations

import base64
import hashlib
import json
import math
import re
import shutil
import struct
import subprocess
import time
from html.parser import HTMLParser
from pathlib import Path

import matplotlib.image as mpimg
from matplotlib.path import Path as MplPath
import numpy as np
import pytest

from diskpile.analysis import Options
from diskpile.cli.main import main
from diskpile.frame import Frame
from diskpile.measure.tessellation import Tessellation
from diskpile.report import FIGURES, report as report_mod, write_report
from diskpile.report.figures import fig_pile, voronoi_cells
from diskpile.report.report import TABLE

SMALL = Options(0.75, 0.75, 0.75)

#: the keys of results.json that issue 5 lists (each a number, or {"mean", "std", "n"} in
#: an ensemble's), besides "config" (a dict) and "version" (a string)
RESULTS_KEYS = ("n_disks", "area_fraction", "contacts_per_disk", "slope_dsigma11",
                "slope_dsigma22", "slope_dE22", "slope_dE22_paper_formula", "poisson_ratio",
                "youngs_modulus", "youngs_modulus_si", "C22", "C12", "strain_fluctuation",
                "poisson_ratio_voigt", "youngs_modulus_voigt",
                "youngs_modulus_voigt_paper_formula", "poisson_ratio_uniform_stress",
                "youngs_modulus_uniform_stress", "poisson_ratio_frozen_network",
                "youngs_modulus_frozen_network", "ratio_voigt_to_measured", "rattlers",
                "wall_time_s", "youngs_modulus_err", "poisson_ratio_err", "C22_err",
                "C12_err", "youngs_modulus_fig4_slope", "strain_fluctuation_robust",
                "ratio_measured_to_frozen_network", "ratio_measured_to_frozen_network_err",
                "displacement_difference_frozen_network", "stress_difference_frozen_network")


def is_finite_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def assert_config_and_version(results: dict):
    assert isinstance(results["config"], dict) and results["config"]["particles"]["n"] == 60
    assert isinstance(results["version"], str) and results["version"]


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a PNG's signature and IHDR chunk; AssertionError if it is not
    one."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", data[:8]
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13
    return struct.unpack(">II", data[16:24])


class _Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.src = []

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.src.append(dict(attrs).get("src"))


def assert_report_html_valid(folder: Path, figures) -> None:
    """Every <img> of folder/report.html is a PNG (a data: URI or a file that exists) with
    positive dimensions, one per figure; every figure file is a valid PNG or PDF."""
    parser = _Images()
    parser.feed((folder / "report.html").read_text())
    assert len(parser.src) == len(figures)
    for src in parser.src:
        if src.startswith("data:"):
            head, payload = src.split(",", 1)
            assert head == "data:image/png;base64", head
            data = base64.b64decode(payload, validate=True)
        else:
            data = (folder / src).read_bytes()
        w, h = png_size(data)
        assert w > 200 and h > 200, (w, h)
    for name in figures:
        assert min(png_size((folder / "figures" / f"{name}.png").read_bytes())) > 200
        pdf = (folder / "figures" / f"{name}.pdf").read_bytes()
        assert pdf.startswith(b"%PDF-") and pdf.rstrip().endswith(b"%%EOF"), name


def browser() -> str | None:
    """A headless Chromium, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def report(reference, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return out, write_report(reference.path, out, SMALL)


def test_every_file_written(report):
    out, paths = report
    for name in ("results.json", "slices.csv", "report.md", "report.html"):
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


def test_html_images_valid(report):
    out, _ = report
    assert_report_html_valid(out, FIGURES)


def test_html_in_a_headless_browser(report, tmp_path):
    """Chromium loads report.html and every image decodes (naturalWidth > 0)."""
    exe = browser()
    if exe is None:
        pytest.skip("no chromium on this machine (Debian: apt-get install chromium)")
    out, _ = report
    probe = tmp_path / "report.html"
    probe.write_text((out / "report.html").read_text().replace(
        "</body>", "<script>window.addEventListener('load', () => document.body.setAttribute("
        "'data-widths', Array.from(document.images, i => i.naturalWidth).join(',')));"
        "</script></body>"))
    dom = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu",
                          "--virtual-time-budget=10000", "--dump-dom", probe.as_uri()],
                         capture_output=True, text=True, timeout=120, check=False).stdout
    widths = re.search(r'data-widths="([0-9,]*)"', dom)
    assert widths, dom[-500:]
    assert [int(w) > 0 for w in widths.group(1).split(",")] == [True] * len(FIGURES)


def test_results_json_keys(report):
    out, _ = report
    results = json.loads((out / "results.json").read_text())
    for key in RESULTS_KEYS:
        assert is_finite_number(results[key]), key
    assert_config_and_version(results)
    assert results["wall_time_s"] > 0
    assert results["youngs_modulus_si"] == results["si"]["youngs_modulus_N_per_m"]
    assert (out / "slices.csv").read_text().splitlines()[0].startswith("y_centre_dmax,")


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


def test_regenerated_from_the_run_file_reusing_the_analysis(report, reference, tmp_path,
                                                           monkeypatch):
    """From a saved run: the report in under 30 s, the run file untouched; written again
    there, the stored analysis is reused (no analyse call) and the figures are the same
    bytes; other options or another run file analyse again."""
    out, _ = report
    run = tmp_path / "run.h5"
    shutil.copyfile(reference.path, run)
    digest = hashlib.sha256(run.read_bytes()).hexdigest()
    t0 = time.perf_counter()
    write_report(run, tmp_path / "r", SMALL)
    assert time.perf_counter() - t0 < 30
    assert hashlib.sha256(run.read_bytes()).hexdigest() == digest
    first = json.loads((tmp_path / "r" / "results.json").read_text())
    assert first["source"] == {"run_file": "run.h5", "sha256": digest}

    def no_analysis(*args, **kwargs):
        raise AssertionError("analysed again")

    monkeypatch.setattr(report_mod, "analyse", no_analysis)
    write_report(run, tmp_path / "r", SMALL)
    assert json.loads((tmp_path / "r" / "results.json").read_text()) == first
    for name in FIGURES:
        for ext in ("png", "pdf"):
            assert (tmp_path / "r" / "figures" / f"{name}.{ext}").read_bytes() == \
                (out / "figures" / f"{name}.{ext}").read_bytes(), f"{name}.{ext}"
    with pytest.raises(AssertionError, match="analysed again"):
        write_report(run, tmp_path / "r", Options(0.8, 0.8, 0.8))
    with open(run, "r+b") as fh:      # another run file: same name, other bytes
        fh.seek(0, 2)
        fh.write(b"\0")
    with pytest.raises(AssertionError, match="analysed again"):
        write_report(run, tmp_path / "r", SMALL)


def test_voronoi_panel_draws_every_cell(reference):
    """Fig. 1's cells are exact: one per disk, areas equal to the tessellation's, base
    cells on y = 0, surface cells up to the top line; all of them drawn."""
    st = reference.stages["before"]
    before = Frame.from_state(st.state, float(st.attrs["gravity"]))
    tess = Tessellation.from_frame(before)
    cells = voronoi_cells(tess)
    assert len(cells) == tess.n
    area = np.array([0.5 * np.sum(c[:, 0] * np.roll(c[:, 1], -1)
                                  - np.roll(c[:, 0], -1) * c[:, 1]) for c in cells])
    np.testing.assert_allclose(area, tess.area, rtol=1e-9)
    low = np.array([c[:, 1].min() for c in cells])
    high = np.array([c[:, 1].max() for c in cells])
    assert tess.base.any() and tess.surface.any()
    np.testing.assert_allclose(low[tess.base], 0.0, atol=1e-12)
    assert np.all(low[~tess.base] > 1e-6)
    np.testing.assert_allclose(high[tess.surface], tess.top, rtol=1e-12)
    assert np.all(high[~tess.surface] < tess.top - 1e-6)
    fig = fig_pile(before, tess)
    kinds = fig.axes[1].patches[:3]       # one compound path of closed polygons per kind
    closed = [int(np.sum(p.get_path().codes == MplPath.CLOSEPOLY)) for p in kinds]
    assert closed == [3 * int(m.sum())
                      for m in (tess.interior, tess.base & ~tess.surface, tess.surface)]
    assert sum(closed) == 3 * tess.n
    # the Delaunay edges: every triangle's three edges at three shifts, one NaN-broken line
    edges = next(ln for ln in fig.axes[1].lines if ln.get_label() == "Delaunay edges")
    assert np.isnan(edges.get_xdata()).sum() == 9 * len(tess.tri)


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


def test_density_figure_draws_the_slice_deviations(report):
    """Fig. 9's right panel: per interior slice, 100 (ratio - 1) of the cell and the
    coarse-grained dsigma22 against the weight above, and of the weight above against the
    uniform continuum, as in slices.csv."""
    from diskpile.report.figures import fig_density

    out, _ = report
    results = json.loads((out / "results.json").read_text())
    rows = results["slices"]
    inner = [r for r in rows if r["interior"]]
    fig = fig_density(results, rows)
    lines = fig.axes[1].get_lines()
    for line, (key, ref) in zip(lines, (("dsigma22", "dsigma22_weight"),
                                        ("dsigma22_cg", "dsigma22_weight"),
                                        ("dsigma22_weight", "dsigma22_continuum"))):
        want = [100 * (r[key] / r[ref] - 1) for r in inner]
        np.testing.assert_allclose(line.get_ydata(), want, rtol=1e-12)
    # the coarse-grained slabs carry the weight above in every interior slice
    assert np.all(np.abs(lines[1].get_ydata()) < 2)


def test_values_are_printed_with_their_error():
    from diskpile.report.page import value_error

    assert value_error(8812.0, 612.0) == "8.8e3 +- 0.6e3"
    assert value_error(0.412, 0.043) == "0.41 +- 0.04"
    assert value_error(0.99, 0.031) == "0.99 +- 0.03"
    assert value_error(0.5, 0.15) == "0.50 +- 0.15"       # a leading 1: two digits
    assert value_error(12345.0, 1500.0) == "1.23e4 +- 0.15e4"
    assert value_error(-7.2e-6, 1.4e-6) == "-7.2e-6 +- 1.4e-6"
    assert value_error(5.0, None) == "5" and value_error(5.0, float("nan")) == "5"
    assert value_error(float("nan"), 1.0) == "nan"


def test_the_report_prints_the_primary_estimate_with_its_error(tmp_path, reference):
    from diskpile.report.page import value_error

    paths = write_report(reference.path, tmp_path, Options(0.75, 0.75, 0.75))
    r = json.loads(paths["results"].read_text())
    md = paths["markdown"].read_text()
    want = value_error(r["youngs_modulus"], r["youngs_modulus_err"])
    assert f"E' = (1 - nu^2) C22 = {want}" in md
    assert f"| {want} |" in md
    assert "jackknife over 2 columns" in md
