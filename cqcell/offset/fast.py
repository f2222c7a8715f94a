"""The fast offset of thesis §3.7: offset only the mesh vertices, then push them clear.

Each mesh node starts along the normal of what it lies on (face normal, the
average of an edge's two face normals, or the average of a vertex's face
normals). While it is nearer than D to a sample, it is moved onto the sphere
of radius D about its nearest sample (a KD-tree query, not an all-pairs loop).
Samples only approximate the surface, so the same push is repeated against
the exact closest point on the triangles until every node is at least D from
the surface itself.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..surface.distance import closest_points
from ..surface.sampling import SampleKind, Samples
from ..surface.topology import Surface


def node_directions(surface: Surface, kind: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """(n, 3) float: initial offset direction of each node from what it lies on."""
    out = np.empty((len(kind), 3))
    f = kind == SampleKind.FACE
    e = kind == SampleKind.EDGE
    v = kind == SampleKind.VERTEX
    out[f] = surface.offset_normals[ref[f]]
    out[e] = surface.edge_normals[ref[e]]
    out[v] = surface.vertex_normals[ref[v]]
    return out


def _push(points: np.ndarray, anchors_of, distance: float, iterations: int) -> np.ndarray:
    """Move points onto the D-sphere about their nearest anchor until all are clear."""
    p = points.copy()
    todo = np.arange(len(p))
    for _ in range(iterations):
        d, anchor = anchors_of(p[todo])
        near = d < distance * (1 - 1e-9)
        if not np.any(near):
            break
        todo = todo[near]
        a = anchor[near]
        away = p[todo] - a
        norm = np.linalg.norm(away, axis=1, keepdims=True)
        p[todo] = a + distance * away / np.maximum(norm, 1e-300)
    return p


def fast_offset(
    surface: Surface,
    samples: Samples,
    points: np.ndarray,
    kind: np.ndarray,
    ref: np.ndarray,
    distance: float,
    iterations: int = 60,
) -> np.ndarray:
    """Offset mesh nodes to at least ``distance`` from the surface.

    Parameters
    ----------
    surface : Surface
    samples : Samples
    points : (n, 3) float
        Mesh nodes on the surface.
    kind, ref : (n,) arrays
        What each node lies on (:class:`SampleKind` and index).
    distance : float
        Offset D.
    iterations : int
        Upper bound on push rounds.

    Returns
    -------
    (n, 3) float
        Offset node i for surface node i.
    """
    start = points + distance * node_directions(surface, kind, ref)
    tree = cKDTree(samples.points)

    def nearest_sample(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d, i = tree.query(q)
        return d, samples.points[i]

    def nearest_surface(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d, _, c = closest_points(surface, q)
        return d, c

    p = _push(start, nearest_sample, distance, iterations)
    p = _push(p, nearest_surface, distance, iterations)
    return p
