"""The paper's figures for one run, drawn with matplotlib (Agg, no display).

Every function takes the *before* :class:`~diskpile.frame.Frame` and/or the output of
:func:`diskpile.analysis.analyse` and returns a :class:`matplotlib.figure.Figure`;
:func:`make_figures` draws them all and saves each as PNG (dpi 150) and PDF, atomically and
deterministically (no dates in the PDF, fixed hash salt).

Heights are in D_max, stresses in m g / l and moduli in the same unit (see
``results["units"]``); tension is positive.

Room: the paper's figures and the project's own, as PNG and PDF. Imports ``frame``,
``measure.tessellation``, ``results``, ``runfile``. Long because one function per figure,
sharing the style and the save.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection, LineCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import PathPatch  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

from ..frame import Frame  # noqa: E402
from ..measure.tessellation import Tessellation  # noqa: E402
from ..results import PAPER  # noqa: E402
from ..runfile import atomic_write_bytes  # noqa: E402

__all__ = ["FIGURES", "CAPTIONS", "PAPER_LINES", "PROFILE_FIGURES", "fig_contact_changes",
           "make_figures", "save", "voronoi_cells"]

DPI = 150
RC: dict                # (matplotlib's rc_context wants its keys' literal type)
RC = {"font.size": 11, "axes.labelsize": 12, "axes.titlesize": 12, "legend.fontsize": 9,
      "svg.hashsalt": "diskpile", "path.simplify": False}

#: the paper's numbers drawn as reference lines (Fig. 2 caption un-swapped, docs/errata.md#fig2):
#: those of :data:`diskpile.results.PAPER`, and the Fig. 8 caption's strain fluctuation
PAPER_LINES = {**{k: PAPER[k] for k in ("slope_dsigma22", "slope_dsigma11", "slope_dE22", "C22",
                                        "C12", "poisson_ratio", "youngs_modulus")},
               "strain_fluctuation_text": PAPER["strain_fluctuation"],
               "strain_fluctuation_caption": 0.74}

#: figure names in order, with their captions (used by the report)
CAPTIONS = {
    "fig1_pile": "Fig. 1. Left: the pile before unloading, disks coloured by diameter, in "
                 "the periodic box (dashed lines: the periodic edges x = 0 and x = W). "
                 "Right: its Voronoi tessellation as used in the analysis, every cell drawn "
                 "with its periodic images in x: interior cells (blue), cells closed by the "
                 "base line y = 0 (green; the mirror images below the base) and free-surface "
                 "cells closed by the top line through the top of the highest disk (orange, "
                 "dotted line; their areas depend on that choice), with the Delaunay edges "
                 "and the centres.",
    "fig1b_force_chains": "Fig. 1b. Force chains before unloading: each contact a line "
                          "between centres, width proportional to its normal force fn "
                          "(base contacts drawn down to the base).",
    "fig2_stress": "Fig. 2. Slice-averaged stress increments dsigma11' and dsigma22' "
                   "against height (filled: interior slices used in the fits; open: "
                   "excluded near the base and the top), with least-squares lines, the "
                   "continuum (hydrostatic) dsigma22' and the paper's slopes (dashed, "
                   "drawn through zero at the pile top; the caption's swap corrected).",
    "fig3_strain": "Fig. 3. Slice-averaged strain increment dE22 against height: the "
                   "Delaunay-gradient strain (primary) and the paper's printed per-disk "
                   "formula, with fits; the paper's slope -1.31e-5 is drawn (dashed) through "
                   "the midpoint of our fit.",
    "fig4_stress_strain": "Fig. 4. Stress increments against strain increment per interior "
                          "slice, with the least-squares slopes of stress on strain (solid, "
                          "the paper's Fig. 4 estimator, attenuated by the scatter of the "
                          "slice strain), the primary C22 and C12 from the ratio of the "
                          "height slopes (dotted) and the paper's slopes (dashed), both "
                          "drawn through the data centroid.",
    "fig5_contact_angles": "Fig. 5. Probability density of contact-normal angles on "
                           "[0, pi) before unloading (count and fn-weighted); the uniform "
                           "density 1/pi for reference.",
    "fig6_poisson": "Fig. 6. Poisson's ratio dsigma11/dsigma22 per slice against height, "
                    "with the measured value (ratio of the height slopes) and the "
                    "predictions.",
    "fig7_youngs": "Fig. 7. Young's modulus E' = (1 - nu^2) dsigma22'/dE22 per slice, "
                   "with the measured value (primary: ratio of the height slopes), the "
                   "mean of the slices' values (the paper's reading of its Fig. 7) and the "
                   "predictions.",
    "fig8_fluctuation": "Fig. 8. Strain fluctuation <|dE22 - <dE22>|> / |<dE22>| per "
                        "slice, with its interior mean and the paper's 65 % (text) and "
                        "74 % (Fig. 8 caption).",
    "fig9_density": "Fig. 9 (not in the paper). Left: area fraction per slice (disk area "
                    "over cell area) with the interior and the bulk values. Right: the "
                    "vertical stress increment per slice against the weight above it (the "
                    "hydrostatic solution with the pile's own density): the per-disk cell "
                    "slices and the coarse-grained slabs; and the weight above against the "
                    "uniform continuum rho_in dg (y - h) (rho_in the interior density, h the "
                    "height of a uniform layer of the pile's mass): what remains there is "
                    "the pile's density profile.",
}
FIGURES = tuple(CAPTIONS)
#: the figures drawn from the slice profiles and the fits alone (an ensemble's)
PROFILE_FIGURES = ("fig2_stress", "fig3_strain", "fig4_stress_strain", "fig6_poisson",
                   "fig7_youngs", "fig8_fluctuation", "fig9_density")


def save(fig: Figure, out_dir: Path, name: str) -> list[Path]:
    """Save ``fig`` as out_dir/name.png (dpi 150) and .pdf, each written atomically
    (:func:`diskpile.runfile.atomic_write_bytes`). The layout is made once, for the PNG,
    and the PDF keeps it (the layout engine is then off for ``fig``): the two files have
    the same axes positions, and the PDF is not laid out a second time (~30 % of its
    time for a plot of a few lines)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    meta = {"png": {"Software": f"matplotlib {matplotlib.__version__}"},
            "pdf": {"CreationDate": None, "ModDate": None,
                    "Producer": f"matplotlib {matplotlib.__version__}"}}
    for ext in ("png", "pdf"):
        buf = io.BytesIO()
        with matplotlib.rc_context(RC):
            fig.savefig(buf, format=ext, dpi=DPI, metadata=meta[ext])
        paths.append(atomic_write_bytes(out_dir / f"{name}.{ext}", buf.getvalue()))
        fig.set_layout_engine("none")
    return paths


