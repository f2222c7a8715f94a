"""Small geometric helpers shared by the surface and lattice stages."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


def gather(points: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``points[index]`` for (n, d) points and (k,) indices, several times faster on large arrays.

    Plain fancy indexing of rows with a strided column of an index table is
    the slow path in numpy; ``take`` on a contiguous index is the fast one.
    """
    return np.take(points, np.ascontiguousarray(index), axis=0)


def faces_touching(faces: np.ndarray, verts: np.ndarray, n: int) -> np.ndarray:
    """(f,) bool: faces (f, k) with a corner among ``verts`` of ``n`` vertices (a mask lookup; ``np.isin`` sorts)."""
    mask = np.zeros(n, dtype=bool)
    mask[verts] = True
    return np.take(mask, faces).any(axis=1)


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k, 3) float: row-wise cross product of (k, 3) arrays; about twice as fast as ``np.cross`` at this shape."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def row_norms(a: np.ndarray) -> np.ndarray:
    """(k,) float: Euclidean length of each row of (k, d)."""
    return np.sqrt(np.einsum("ij,ij->i", a, a))


def exact_rows(points: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Where each query point stands in ``points``, bit for bit (0.0 and -0.0 alike).

    Parameters
    ----------
    points : (v, 3) float
    queries : (..., 3) float

    Returns
    -------
    (...) int
        The row of ``points`` equal to each query, or -1 where none is, or more than one.
    """
    row = np.dtype((np.void, 3 * np.dtype(np.float64).itemsize))
    key = np.ascontiguousarray(points, dtype=np.float64) + 0.0  # + 0.0 makes -0.0 into 0.0
    q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3) + 0.0
    key, q = key.view(row).ravel(), q.view(row).ravel()
    order = np.argsort(key, kind="stable")
    ordered = key[order]
    lo, hi = np.searchsorted(ordered, q, "left"), np.searchsorted(ordered, q, "right")
    found = np.where(hi - lo == 1, order[np.minimum(lo, max(len(order) - 1, 0))], -1) if len(order) else np.full(len(q), -1)
    return found.reshape(np.shape(queries)[:-1])


def cluster_points(points: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge points closer than an absolute tolerance (transitively).

    Parameters
    ----------
    points : (n, d) float
    tolerance : float

    Returns
    -------
    first : (u,) int
        Index of the first point of each cluster, in order of first appearance.
    index_map : (n,) int
        Cluster of each point, numbered by first appearance (deterministic).
    """
    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    first = np.full(labels.max() + 1, n, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n))
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return first[order], rank[labels]


def segment_segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """(k,) float: shortest distance between segments p0-p1 and q0-q1, row by row (k, 3)."""
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    denom = a * e - b * b
    s = np.where(denom > 1e-300, np.clip((b * f - c * e) / np.where(denom > 1e-300, denom, 1), 0, 1), 0.0)
    t = (b * s + f) / np.maximum(e, 1e-300)
    # Clamp t and recompute s where t left [0, 1].
    t_c = np.clip(t, 0, 1)
    s = np.where(t != t_c, np.clip((b * t_c - c) / np.maximum(a, 1e-300), 0, 1), s)
    cp = p0 + s[:, None] * d1
    cq = q0 + t_c[:, None] * d2
    return np.linalg.norm(cp - cq, axis=1)


