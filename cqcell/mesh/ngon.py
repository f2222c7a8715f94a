"""An n-sided patch as n structured quads: split from a centre point to the midpoints of its sides.

Quad k stands on corner k. It is bounded by the second half of side k - 1
(b_{k-1}), the first half of side k (a_k) and the spokes from the centre to
the two midpoints (s_{k-1}, s_k). Opposite sides of a structured quad need
equal counts, so a_k = s_{k-1} and b_{k-1} = s_k, and side k gets
s_{k-1} + s_{k+1} segments: the interval assignment chooses them together
with the rest of the surface.
"""

from __future__ import annotations

import numpy as np

from .coons import coons_grid, grid_quads
from .intervals import Layout, assign_intervals


def resample(polyline: np.ndarray, segments: int) -> np.ndarray:
    """(segments + 1, d) float: points at equal arc length along a polyline (p, d), ends kept."""
    polyline = np.asarray(polyline, float)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))]
    at = np.linspace(0.0, s[-1], segments + 1)
    out = np.stack([np.interp(at, s, polyline[:, d]) for d in range(polyline.shape[1])], axis=1)
    out[0], out[-1] = polyline[0], polyline[-1]
    return out


def _length(polyline: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())


def split_at(polyline: np.ndarray, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """The polyline cut at ``fraction`` of its arc length: (first part, second part), sharing the cut point."""
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))]
    at = fraction * s[-1]
    k = int(np.clip(np.searchsorted(s, at), 1, len(s) - 1))
    w = (at - s[k - 1]) / max(s[k] - s[k - 1], 1e-300)
    cut = polyline[k - 1] + w * (polyline[k] - polyline[k - 1])
    return np.vstack([polyline[:k], cut]), np.vstack([cut, polyline[k:]])


def ngon_layout(side_lengths: np.ndarray, spoke_lengths: np.ndarray) -> Layout:
    """The interval layout of an n-gon split: curves a_0..a_{n-1}, b_0..b_{n-1}, s_0..s_{n-1}.

    Parameters
    ----------
    side_lengths : (n,) float
        Side k runs from corner k to corner k + 1; each half is half of it.
    spoke_lengths : (n,) float
        Centre to the midpoint of side k.
    """
    n = len(side_lengths)
    half = 0.5 * np.asarray(side_lengths, float)
    a, b, s = np.arange(n), n + np.arange(n), 2 * n + np.arange(n)
    equal = []
    for k in range(n):
        equal.append(([int(a[k])], [int(s[k - 1])]))
        equal.append(([int(b[k - 1])], [int(s[k])]))
    return Layout(lengths=np.r_[half, half, np.asarray(spoke_lengths, float)], equal=equal)


def split_ngon(sides: list[np.ndarray], cell_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Mesh an n-sided region (n >= 3) as n structured quad patches.

    Parameters
    ----------
    sides : list of (p_k, d) float
        Side k from corner k to corner k + 1, in order around the region
        (counter-clockwise for counter-clockwise quads).
    cell_size : float

    Returns
    -------
    points : (N, d) float
    quads : (Q, 4) int
        Counter-clockwise when the sides are; nodes on shared curves appear once.
    """
    n = len(sides)
    if n < 3:
        raise ValueError("an n-gon split needs at least three sides")
    sides = [np.asarray(x, float) for x in sides]
    corners = np.array([x[0] for x in sides])
    centre = corners.mean(axis=0)
    lengths = np.array([_length(x) for x in sides])
    mids_guess = np.array([split_at(x, 0.5)[0][-1] for x in sides])
    counts = assign_intervals(ngon_layout(lengths, np.linalg.norm(mids_guess - centre, axis=1)), cell_size)
    a, b, s = counts[:n], counts[n : 2 * n], counts[2 * n :]
    halves = [split_at(x, a[k] / (a[k] + b[k])) for k, x in enumerate(sides)]
    first = [resample(h[0], int(a[k])) for k, h in enumerate(halves)]
    second = [resample(h[1], int(b[k])) for k, h in enumerate(halves)]
    mids = [h[0][-1] for h in halves]
    spokes = [resample(np.array([centre, m]), int(s[k])) for k, m in enumerate(mids)]
    pts, quads, offset = [], [], 0
    for k in range(n):
        # Quad k: corner k at (0, 0), a_k along the bottom to mid k, spoke k back to the centre at (1, 1).
        bottom = first[k]
        right = spokes[k][::-1]
        left = second[k - 1][::-1]
        top = spokes[k - 1][::-1]
        grid = coons_grid(bottom, right, top, left)
        nn, mm = grid.shape[0] - 1, grid.shape[1] - 1
        pts.append(grid.reshape(-1, grid.shape[-1]))
        quads.append(grid_quads(nn, mm, offset))
        offset += (nn + 1) * (mm + 1)
    points = np.vstack(pts)
    quads = np.vstack(quads)
    return _weld(points, quads, 1e-9 * max(float(lengths.max()), 1e-300))


def _weld(points: np.ndarray, quads: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodes that patches share (their common curves) merged into one."""
    from ..geometry import cluster_points

    first, index = cluster_points(points, tol)
    return points[first], index[quads]