def _figure(w=6.4, h=4.8) -> Figure:
    with matplotlib.rc_context(RC):
        return Figure(figsize=(w, h), layout="constrained")


def _ax(fig):
    with matplotlib.rc_context(RC):
        return fig.add_subplot()


def _rows(rows, key):
    y = np.array([r["y_mean_dmax"] for r in rows], float)
    v = np.array([r[key] for r in rows], float)
    inner = np.array([r["interior"] for r in rows], bool)
    return y, v, inner


def _std(rows, key, which=slice(None)):
    """The ensemble's std between piles of ``key`` per slice (rows[which]), None for the
    rows of one pile."""
    if f"{key}_std" not in rows[0]:
        return None
    return np.array([r[f"{key}_std"] for r in rows], float)[which]


def _points(ax, rows, key, color, label, marker="o"):
    """The slice values of ``key`` against height, interior slices filled, the others
    open; for ensemble rows (with ``key + "_std"``) joined by a line over a shaded
    +-1 std band."""
    y, v, inner = _rows(rows, key)
    std = _std(rows, key)
    if std is not None:
        ax.fill_between(y, v - std, v + std, color=color, alpha=0.2, lw=0)
        ax.plot(y, v, "-", color=color, lw=1.0)
        label = f"{label}, mean; band +-1 std"
    ax.plot(y[inner], v[inner], marker, color=color, label=label, ms=6, ls="none")
    if (~inner).any():
        ax.plot(y[~inner], v[~inner], marker, color=color, mfc="none", ms=6, ls="none")
    return y, v, inner


