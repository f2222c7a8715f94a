"""Vertices that are distinct in memory but one in an STL file.

STL and 3MF readers join vertices whose float32 coordinates are equal. Two
sheets of a manifold3d union that touch (coplanar faces of a skin and the
lattice's space, meeting along a line) keep separate vertex copies there, so
the mesh is closed in memory; in the file the copies become one vertex and
the edges along the contact are used four times. admesh then counts two
parts and reverses half the facets. Here such copies are found, and moved a
hair apart into their own sheets.
"""

from __future__ import annotations

import numpy as np

from ..geometry import gather, row_norms

#: How far a copy moves into its own sheet: this fraction of its shortest edge, and at most TWIN_STEP of the strut length.
TWIN_EDGE_FRACTION = 0.25
TWIN_STEP = 2.5e-5


def float32_twins(vertices: np.ndarray) -> np.ndarray:
    """For each vertex, the first vertex with the same float32 position: what a reader of the file sees.

    Parameters
    ----------
    vertices : (n, 3) float

    Returns
    -------
    (n,) int64
        Equal to ``arange(n)`` where no two vertices share a float32 position.
    """
    v32 = np.ascontiguousarray(vertices, dtype=np.float32) + np.float32(0.0)  # -0.0 becomes 0.0, as it compares
    n = len(v32)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    # One sort of a 64-bit hash of the coordinates' bits (3x faster than a lexsort of the three columns); equal
    # positions hash alike, so they end up side by side, and rows are compared in full to split the groups.
    bits = v32.view(np.uint32).astype(np.uint64)
    key = bits[:, 0] * np.uint64(0x9E3779B97F4A7C15) ^ bits[:, 1] * np.uint64(0xC2B2AE3D27D4EB4F) ^ bits[:, 2]
    order = np.argsort(key, kind="stable")
    s = v32[order]
    new = np.ones(n, dtype=bool)
    new[1:] = np.any(s[1:] != s[:-1], axis=1)
    group = np.cumsum(new) - 1
    # Each group's representative is its smallest index, whatever the sort's order within the group.
    smallest = np.full(int(group[-1]) + 1, n, dtype=np.int64)
    np.minimum.at(smallest, group, order)
    rep = np.empty(n, dtype=np.int64)
    rep[order] = smallest[group]
    return rep


def separate_twins(vertices: np.ndarray, faces: np.ndarray, length: float) -> tuple[np.ndarray, int]:
    """Move vertices that share a float32 position with another into their own faces, until none does.

    Each copy moves towards the centroid of its own faces' corners, by a
    quarter of its shortest edge and at most ``TWIN_STEP * length``; for
    sheets that touch, that parts them without crossing.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (f, 3) int
    length : float
        The strut length, which scales the step.

    Returns
    -------
    vertices : (n, 3) float
        A copy where any vertex moved.
    moved : int
        How many vertices moved.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    total = 0
    for _ in range(4):
        rep = float32_twins(v)
        shared = np.bincount(rep, minlength=len(v)) > 1
        members = np.flatnonzero(shared[rep])
        if not len(members):
            break
        if total == 0:
            v = v.copy()
        near = np.zeros(len(v), dtype=bool)
        near[members] = True
        fi = np.flatnonzero(near[f].any(axis=1))
        sub = f[fi]
        corners = [gather(v, sub[:, k]) for k in range(3)]
        centroid = sum(corners) / 3.0
        edge = np.stack([row_norms(corners[(k + 1) % 3] - corners[k]) for k in range(3)], axis=1)
        # Per vertex: the mean centroid of its faces and its shortest edge.
        target = np.zeros((len(v), 3))
        count = np.zeros(len(v))
        shortest = np.full(len(v), np.inf)
        for k in range(3):
            np.add.at(target, sub[:, k], centroid)
            np.add.at(count, sub[:, k], 1.0)
            np.minimum.at(shortest, sub[:, k], np.minimum(edge[:, k], edge[:, (k + 2) % 3]))
        d = target[members] / count[members, None] - v[members]
        norm = row_norms(d)
        ok = norm > 0
        step = np.minimum(TWIN_EDGE_FRACTION * shortest[members], TWIN_STEP * length)[ok]
        v[members[ok]] += d[ok] * (step / norm[ok])[:, None]
        total += int(ok.sum())
    return v, total
