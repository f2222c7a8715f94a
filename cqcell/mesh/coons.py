"""Transfinite (Coons) fill of a four-sided patch: a structured grid from its four boundary polylines.

The interior follows the boundary's own spacing: each grid line blends the
arc-length parameters of the two sides it joins, then the bilinearly blended
Coons map places the node. On a rectangle with evenly spaced sides this is
the exact square grid.
"""

from __future__ import annotations

import numpy as np


def arc_parameter(side: np.ndarray) -> np.ndarray:
    """(k + 1,) float in [0, 1]: normalised arc length along a polyline (k + 1, d)."""
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(side, axis=0), axis=1))]
    return s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, len(side))


def coons_grid(bottom: np.ndarray, right: np.ndarray, top: np.ndarray, left: np.ndarray) -> np.ndarray:
    """Grid nodes of the patch bounded by four polylines.

    Parameters
    ----------
    bottom : (n + 1, d) float
        From corner 00 to corner 10.
    right : (m + 1, d) float
        From corner 10 to corner 11.
    top : (n + 1, d) float
        From corner 01 to corner 11.
    left : (m + 1, d) float
        From corner 00 to corner 01.

    Returns
    -------
    (n + 1, m + 1, d) float
        Node (i, j) is i steps along the bottom and j up the left side; the
        boundary rows and columns are the given polylines.
    """
    bottom, right, top, left = (np.asarray(x, float) for x in (bottom, right, top, left))
    n, m = len(bottom) - 1, len(left) - 1
    if len(top) != n + 1 or len(right) != m + 1:
        raise ValueError("opposite sides of a structured patch need the same number of nodes")
    for a, b, name in ((bottom[0], left[0], "00"), (bottom[-1], right[0], "10"), (top[0], left[-1], "01"), (top[-1], right[-1], "11")):
        if not np.allclose(a, b, atol=1e-9 * (1.0 + np.abs(a).max())):
            raise ValueError(f"the sides do not meet at corner {name}")
    sb, st = arc_parameter(bottom), arc_parameter(top)
    tl, tr = arc_parameter(left), arc_parameter(right)
    # Parameters of node (i, j): the i-th line runs from bottom[i] to top[i], the j-th from left[j] to right[j].
    # Their crossing solves s = sb + t (st - sb), t = tl + s (tr - tl).
    SB, ST = sb[:, None], st[:, None]
    TL, TR = tl[None, :], tr[None, :]
    denom = 1.0 - (ST - SB) * (TR - TL)
    s = (SB + TL * (ST - SB)) / denom
    t = (TL + SB * (TR - TL)) / denom
    s3, t3 = s[..., None], t[..., None]
    B, T = bottom[:, None, :], top[:, None, :]
    Lf, R = left[None, :, :], right[None, :, :]
    c00, c10, c01, c11 = bottom[0], bottom[-1], top[0], top[-1]
    ruled = (1 - t3) * B + t3 * T + (1 - s3) * Lf + s3 * R
    bilinear = (1 - s3) * (1 - t3) * c00 + s3 * (1 - t3) * c10 + (1 - s3) * t3 * c01 + s3 * t3 * c11
    grid = ruled - bilinear
    # The blend reproduces the boundary exactly; set it so that shared curves keep their very nodes.
    grid[:, 0], grid[:, -1], grid[0, :], grid[-1, :] = bottom, top, left, right
    return grid


def grid_quads(n: int, m: int, first: int = 0) -> np.ndarray:
    """(n m, 4) int: quads of an (n + 1) x (m + 1) node grid numbered ``first + i (m + 1) + j``, counter-clockwise."""
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    k = first + i * (m + 1) + j
    return np.stack([k, k + (m + 1), k + (m + 2), k + 1], axis=-1).reshape(-1, 4)


def numbered_patch(placed: np.ndarray, bottom, right, top, left, first: int) -> tuple[np.ndarray, np.ndarray, int]:
    """One patch of a multi-patch fill whose sides are node numbers into ``placed`` (k, d).

    Parameters
    ----------
    placed : (k, d) float
        Every node placed so far; the sides' numbers index it.
    bottom, right, top, left : (n + 1,), (m + 1,), (n + 1,), (m + 1,) int
        As in :func:`coons_grid`.
    first : int
        Number of the patch's first inner node.

    Returns
    -------
    inner : ((n - 1)(m - 1), d) float
        The inner nodes, numbered ``first`` on in grid order.
    quads : (n m, 4) int
    next : int
        The next free number.
    """
    grid = coons_grid(placed[bottom], placed[right], placed[top], placed[left])
    number = np.full(grid.shape[:2], -1, dtype=np.int64)
    number[:, 0], number[-1, :], number[:, -1], number[0, :] = bottom, right, top, left
    inner = grid[1:-1, 1:-1].reshape(-1, grid.shape[2])
    number[1:-1, 1:-1] = first + np.arange(len(inner)).reshape(grid.shape[0] - 2, grid.shape[1] - 2)
    return inner, number.reshape(-1)[grid_quads(grid.shape[0] - 1, grid.shape[1] - 1)], first + len(inner)