def _pm(value: float, std) -> str:
    """``value`` (and ``+- std`` where an ensemble gives one; rounding noise below 1e-9 of
    the value shown as 0), 4 and 2 digits."""
    if std is None:
        return f"{value:.4g}"
    return f"{value:.4g} +- {std if std > 1e-9 * abs(value) else 0:.2g}"


def _finish(ax, xlabel: str, ylabel: str, title: str, zero: str | None = None):
    """Axis labels, title and legend (and a thin line at zero of colour ``zero``)."""
    if zero is not None:
        ax.axhline(0, color=zero, lw=0.8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend()


def _hline(ax, value, label, color, ls="-", std=None):
    if value is not None and np.isfinite(value):
        ax.axhline(value, color=color, ls=ls, lw=1.3, label=f"{label}: {_pm(value, std)}")


def _ref(results: dict, key: str, label: str, color: str, ls: str):
    """A reference line (value, label, colour, linestyle, band) of results[key] (band: the
    ensemble's std ``key + "_std"``, else one pile's standard error ``key + "_err"``,
    else None)."""
    band = results.get(f"{key}_std")
    return results.get(key), label, color, ls, results.get(f"{key}_err") if band is None else band


def _limits(ax, values, pad=0.15):
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if v.size:
        lo, hi = v.min(), v.max()
        d = (hi - lo) or abs(hi) or 1.0
        ax.set_ylim(lo - pad * d, hi + pad * d)


# --- Fig. 1 ---------------------------------------------------------------------------------

def _circles(ax, pos, radius, width, color=None, cmap=None, norm=None):
    x = np.mod(pos[:, 0], width)
    offs, rr, cc = [], [], []
    for s in (-1, 0, 1):
        xs = x + s * width
        m = (xs + radius > 0) & (xs - radius < width)
        offs.append(np.stack([xs[m], pos[m, 1]], 1))
        rr.append(radius[m])
        cc.append(2e3 * radius[m])   # diameter in mm
    offs, rr, cc = np.concatenate(offs), np.concatenate(rr), np.concatenate(cc)
    col = EllipseCollection(2 * rr, 2 * rr, np.zeros_like(rr), units="xy", offsets=offs,
                            offset_transform=ax.transData, edgecolors="k", linewidths=0.3)
    if color is None:
        col.set_array(cc)
        col.set_cmap(cmap)
        col.set_norm(norm)
    else:
        col.set_facecolor(color)
    ax.add_collection(col, autolim=False)     # every caller sets the limits (_box)
    return col


def _box(ax, width, top):
    ax.axvline(0, color="0.3", ls="--", lw=0.8)
    ax.axvline(width, color="0.3", ls="--", lw=0.8)
    ax.axhline(0, color="k", lw=1.5)
    ax.set_xlim(0, width)
    ax.set_ylim(0, top)
    ax.set_aspect("equal")


def _clip(poly: list, nx: float, ny: float, offset: float) -> list:
    """The part of the convex polygon ``poly`` (a list of (x, y) vertices) where
    ``nx x + ny y <= offset``, in plain floats (NumPy's per-vertex calls made the 2,900
    clips of a 495-disk pile ~0.15 s)."""
    d = [x * nx + y * ny - offset for x, y in poly]
    out = []
    for a, b, da, db in zip(poly, poly[1:] + poly[:1], d, d[1:] + d[:1]):
        if da <= 0:
            out.append(a)
        if da * db < 0:
            t = da / (da - db)
            out.append((a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t))
    return out


def voronoi_cells(tess: Tessellation) -> list[np.ndarray]:
    """Exact Voronoi polygons of every cell, (k, 2) vertices [m] around tess.pos[disk]
    (unwrapped x), counter-clockwise, in disk order.

    Each cell is the strip 0 <= y <= tess.top cut by the perpendicular bisector of each of
    its Voronoi neighbours (periodic images included). The tessellation closes the pile
    with mirror images about the base line and the top line, whose bisectors with a disk
    are those lines themselves (and a mirror of another disk is never nearer than that
    disk), so base cells end on y = 0 and surface cells on y = tess.top, as in the
    analysis; their areas equal ``tess.area``.
    """
    ends = np.concatenate([tess.pairs[:, 0], tess.pairs[:, 1]])
    branch = np.concatenate([tess.branch, -tess.branch])
    order = np.argsort(ends, kind="stable")
    first = np.searchsorted(ends[order], np.arange(len(tess.pos) + 1))
    far = tess.width + tess.top
    top = float(tess.top)
    cells = []
    for i, (x, y) in enumerate(tess.pos.tolist()):
        poly = [(x - far, 0.0), (x + far, 0.0), (x + far, top), (x - far, top)]
        for k in order[first[i]:first[i + 1]]:
            bx, by = branch[k].tolist()
            poly = _clip(poly, bx, by, bx * x + by * y + 0.5 * (bx * bx + by * by))
        cells.append(np.array(poly))
    return cells


def _closed_path(polys: list[np.ndarray]) -> MplPath:
    """One matplotlib path of the closed polygons ``polys`` (each (k, 2))."""
    return MplPath.make_compound_path(*[MplPath(np.vstack([p, p[:1]]), closed=True)
                                        for p in polys])


def fig_pile(frame: Frame, tess: Tessellation | None = None) -> Figure:
    """Fig. 1: the pile beside its tessellation."""
    tess = tess or Tessellation.from_frame(frame)
    w = frame.width
    top = float(np.max(frame.pos[:, 1] + frame.radius)) * 1.03
    fig = _figure(12, 12 * top / (2 * w) + 1.2)
    with matplotlib.rc_context(RC):
        ax1, ax2 = fig.subplots(1, 2)
    d = 2 * frame.radius * 1e3
    norm = matplotlib.colors.Normalize(d.min() - 0.05, d.max() + 0.05) if np.ptp(d) > 0 \
        else matplotlib.colors.Normalize(d.min() - 0.5, d.max() + 0.5)
    col = _circles(ax1, frame.pos, frame.radius, w, cmap="coolwarm", norm=norm)
    _box(ax1, w, top)
    ax1.set_title(f"pile before unloading (N = {frame.n})")
    ax1.set_xlabel("x (m)")
    ax1.set_ylabel("y (m)")
    cb = fig.colorbar(col, ax=ax1, shrink=0.6, pad=0.01)
    cb.set_label("diameter (mm)")

    # tessellation: every cell, the boundary ones shaded apart
    x = np.mod(tess.pos[:, 0], w)
    shift = x - tess.pos[:, 0]
    cells = voronoi_cells(tess)
    kinds = (("interior cells", tess.interior, "#dde8f5"),
             ("base cells (closed by y = 0)", tess.base & ~tess.surface, "#e3f1dc"),
             ("free-surface cells (closed by the top line)", tess.surface, "#fbe3c8"))
    for label, which, face in kinds:     # each kind one compound path: one draw call
        polys = [cells[i] + np.array([shift[i] + s * w, 0.0])
                 for i in np.flatnonzero(which) for s in (-1, 0, 1)]
        # add_artist: the limits are set (_box), and add_patch's walk over the path's
        # segments for them took ~0.3 s of this figure
        ax2.add_artist(PathPatch(_closed_path(polys), facecolor=face, edgecolor="#1f4e8c",
                                 linewidth=0.6, label=f"{label} ({which.sum()})"))
    # every triangle's three edges at the three periodic shifts, vertex 0 in [0, W): one
    # line broken by NaNs (a collection of ~8,000 segments took the PDF backend ~0.5 s)
    tv = tess.tri_vertices.copy()                                      # (T, 3, 2)
    tv[:, :, 0] += shift[tess.tri[:, 0], None]
    tv = tv[None] + np.array([[-w, 0.0], [0.0, 0.0], [w, 0.0]])[:, None, None, :]
    # each edge: its start, its end, a NaN break; (3 shifts, T, 3 edges, 3 points, 2)
    edges = np.stack([tv, np.roll(tv, -1, axis=2), np.full_like(tv, np.nan)], axis=3)
    ax2.plot(*edges.reshape(-1, 2).T, color="0.55", lw=0.35, solid_capstyle="butt",
             label="Delaunay edges")
    ax2.plot(x, tess.pos[:, 1], ".", color="k", ms=2.5, label="centres")
    ax2.axhline(tess.top, color="#b35806", ls=":", lw=1.0, label="top closing line")
    _box(ax2, w, top)
    ax2.set_title(f"Voronoi tessellation ({tess.n} cells)")
    ax2.set_xlabel("x (m)")
    ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, frameon=False)
    return fig


