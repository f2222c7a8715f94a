"""Mesh quality measures of thesis §4.1 (eqs 4-1..4-6), conformity and coverage."""

from __future__ import annotations

import numpy as np


def polygon_areas(points: np.ndarray, polygons: np.ndarray) -> np.ndarray:
    """(p,) float: signed (shoelace) areas of polygons (p, k) int over 2-D points (n, 2), positive counter-clockwise."""
    p = points[polygons]
    return 0.5 * np.sum(p[..., 0] * np.roll(p[..., 1], -1, -1) - np.roll(p[..., 0], -1, -1) * p[..., 1], axis=-1)


def loop_area(loop: np.ndarray) -> float:
    """Signed area of one closed polygon (k, 2)."""
    return float(polygon_areas(loop, np.arange(len(loop))[None])[0])


def quad_skew_aspect(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Skew and aspect ratio of quadrilaterals.

    h1 joins the mid-sides of sides 1-2 and 3-0, h2 those of sides 0-1 and
    2-3; alpha is the angle between them.

    Skew = |90 - alpha| (eq 4-1); h3 = h1 sin(alpha), h4 = h2 sin(alpha)
    (eqs 4-2, 4-3); AR1 = max(h2/h3, h3/h2), AR2 = max(h1/h4, h4/h1) and the
    aspect ratio is max(AR1, AR2) (eqs 4-4..4-6).

    Parameters
    ----------
    corners : (q, 4, 3) float
        Corner coordinates in order around each quad.

    Returns
    -------
    skew : (q,) float
        Degrees.
    aspect : (q,) float
    """
    c = np.asarray(corners, dtype=np.float64)
    m = 0.5 * (c + np.roll(c, -1, axis=1))  # mid-side k between corners k and k+1
    v1 = m[:, 1] - m[:, 3]
    v2 = m[:, 2] - m[:, 0]
    h1 = np.linalg.norm(v1, axis=1)
    h2 = np.linalg.norm(v2, axis=1)
    cosa = np.einsum("ij,ij->i", v1, v2) / np.maximum(h1 * h2, 1e-300)
    alpha = np.degrees(np.arccos(np.clip(cosa, -1.0, 1.0)))
    skew = np.abs(90.0 - alpha)
    sina = np.sin(np.radians(alpha))
    h3 = h1 * sina
    h4 = h2 * sina
    with np.errstate(divide="ignore", invalid="ignore"):
        ar1 = np.maximum(h2 / h3, h3 / h2)
        ar2 = np.maximum(h1 / h4, h4 / h1)
    return skew, np.maximum(ar1, ar2)


def corner_turns(points: np.ndarray, poly: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(k, n) float: each corner's turn (cross product of its edges) along the reference normals (k, 3).

    Positive everywhere for a convex polygon wound counter-clockwise about its normal.
    """
    c = points[poly]
    a = c - np.roll(c, 1, axis=1)
    b = np.roll(c, -1, axis=1) - c
    return np.einsum("ijk,ik->ij", np.cross(a, b), normals)


def newell_normals(points: np.ndarray, elements: np.ndarray, unit: bool = False) -> np.ndarray:
    """(k, 3) float: Newell normal of each polygon (k, m), robust for non-planar quads.

    Unnormalised (twice the projected area) unless ``unit``.
    """
    p = points[elements]
    q = np.roll(p, -1, axis=1)
    n = np.stack(
        [
            np.sum((p[..., 1] - q[..., 1]) * (p[..., 2] + q[..., 2]), axis=1),
            np.sum((p[..., 2] - q[..., 2]) * (p[..., 0] + q[..., 0]), axis=1),
            np.sum((p[..., 0] - q[..., 0]) * (p[..., 1] + q[..., 1]), axis=1),
        ],
        1,
    )
    if unit:
        n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return n


def corner_angles(corners: np.ndarray) -> np.ndarray:
    """(k, n) float: interior angle in degrees at each corner of polygons (k, n, 3)."""
    c = np.asarray(corners, dtype=np.float64)
    a = np.roll(c, 1, axis=1) - c
    b = np.roll(c, -1, axis=1) - c
    cos = np.einsum("ijk,ijk->ij", a, b) / np.maximum(np.linalg.norm(a, axis=2) * np.linalg.norm(b, axis=2), 1e-300)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def side_lengths(points: np.ndarray, elements: np.ndarray) -> np.ndarray:
    """(k, n) float: side k -> k+1 of each element (k, n)."""
    p = points[elements]
    return np.linalg.norm(np.roll(p, -1, axis=1) - p, axis=2)


def element_edges(quads: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected element edges and how many elements use each.

    Returns
    -------
    edges : (e, 2) int
    counts : (e,) int
    """
    parts = []
    for el in (quads, tris):
        if len(el):
            parts.append(np.stack([el, np.roll(el, -1, axis=1)], 2).reshape(-1, 2))
    if not parts:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    e = np.sort(np.concatenate(parts), axis=1)
    edges, counts = np.unique(e, axis=0, return_counts=True)
    return edges, counts


def conformity(quads: np.ndarray, tris: np.ndarray, on_surface_edge: np.ndarray) -> dict[str, int]:
    """Conformity counts; a conforming mesh has zeros everywhere.

    Parameters
    ----------
    quads : (q, 4) int
    tris : (t, 3) int
    on_surface_edge : (n,) bool
        Nodes that lie on the surface's own boundary.

    Returns
    -------
    dict
        ``open_interior_edges``: edges used once that are not on the surface
        boundary (cracks); ``overused_edges``: edges used by three or more
        elements; ``duplicate_elements``; ``repeated_vertex_elements``;
        ``inconsistent_edges``: interior edges traversed the same way by both
        elements (flipped orientation).
    """
    edges, counts = element_edges(quads, tris)
    open_e = edges[counts == 1]
    crack = ~(on_surface_edge[open_e[:, 0]] & on_surface_edge[open_e[:, 1]])
    rep = 0
    dup = 0
    keys = []
    for el in (quads, tris):
        if len(el):
            s = np.sort(el, axis=1)
            rep += int(np.count_nonzero(np.any(s[:, 1:] == s[:, :-1], axis=1)))
            keys.append(s if s.shape[1] == 4 else np.hstack([s, np.full((len(s), 1), -1)]))
    if keys:
        allk = np.concatenate(keys)
        dup = len(allk) - len(np.unique(allk, axis=0))
    # Orientation: each interior edge must be traversed once each way.
    directed = []
    for el in (quads, tris):
        if len(el):
            directed.append(np.stack([el, np.roll(el, -1, axis=1)], 2).reshape(-1, 2))
    inconsistent = 0
    if directed:
        d = np.concatenate(directed)
        _, dcount = np.unique(d, axis=0, return_counts=True)
        inconsistent = int(np.count_nonzero(dcount > 1))
    return {
        "open_interior_edges": int(np.count_nonzero(crack)),
        "overused_edges": int(np.count_nonzero(counts > 2)),
        "duplicate_elements": int(dup),
        "repeated_vertex_elements": rep,
        "inconsistent_edges": inconsistent,
    }


def stats(values: np.ndarray) -> dict[str, float]:
    """Min, max, mean and std (population) of an array; zeros when empty."""
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"min": 0.0, "max": 0.0, "mean": 0.0, "std": 0.0, "count": 0}
    return {"min": float(v.min()), "max": float(v.max()), "mean": float(v.mean()), "std": float(v.std()), "count": int(v.size)}


def triangulate_elements(quads: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """(2 q + t, 3) int: quads split along their 0-2 diagonal, then the triangles."""
    parts = [quads[:, [0, 1, 2]], quads[:, [0, 2, 3]], tris] if len(quads) else [tris]
    return np.concatenate([p for p in parts if len(p)]).reshape(-1, 3)


def mesh_area(points: np.ndarray, quads: np.ndarray, tris: np.ndarray) -> float:
    """Area of the element mesh (quads as two triangles)."""
    t = triangulate_elements(quads, tris)
    p = points[t]
    return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())
