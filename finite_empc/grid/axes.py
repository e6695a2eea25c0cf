"""Axes and tensor-product grids: :func:`uniform_axis`, :func:`graded_axis`, :class:`Grid`.

A :class:`Grid` is a tensor product of sorted 1-D axes; its points are
numbered in C order (last axis fastest). See :mod:`finite_empc.grid`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["uniform_axis", "graded_axis", "Grid"]


def _merge(points, extra, tol):
    pts = np.concatenate([np.asarray(points, dtype=float), np.asarray(extra, dtype=float).ravel()])
    pts = np.sort(pts)
    if len(pts) > 1:
        keep = np.concatenate([[True], np.diff(pts) > tol])
        pts = pts[keep]
    return pts


def uniform_axis(lo: float, hi: float, *, spacing: float | None = None, num: int | None = None,
                 align: float | None = None, extra=(), include_ends: bool = False) -> np.ndarray:
    """A uniform 1-D axis in ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : float
        Interval, ``lo < hi``.
    spacing : float, optional
        Distance between neighbouring points.
    num : int, optional
        Number of points (``spacing = (hi - lo)/(num - 1)``); give exactly one of
        ``spacing`` and ``num``.
    align : float, optional
        A point that must lie exactly on the axis: points are
        ``align + k spacing`` in ``[lo, hi]``. Default: start at ``lo``.
    extra : sequence of float
        Extra points (inside ``[lo, hi]``) merged in; points closer than
        ``1e-9 spacing`` to another count once.
    include_ends : bool
        Also add ``lo`` and ``hi`` (same as ``extra=(lo, hi)``).

    Returns
    -------
    ndarray
        Sorted points.

    Raises
    ------
    ValueError
        Empty interval, both or none of ``spacing``/``num``, non-positive
        spacing, ``align`` or an extra point outside ``[lo, hi]``.

    Examples
    --------
    >>> uniform_axis(0.0, 1.0, num=3)
    array([0. , 0.5, 1. ])
    >>> uniform_axis(-1.0, 1.0, spacing=0.5, align=0.1, include_ends=True)
    array([-1. , -0.9, -0.4,  0.1,  0.6,  1. ])
    """
    lo, hi = float(lo), float(hi)
    if not lo < hi:
        raise ValueError(f"axis interval [{lo}, {hi}]: expected lo < hi")
    if (spacing is None) == (num is None):
        raise ValueError("uniform_axis: give exactly one of spacing= and num=")
    if num is not None:
        if int(num) != num or num < 2:
            raise ValueError(f"num={num!r}: expected an int >= 2")
        spacing = (hi - lo) / (int(num) - 1)
    spacing = float(spacing)
    if not spacing > 0 or not np.isfinite(spacing):
        raise ValueError(f"spacing={spacing!r}: expected a finite number > 0")
    a = lo if align is None else float(align)
    tol = 1e-9 * spacing
    if not lo - tol <= a <= hi + tol:
        raise ValueError(f"align={align!r} is outside the axis interval [{lo}, {hi}]")
    k_lo = int(np.ceil((lo - a) / spacing - 1e-9))
    k_hi = int(np.floor((hi - a) / spacing + 1e-9))
    pts = a + spacing * np.arange(k_lo, k_hi + 1)
    pts = np.clip(pts, lo, hi)
    extra = list(np.asarray(extra, dtype=float).ravel())
    if include_ends:
        extra += [lo, hi]
    for e in extra:
        if not lo - tol <= e <= hi + tol:
            raise ValueError(f"extra point {e!r} is outside the axis interval [{lo}, {hi}]")
    return _merge(pts, extra, tol)


def graded_axis(lo: float, hi: float, center: float, *, first_step: float, ratio: float,
                extra=()) -> np.ndarray:
    """A 1-D axis with geometric spacing around ``center``, plus ``lo`` and ``hi``.

    The points are ``center +- first_step (ratio**k - 1)/(ratio - 1)``,
    ``k = 0, 1, ...``, inside ``[lo, hi]``: the steps grow by ``ratio`` away from
    the centre, so the relative resolution ``(ratio - 1)`` is the same at every
    distance from the centre.

    Raises
    ------
    ValueError
        ``center`` outside ``[lo, hi]``, ``first_step <= 0`` or ``ratio < 1``.

    Examples
    --------
    >>> graded_axis(0.0, 10.0, 2.0, first_step=1.0, ratio=2.0)
    array([ 0.,  1.,  2.,  3.,  5.,  9., 10.])
    """
    lo, hi, center = float(lo), float(hi), float(center)
    if not lo <= center <= hi:
        raise ValueError(f"center={center!r} is outside the axis interval [{lo}, {hi}]")
    if not first_step > 0:
        raise ValueError(f"first_step={first_step!r}: expected > 0")
    if not ratio >= 1:
        raise ValueError(f"ratio={ratio!r}: expected >= 1")
    span = max(hi - center, center - lo)
    if ratio == 1:
        k = np.arange(0, int(np.ceil(span / first_step)) + 1)
        offsets = first_step * k
    else:
        kmax = int(np.ceil(np.log1p(span * (ratio - 1) / first_step) / np.log(ratio))) + 1
        offsets = first_step * np.expm1(np.arange(kmax + 1) * np.log(ratio)) / (ratio - 1)
    pts = np.concatenate([center - offsets[::-1], center + offsets[1:]])
    pts = pts[(pts >= lo) & (pts <= hi)]
    return _merge(pts, [lo, hi, *np.asarray(extra, dtype=float).ravel()], 1e-15 * max(1.0, abs(center)))


@dataclass(frozen=True, eq=False)
class Grid:
    """A tensor-product grid: the points ``(a_0[i_0], ..., a_{d-1}[i_{d-1}])``.

    Points are numbered in C order (last axis fastest): flat index
    ``ravel_multi_index(i, shape)``.

    Attributes
    ----------
    axes : tuple of ndarray
        Sorted, strictly increasing 1-D axes.

    Examples
    --------
    >>> g = Grid.from_axes([0.0, 1.0], [0.0, 0.5, 1.0])
    >>> g.shape, g.size
    ((2, 3), 6)
    >>> g.points()[4]
    array([1. , 0.5])
    >>> int(g.nearest([0.9, 0.3]))
    4
    """

    axes: tuple

    @classmethod
    def from_axes(cls, *axes) -> "Grid":
        """Build a grid from 1-D axes (each sorted and strictly increasing).

        Raises
        ------
        ValueError
            An empty, non-1-D, non-finite or not strictly increasing axis.
        """
        out = []
        for j, a in enumerate(axes):
            a = np.asarray(a, dtype=float)
            if a.ndim != 1 or len(a) == 0:
                raise ValueError(f"axis {j}: expected a non-empty 1-D array, got shape {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"axis {j}: contains a non-finite value")
            if np.any(np.diff(a) <= 0):
                raise ValueError(f"axis {j}: expected strictly increasing points")
            a = a.copy()
            a.setflags(write=False)
            out.append(a)
        if not out:
            raise ValueError("a grid needs at least one axis")
        return cls(tuple(out))

    @property
    def dim(self) -> int:
        return len(self.axes)

    @property
    def shape(self) -> tuple:
        return tuple(len(a) for a in self.axes)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def points(self, flat=None) -> np.ndarray:
        """Coordinates of grid points (all, or those with the given flat indices), shape ``(n, dim)``."""
        flat = np.arange(self.size) if flat is None else np.asarray(flat)
        idx = np.unravel_index(flat, self.shape)
        return np.stack([a[i] for a, i in zip(self.axes, idx)], axis=-1)

    def nearest(self, points) -> np.ndarray:
        """Flat index of the grid point nearest to each point (per axis; ties go to the lower point).

        Nearest per axis is nearest in every ``p``-norm on a tensor grid.
        """
        p = np.asarray(points, dtype=float)
        single = p.ndim == 1
        p = np.atleast_2d(p)
        if p.shape[-1] != self.dim:
            raise ValueError(f"point of dimension {p.shape[-1]}: expected dimension {self.dim}")
        idx = [_nearest_on_axis(a, p[:, j]) for j, a in enumerate(self.axes)]
        flat = np.ravel_multi_index(idx, self.shape)
        return flat[0] if single else flat


def _nearest_on_axis(axis: np.ndarray, v: np.ndarray) -> np.ndarray:
    j = np.clip(np.searchsorted(axis, v), 1, max(len(axis) - 1, 1))
    if len(axis) == 1:
        return np.zeros(len(v), dtype=np.intp)
    left = axis[j - 1]
    right = axis[j]
    return np.where(v - left <= right - v, j - 1, j)