def _segments(frame: Frame, mask=None) -> tuple[list[np.ndarray], np.ndarray]:
    """Line segments (centre to centre; base contacts down to the base) of the contacts
    in ``mask`` (all: None), drawn at the three periodic shifts; and each one's contact
    index."""
    w = frame.width
    sel = np.ones(len(frame.i), bool) if mask is None else np.asarray(mask, bool)
    x = np.mod(frame.pos[:, 0], w)
    p0 = np.stack([x[frame.i], frame.pos[frame.i, 1]], 1)
    br = frame.branch.copy()
    br[frame.base] *= 0.5     # base contacts: down to the base line
    p1 = p0 + br
    idx = np.flatnonzero(sel)
    segs = [np.stack([p0[k] + [s * w, 0.0], p1[k] + [s * w, 0.0]])
            for s in (-1, 0, 1) for k in idx]
    return segs, np.tile(idx, 3)


def fig_force_chains(frame: Frame) -> Figure:
    """Fig. 1b: contacts as lines, width proportional to fn."""
    w = frame.width
    top = float(np.max(frame.pos[:, 1] + frame.radius)) * 1.03
    fig = _figure(7, 7 * top / w + 1.0)
    ax = _ax(fig)
    _circles(ax, frame.pos, frame.radius, w, color="#eeeeee")
    fn = np.asarray(frame.fn, float)
    scale = 4.0 / fn.max() if fn.size and fn.max() > 0 else 0.0
    segs, which = _segments(frame)
    lw = np.maximum(fn[which] * scale, 0.05)
    ax.add_collection(LineCollection(segs, linewidths=lw, colors="#b2182b", capstyle="round"),
                      autolim=False)
    _box(ax, w, top)
    ax.set_title(f"force chains ({len(fn)} contacts; max fn = {fn.max() if fn.size else 0:.3g} N)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return fig


def fig_contact_changes(before: Frame, panels: list[tuple[str, dict]]) -> Figure:
    """Maps of the contacts an increment changed: per panel (title, {"opened", "sliding",
    "closed": each (a Frame, a mask over its contacts)}), the rest state's force network
    in grey (width ~ fn), opened contacts red, sliding (at the cap after it) green, closed
    (new) blue."""
    w = before.width
    top = float(np.max(before.pos[:, 1] + before.radius)) * 1.03
    fig = _figure(4.2 * len(panels), 4.2 * top / w + 0.9)
    fn = np.asarray(before.fn, float)
    scale = 2.0 / fn.max() if fn.size and fn.max() > 0 else 0.0
    for ax, (title, ch) in zip(np.atleast_1d(fig.subplots(1, len(panels))), panels):
        _circles(ax, before.pos, before.radius, w, color="#f4f4f4")
        segs, which = _segments(before)
        ax.add_collection(LineCollection(segs, linewidths=np.maximum(fn[which] * scale, 0.05),
                                         colors="0.6"), autolim=False)
        counts = []
        for key, color in (("opened", "#d7301f"), ("sliding", "#1a9850"),
                           ("closed", "#2166ac")):
            frame, mask = ch[key]
            if not np.any(mask):
                counts.append(f"{key} 0")
                continue
            segs, _ = _segments(frame, mask)
            ax.add_collection(LineCollection(segs, linewidths=2.0, colors=color,
                                             label=key), autolim=False)
            counts.append(f"{key} {len(segs) // 3}")
        _box(ax, w, top)
        ax.set_title(f"{title}\n{', '.join(counts)}", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    return fig


# --- Figs. 2-8 -------------------------------------------------------------------------------

def _fit_line(ax, fit, x, color, label, ls="-"):
    if fit and np.isfinite(fit.get("slope", np.nan)):
        xs = np.array([np.min(x), np.max(x)])
        ax.plot(xs, fit["intercept"] + fit["slope"] * xs, ls=ls, color=color, lw=1.5,
                label=f"{label}: slope {_pm(fit['slope'], fit.get('slope_std'))}")


def fig_stress(results: dict, rows: list) -> Figure:
    """Fig. 2: dsigma11' and dsigma22' against height with fits and references."""
    fig = _figure()
    ax = _ax(fig)
    h = results["pile_height_dmax"]
    fits = results["fits"]
    y22, _, inner = _points(ax, rows, "dsigma22", "C0", "dsigma22' (slices)")
    y11, _, _ = _points(ax, rows, "dsigma11", "C1", "dsigma11' (slices)", marker="s")
    if "dsigma22_cg" in rows[0]:      # slab quantities, at the slab centres
        yc = np.array([r["y_centre_dmax"] for r in rows], float)
        ax.plot(yc, [r["dsigma22_cg"] for r in rows], "x", color="C2", ms=6, ls="none",
                label="dsigma22' (coarse-grained slabs)")
        ax.plot(yc, [r["dsigma22_weight"] for r in rows], "-", color="C2", lw=0.8,
                alpha=0.7, label="weight above (the slabs' exact value at rest)")
    ys = np.linspace(0, h, 2)
    _fit_line(ax, fits["dsigma22"], y22[inner], "C0", "fit dsigma22'")
    _fit_line(ax, fits["dsigma11"], y11[inner], "C1", "fit dsigma11'")
    cont = results["slope_dsigma22_continuum"]
    ax.plot(ys, cont * (ys - h), ":", color="k", label=f"continuum dsigma22': slope "
            f"{_pm(cont, results.get('slope_dsigma22_continuum_std'))}")
    ax.plot(ys, PAPER_LINES["slope_dsigma22"] * (ys - h), "--", color="C0", alpha=0.6,
            label=f"paper dsigma22': slope {PAPER_LINES['slope_dsigma22']}")
    ax.plot(ys, PAPER_LINES["slope_dsigma11"] * (ys - h), "--", color="C1", alpha=0.6,
            label=f"paper dsigma11': slope {PAPER_LINES['slope_dsigma11']}")
    _finish(ax, "height y / D_max", "stress increment (m g / l)",
            "stress increments on unloading", zero="0.7")
    return fig


def fig_strain(results: dict, rows: list) -> Figure:
    """Fig. 3: dE22 against height (primary and the paper's formula)."""
    fig = _figure()
    ax = _ax(fig)
    fits = results["fits"]
    y, _, inner = _points(ax, rows, "dE22", "C0", "dE22 (Delaunay gradient)")
    _points(ax, rows, "dE22_paper_formula", "C2", "dE22 (paper's printed formula)", marker="^")
    _fit_line(ax, fits["dE22"], y[inner], "C0", "fit")
    _fit_line(ax, fits["dE22_paper_formula"], y[inner], "C2", "fit (paper formula)")
    if inner.any():
        ym = 0.5 * (y[inner].min() + y[inner].max())
        em = fits["dE22"]["intercept"] + fits["dE22"]["slope"] * ym
        xs = np.array([y[inner].min(), y[inner].max()])
        ax.plot(xs, em + PAPER_LINES["slope_dE22"] * (xs - ym), "--", color="k",
                label=f"paper: slope {PAPER_LINES['slope_dE22']:.3g}")
    ax.axhline(0, color="0.7", lw=0.8)
    ax.set_xlabel("height y / D_max")
    ax.set_ylabel("strain increment dE22 (-)")
    ax.set_title("vertical strain increment")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    ax.legend()
    return fig


def fig_stress_strain(results: dict, rows: list) -> Figure:
    """Fig. 4: dsigma' against dE22 with the slopes C22 and C12."""
    fig = _figure()
    ax = _ax(fig)
    fits = results["fits"]
    _, e, inner = _rows(rows, "dE22")
    _, s22, _ = _rows(rows, "dsigma22")
    _, s11, _ = _rows(rows, "dsigma11")
    ei = e[inner]
    for key, s, marker, c in (("dsigma22", s22, "o", "C0"), ("dsigma11", s11, "s", "C1")):
        ax.errorbar(ei, s[inner], xerr=_std(rows, "dE22", inner), yerr=_std(rows, key, inner),
                    fmt=marker, color=c, capsize=2, label=f"{key}' (interior slices)")
    if ei.size:
        _fit_line(ax, fits["C22"], ei, "C0", "Fig. 4 slope C22")
        _fit_line(ax, fits["C12"], ei, "C1", "Fig. 4 slope C12")
        xs = np.array([ei.min(), ei.max()])
        for key, s, c in (("C22", s22[inner], "C0"), ("C12", s11[inner], "C1")):
            if np.isfinite(results.get(key, np.nan)):
                ax.plot(xs, s.mean() + results[key] * (xs - ei.mean()), ":", color=c,
                        label=f"primary {key}: {results[key]:.3g}")
            ax.plot(xs, s.mean() + PAPER_LINES[key] * (xs - ei.mean()), "--", color=c,
                    alpha=0.6, label=f"paper {key}: {PAPER_LINES[key]:.3g}")
    ax.set_xlabel("strain increment dE22 (-)")
    ax.set_ylabel("stress increment (m g / l)")
    ax.set_title("stress against strain")
    ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 3))
    ax.legend()
    return fig


