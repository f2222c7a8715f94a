"""Corner angles and side lengths of a whole quad mesh, optimised on its surface.

Patches filled one at a time keep their shared boundary nodes where the
interval assignment put them, so the skew that a valence-3 corner causes
stays crowded around it. Here every node moves at once: inner and shared
nodes in their tangent plane, nodes on the surface's boundary or on a crease
along it, while corners, input vertices and the nodes of triangles stay.
The energy is :mod:`cqcell.mesh.optimise`'s (cos^2 of each corner angle,
side lengths against L, a barrier on each corner's sine), in 3-D. The
result is projected back onto the surface, and a node that moved off its
input edge or vertex is then recorded on the face it lies on.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import cKDTree

from ..surface.distance import closest_points
from ..surface.sampling import SampleKind
from ..surface.topology import Surface
from .optimise import corner_energy
from .quality import newell_normals

CREASE = np.radians(40.0)
"""Nodes on an input edge sharper than this slide along it and never leave it."""


def _energy(y, x0, basis, slot, quads, normals, weight):
    """:func:`corner_energy` of the nodes moved by ``y`` in their own coordinates, and its gradient there."""
    x = x0 + np.einsum("nij,nj->ni", basis, _dofs(y, slot))
    total, grad = corner_energy(x, quads, normals, 1.0, weight)
    return total, _pack(np.einsum("nij,ni->nj", basis, grad), slot)


def _dofs(y: np.ndarray, slot: np.ndarray) -> np.ndarray:
    """(n, 2) coordinates of every node from the packed free values ``y``."""
    d = np.zeros(slot.shape)
    m = slot >= 0
    d[m] = y[slot[m]]
    return d


def _pack(g: np.ndarray, slot: np.ndarray) -> np.ndarray:
    m = slot >= 0
    out = np.zeros(int(slot.max()) + 1 if m.any() else 0)
    out[slot[m]] = g[m]
    return out


def _segments_closest(points: np.ndarray, seg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of each point (p, 3) on segments (s, 2, 3): (segment index (p,), point (p, 3))."""
    mid = seg.mean(axis=1)
    k = min(16, len(seg))
    _, cand = cKDTree(mid).query(points, k=k)
    cand = cand.reshape(len(points), k)
    a, b = seg[cand, 0], seg[cand, 1]
    d = b - a
    t = np.clip(np.einsum("pkj,pkj->pk", points[:, None] - a, d) / np.maximum(np.einsum("pkj,pkj->pk", d, d), 1e-300), 0, 1)
    q = a + t[..., None] * d
    best = np.argmin(np.linalg.norm(q - points[:, None], axis=2), axis=1)
    r = np.arange(len(points))
    return cand[r, best], q[r, best]


def relax_on_surface(
    surface: Surface,
    points: np.ndarray,
    kind: np.ndarray,
    ref: np.ndarray,
    quads: np.ndarray,
    tris: np.ndarray,
    on_surface_edge: np.ndarray,
    fixed: np.ndarray,
    cell_size: float,
    weight: float = 0.5,
    iterations: int = 100,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Move the mesh nodes to square the quads up, keeping them on ``surface``.

    Parameters
    ----------
    surface : Surface
    points : (n, 3) float
    kind, ref : (n,) int
        What each node lies on (:class:`SampleKind`) and its index.
    quads : (q, 4) int
        Counter-clockwise about the surface normal.
    tris : (t, 3) int
        Their nodes stay.
    on_surface_edge : (n,) bool
        Nodes on the surface's boundary: they slide along it.
    fixed : (n,) bool
        Nodes that stay (patch corners on the boundary).
    cell_size : float
    weight : float
        Of the side-length term against the angle term.
    iterations : int
        L-BFGS iterations. In the tangent planes of the start: on the thesis
        hemisphere more iterations, or a second round from where the first
        left the nodes, change the mean skew by under 0.05 degrees.

    Returns
    -------
    points, kind, ref
        The moved nodes and what they now lie on; the input itself when nothing may move
        or a quad would turn over.
    """
    n = len(points)
    edges = surface.edges
    sharp = (surface.dihedral > CREASE) | surface.boundary_edges
    on_line = (kind == SampleKind.EDGE) & sharp[np.where(kind == SampleKind.EDGE, ref, 0)]
    stay = np.asarray(fixed, dtype=bool) | (kind == SampleKind.VERTEX)
    stay[np.asarray(tris, dtype=np.int64).ravel()] = True
    stay |= on_surface_edge & ~on_line  # a boundary node not on an edge record: leave it
    used = np.zeros(n, dtype=bool)
    used[quads.ravel()] = True
    stay |= ~used
    normals = np.zeros((n, 3))
    qn = newell_normals(points, quads)
    for k in range(4):
        np.add.at(normals, quads[:, k], qn)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)

    basis = np.zeros((n, 3, 2))
    free2 = ~stay & ~on_line
    t1 = np.cross(normals, np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-300)
    t2 = np.cross(normals, t1)
    basis[free2, :, 0], basis[free2, :, 1] = t1[free2], t2[free2]
    line = ~stay & on_line
    if line.any():
        e = edges[ref[line]]
        d = surface.vertices[e[:, 1]] - surface.vertices[e[:, 0]]
        basis[line, :, 0] = d / np.linalg.norm(d, axis=1, keepdims=True)
    slot = -np.ones((n, 2), dtype=np.int64)
    m = np.zeros((n, 2), dtype=bool)
    m[free2] = True
    m[line, 0] = True
    slot[m] = np.arange(int(m.sum()))
    if not m.any():
        return points, kind, ref

    # In units of L, so that the optimiser's tolerances do not depend on the model's units.
    scale = float(cell_size)
    res = minimize(
        lambda y: _energy(y, points / scale, basis, slot, quads, normals, float(weight)),
        np.zeros(int(m.sum())),
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": iterations, "ftol": 1e-10, "gtol": 1e-6},
    )
    moved = points + scale * np.einsum("nij,nj->ni", basis, _dofs(res.x, slot))
    out_p, out_k, out_r = points.copy(), kind.copy(), ref.copy()
    if free2.any():
        _, face, closest = closest_points(surface, moved[free2])
        out_p[free2], out_k[free2], out_r[free2] = closest, int(SampleKind.FACE), face
    if line.any():
        lines = np.flatnonzero(sharp)
        seg = surface.vertices[edges[lines]]
        which, closest = _segments_closest(moved[line], seg)
        out_p[line], out_k[line], out_r[line] = closest, int(SampleKind.EDGE), lines[which]
    if np.any(np.einsum("ij,ij->i", newell_normals(out_p, quads), qn) <= 0):
        return points, kind, ref  # a quad turned over: keep the mesh as it was
    return out_p, out_k, out_r