def corner_cosines(points: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """(t, 3) float: cosine of each triangle's corner angle, corner k at vertex ``tris[:, k]``."""
    p0, p1, p2 = (gather(points, tris[:, k]) for k in range(3))
    e01, e12, e20 = p1 - p0, p2 - p1, p0 - p2
    l01 = np.einsum("ij,ij->i", e01, e01)
    l12 = np.einsum("ij,ij->i", e12, e12)
    l20 = np.einsum("ij,ij->i", e20, e20)
    out = np.empty((len(tris), 3))
    out[:, 0] = -np.einsum("ij,ij->i", e20, e01) / np.sqrt(np.maximum(l20 * l01, 1e-300))
    out[:, 1] = -np.einsum("ij,ij->i", e01, e12) / np.sqrt(np.maximum(l01 * l12, 1e-300))
    out[:, 2] = -np.einsum("ij,ij->i", e12, e20) / np.sqrt(np.maximum(l12 * l20, 1e-300))
    return out


def flip_flat_corners(
    points: np.ndarray,
    tris: np.ndarray,
    limit: float,
    normals: np.ndarray | None = None,
    passes: int = 1,
    candidates: np.ndarray | None = None,
) -> tuple[np.ndarray, int]:
    """Flip the edge opposite a corner of ``limit`` degrees or more with the triangle beyond it.

    The neighbour is broken in two along the flat corner. A flip is made only
    when the new diagonal is not already an edge (that would make the mesh
    non-manifold), both new triangles keep the orientation, and the worst
    corner gets better.

    Parameters
    ----------
    points : (n, 3) float
    tris : (t, 3) int
        Consistently wound.
    limit : float
        Degrees.
    normals : (t, 3) float or None
        Reference normal per triangle for the orientation test; None uses
        the neighbour's own normal (the flat triangle's is ill-conditioned).
    passes : int
        Later passes look only at triangles an earlier one rewrote, and at
        the flat ones it left.
    candidates : (c,) int or None
        Triangles the first pass looks at (None: all).

    Returns
    -------
    tris : (t, 3) int
    flipped : int
    """
    tris = tris.copy()
    cos_limit = np.cos(np.radians(limit))
    cand = np.arange(len(tris)) if candidates is None else np.asarray(candidates, dtype=np.int64)
    total = 0
    for _ in range(passes):
        if len(cand) == 0 or len(tris) < 2:
            break
        cos = corner_cosines(points, tris[cand])
        flat = cos.min(axis=1) <= cos_limit
        bad, bad_cos = cand[flat], cos[flat]
        if len(bad) == 0:
            break
        # Every triangle a flip could meet touches a flat triangle's corner: index just those.
        near = np.flatnonzero(faces_touching(tris, tris[bad], len(points)))
        # Directed edge -> its triangle, and the undirected edges, built in C loops (a Python loop per corner took 1 s on fandisk).
        t_near = tris[near]
        a, b = t_near.ravel(), np.roll(t_near, -1, axis=1).ravel()
        owner: dict[tuple[int, int], int] = dict(zip(zip(a.tolist(), b.tolist(), strict=True), np.repeat(near, 3).tolist(), strict=True))
        edges: set[tuple[int, int]] = set(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist(), strict=True))
        done: set[int] = set()
        for i, c in zip(bad.tolist(), bad_cos):
            if i in done:
                continue
            k = int(np.argmin(c))
            v, a, b = (int(x) for x in (tris[i, k], tris[i, (k + 1) % 3], tris[i, (k + 2) % 3]))  # flat corner v, edge a->b
            j = owner.get((b, a))
            if j is None or j in done:
                continue
            w = next(x for x in tris[j].tolist() if x not in (a, b))
            if w == v or (min(v, w), max(v, w)) in edges:
                continue
            new = np.array([[v, a, w], [v, w, b]])
            p = points[new]
            n_new = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            if normals is not None:
                ref = normals[i]
            else:
                q = points[tris[j]]
                ref = np.cross(q[1] - q[0], q[2] - q[0])
            if np.any(n_new @ ref <= 0) or corner_cosines(points, new).min() <= c.min():
                continue
            tris[i], tris[j] = new
            edges.discard((min(a, b), max(a, b)))
            edges.add((min(v, w), max(v, w)))
            done.update((i, j))
            total += 1
        if not done:
            break
        # The flat triangles left are tried again: a cap whose neighbour is a cap too (a chain of them
        # along a crease) can flip once that neighbour has.
        cand = np.fromiter(done.union(bad.tolist()), dtype=np.int64)
    return tris, total


# Cells in VTK node order: a hexahedron's base (0-3) turns towards its top (4-7), a wedge's
# base (0-2) away from its top (3-5). Three edge neighbours per corner whose determinant is positive for a valid cell.
_HEX_CORNERS = np.array([[1, 3, 4], [2, 0, 5], [3, 1, 6], [0, 2, 7], [7, 5, 0], [4, 6, 1], [5, 7, 2], [6, 4, 3]])
_WEDGE_CORNERS = np.array([[2, 1, 3], [0, 2, 4], [1, 0, 5], [4, 5, 0], [5, 3, 1], [3, 4, 2]])


def corner_jacobians(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(k, c) float: determinant of the three edge vectors at each corner of hexes or wedges.

    Parameters
    ----------
    points : (n, 3) float
    cells : (k, 8) or (k, 6) int
    """
    table = _HEX_CORNERS if cells.shape[1] == 8 else _WEDGE_CORNERS
    p = points[cells]
    origin = p[:, :, None, :]
    e = p[:, table, :] - origin
    return np.linalg.det(e)


def scaled_jacobians(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(k, c) float: corner Jacobians divided by the product of their edge lengths (1 for a cube)."""
    table = _HEX_CORNERS if cells.shape[1] == 8 else _WEDGE_CORNERS
    p = points[cells]
    e = p[:, table, :] - p[:, :, None, :]
    lens = np.prod(np.linalg.norm(e, axis=3), axis=2)
    return np.linalg.det(e) / np.maximum(lens, 1e-300)