def fig_contact_angles(results: dict) -> Figure:
    """Fig. 5: contact-angle density on [0, pi)."""
    fig = _figure()
    ax = _ax(fig)
    for key, label, color in (("histogram", "contacts", "C0"),
                              ("histogram_force", "fn-weighted", "C3")):
        hst = results["structure"].get(key)
        if not hst:
            continue
        edges = np.asarray(hst["edges_rad"], float)
        dens = np.asarray(hst["density_per_rad"], float)
        ax.stairs(dens, edges, color=color, lw=1.6, label=f"{label} (n = {hst['n']})")
    ax.axhline(1 / np.pi, color="k", ls="--", lw=1, label="uniform 1/pi")
    ax.set_xlim(0, np.pi)
    ax.set_xticks(np.linspace(0, np.pi, 7),
                  ["0", "pi/6", "pi/3", "pi/2", "2pi/3", "5pi/6", "pi"])
    ax.set_xlabel("contact-normal angle theta (rad)")
    ax.set_ylabel("probability density (1/rad)")
    ax.set_title("contact-angle distribution")
    ax.legend()
    return fig


def _per_slice_with_lines(rows: list, key: str, lines: list, ylabel: str,
                          title: str) -> Figure:
    """A per-slice quantity against height with horizontal reference ``lines``
    [(value, label, colour, linestyle, std or None)]."""
    fig = _figure()
    ax = _ax(fig)
    _, v, inner = _points(ax, rows, key, "C0", "per slice")
    for value, label, c, ls, std in lines:
        _hline(ax, value, label, c, ls, std)
    _limits(ax, list(v[inner]) + [value for value, *_ in lines])
    ax.set_xlabel("height y / D_max")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    ax.legend()
    return fig


