"""Horizontal slices: area-weighted averages of per-disk fields versus height, and
straight-line fits with standard errors.

A disk belongs to the slice that contains its centre. Slices have width ``width`` [m]
(the paper: 1.5 D_max) and start at y = 0.

Room: slice profiles and line fits. Imports nothing of diskpile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Profile:
    """Slice averages of a per-disk field.

    Attributes:
        centre: (S,) slice centres [m]; mean_y: (S,) area-weighted mean disk height [m].
        value: (S, ...) area-weighted slice means of the field.
        count: (S,) disks per slice.
        area: (S,) summed cell area per slice [m^2].
    """

    centre: np.ndarray
    mean_y: np.ndarray
    value: np.ndarray
    count: np.ndarray
    area: np.ndarray


def slices(y: np.ndarray, field: np.ndarray, weights: np.ndarray, width: float) -> Profile:
    """Area-weighted slice means of ``field`` (N, ...) at heights ``y`` (N,) [m], weights
    ``weights`` (N,) [m^2]; empty slices are dropped."""
    y = np.asarray(y)
    w = np.asarray(weights, dtype=float)
    k = np.floor(y / width).astype(int)
    ids, inv = np.unique(k, return_inverse=True)
    area = np.bincount(inv, weights=w)
    count = np.bincount(inv)
    flat = np.asarray(field, dtype=float).reshape(len(y), -1)
    sums = np.stack([np.bincount(inv, weights=w * flat[:, c]) for c in range(flat.shape[1])],
                    axis=1)
    value = (sums / area[:, None]).reshape((len(ids),) + np.shape(field)[1:])
    return Profile(centre=(ids + 0.5) * width, mean_y=np.bincount(inv, weights=w * y) / area,
                   value=value, count=count, area=area)


@dataclass(frozen=True)
class LineFit:
    """Least-squares line value = slope * x + intercept.

    Attributes:
        slope, intercept: the coefficients; slope_err, intercept_err: their standard
            errors (from the residual scatter, n - 2 degrees of freedom); n: points used.
    """

    slope: float
    intercept: float
    slope_err: float
    intercept_err: float
    n: int


def fit_line(x: np.ndarray, value: np.ndarray) -> LineFit:
    """Ordinary least-squares line through the points (x, value) (at least 3)."""
    x = np.asarray(x, dtype=float)
    v = np.asarray(value, dtype=float)
    n = len(x)
    if n < 3:
        raise ValueError(f"a line fit with errors needs at least 3 points, got {n}")
    xm = x.mean()
    sxx = np.sum((x - xm) ** 2)
    slope = np.sum((x - xm) * (v - v.mean())) / sxx
    intercept = v.mean() - slope * xm
    s2 = np.sum((v - slope * x - intercept) ** 2) / (n - 2)
    return LineFit(slope=float(slope), intercept=float(intercept),
                   slope_err=float(np.sqrt(s2 / sxx)),
                   intercept_err=float(np.sqrt(s2 * (1 / n + xm**2 / sxx))), n=n)