def fig_poisson(results: dict, rows: list) -> Figure:
    """Fig. 6: Poisson's ratio per slice with the measured value and the predictions."""
    lines = [_ref(results, "poisson_ratio", "measured (slope ratio)", "C0", "-"),
             _ref(results, "poisson_ratio_voigt", "Voigt", "C2", "--"),
             _ref(results, "poisson_ratio_uniform_stress", "uniform stress", "C4", "--"),
             _ref(results, "poisson_ratio_frozen_network", "frozen network", "C1", "-."),
             (PAPER_LINES["poisson_ratio"], "paper", "k", ":", None)]
    return _per_slice_with_lines(rows, "poisson_ratio", lines,
                                 "Poisson's ratio nu = dsigma11 / dsigma22 (-)",
                                 "Poisson's ratio")


def fig_youngs(results: dict, rows: list) -> Figure:
    """Fig. 7: Young's modulus per slice with the measured value and the predictions."""
    lines = [_ref(results, "youngs_modulus", "measured (slope ratio)", "C0", "-"),
             _ref(results, "youngs_modulus_slice_mean", "mean of the slices", "C0", ":"),
             _ref(results, "youngs_modulus_frozen_network", "frozen network", "C1", "-."),
             _ref(results, "youngs_modulus_voigt", "Voigt (correct)", "C2", "--"),
             _ref(results, "youngs_modulus_voigt_paper_formula", "Voigt (paper formula)",
                  "C4", "--"),
             (PAPER_LINES["youngs_modulus"], "paper", "k", ":", None)]
    return _per_slice_with_lines(rows, "youngs_modulus", lines,
                                 "Young's modulus E' (m g / l)", "Young's modulus")


def fig_fluctuation(results: dict, rows: list) -> Figure:
    """Fig. 8: strain fluctuation per slice."""
    fig = _figure()
    ax = _ax(fig)
    _, f, _ = _points(ax, rows, "strain_fluctuation", "C0", "per slice")
    _hline(ax, *_ref(results, "strain_fluctuation", "interior mean", "C0", "-"))
    _hline(ax, PAPER_LINES["strain_fluctuation_text"], "paper (text)", "k", ":")
    _hline(ax, PAPER_LINES["strain_fluctuation_caption"], "paper (Fig. 8 caption)", "0.4",
           "--")
    _limits(ax, list(f[np.isfinite(f)]) + [0.0, 0.74])
    ax.set_xlabel("height y / D_max")
    ax.set_ylabel("strain fluctuation |dE22 - <dE22>| / |<dE22>| (-)")
    ax.set_title("strain fluctuation")
    ax.legend()
    return fig


def fig_density(results: dict, rows: list) -> Figure:
    """Fig. 9: the density profile and the slice stress against the weight above."""
    fig = _figure(w=11.0)
    with matplotlib.rc_context(RC):
        left, right = fig.subplots(1, 2)
    _points(left, rows, "area_fraction", "C0", "area fraction per slice")
    _hline(left, *_ref(results, "area_fraction_interior", "interior", "C0", "-"))
    _hline(left, *_ref(results, "area_fraction", "bulk", "0.4", "--"))
    _finish(left, "height y / D_max", "area fraction (-)", "density profile")
    y = np.array([r["y_centre_dmax"] for r in rows], float)
    inner = np.array([r["interior"] for r in rows], bool)
    col = {k: np.array([r[k] for r in rows], float)
           for k in ("dsigma22", "dsigma22_cg", "dsigma22_weight", "dsigma22_continuum")}
    for key, ref, color, marker, label in (
            ("dsigma22", "dsigma22_weight", "C0", "o", "cell slices / weight above"),
            ("dsigma22_cg", "dsigma22_weight", "C2", "x", "coarse-grained / weight above"),
            ("dsigma22_weight", "dsigma22_continuum", "C3", "s",
             "weight above / uniform continuum")):
        dev = 100 * (col[key] / col[ref] - 1)
        right.plot(y[inner], dev[inner], marker, color=color, ls="-", lw=0.8, label=label)
    right.axhspan(-2, 2, color="0.9", zorder=0, label="+-2 %")
    _finish(right, "height y / D_max (interior slices)", "dsigma22 deviation (%)",
            "slice stress against the weight above", zero="0.6")
    return fig


def make_figures(before: Frame | None, results: dict, rows: list, out_dir,
                 names=FIGURES) -> dict[str, list[Path]]:
    """Draw the figures ``names`` (default Figs. 1-9) and save each as PNG and PDF in
    ``out_dir``; returns {name: [png, pdf]} in the order of ``names``.

    ``results`` and ``rows`` are one pile's :func:`~diskpile.analysis.analyse` output or
    an ensemble's means (:func:`diskpile.ensemble.mean_results` and
    :func:`diskpile.ensemble.binned_rows`, with the ``*_std`` entries drawn as bands and
    error bars), which draw :data:`PROFILE_FIGURES`; ``before`` (the pile's *before*
    frame) is needed by Fig. 1 only."""
    # before may be None only where Fig. 1 is not drawn (called lazily, by name)
    makers = {"fig1_pile": lambda: fig_pile(before),  # type: ignore[arg-type]
              "fig1b_force_chains": lambda: fig_force_chains(before),  # type: ignore[arg-type]
              "fig2_stress": lambda: fig_stress(results, rows),
              "fig3_strain": lambda: fig_strain(results, rows),
              "fig4_stress_strain": lambda: fig_stress_strain(results, rows),
              "fig5_contact_angles": lambda: fig_contact_angles(results),
              "fig6_poisson": lambda: fig_poisson(results, rows),
              "fig7_youngs": lambda: fig_youngs(results, rows),
              "fig8_fluctuation": lambda: fig_fluctuation(results, rows),
              "fig9_density": lambda: fig_density(results, rows)}
    out = {}
    for name in names:
        with matplotlib.rc_context(RC):
            fig = makers[name]()
        out[name] = save(fig, Path(out_dir), name)
    return out
