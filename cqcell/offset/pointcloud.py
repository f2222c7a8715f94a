"""The point-cloud offset of thesis §3.7 (after Chen et al.).

Every sample is offset: face samples along their face normal, samples on
convex edges in a cylindrical fan between the two face normals, samples on
concave edges not at all, and convex vertices in a spherical fan over their
face normals. Offset points nearer than D to the surface are eliminated
(the thesis tests against the samples; the exact distance to the triangles is
as fast with an AABB tree and removes points that slip between samples), and
each mesh node takes the remaining point nearest to where its own normal
offset would put it, which halves the matching's pixelation against matching
to the node itself.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import OffsetError
from ..surface.distance import closest_points
from ..surface.sampling import SampleKind, Samples
from ..surface.topology import Surface
from .fast import node_directions


def _slerp_fan(n0: np.ndarray, n1: np.ndarray, steps: int) -> np.ndarray:
    """(k, steps, 3) unit directions from n0 to n1 inclusive."""
    t = np.linspace(0, 1, steps)[None, :, None]
    d = (1 - t) * n0[:, None, :] + t * n1[:, None, :]
    return d / np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-300)


def offset_cloud(surface: Surface, samples: Samples, distance: float, fan: int = 5) -> np.ndarray:
    """(c, 3) float: offset points that are at least ``distance`` from every sample."""
    n = surface.offset_normals
    pts = [samples.points[samples.kind == SampleKind.FACE] + distance * n[samples.ref[samples.kind == SampleKind.FACE]]]

    e_mask = samples.kind == SampleKind.EDGE
    e_ref = samples.ref[e_mask]
    e_pts = samples.points[e_mask]
    conv = surface.convexity[e_ref]
    ef = surface.edge_faces[e_ref]
    flat = (conv == 0) | (ef[:, 1] < 0)
    pts.append(e_pts[flat] + distance * surface.edge_normals[e_ref[flat]])
    cv = conv == 1
    if np.any(cv):
        dirs = _slerp_fan(n[ef[cv, 0]], n[ef[cv, 1]], fan)
        pts.append((e_pts[cv][:, None, :] + distance * dirs).reshape(-1, 3))

    # Vertices: convex (no concave edge around them) get a fan over their face normals.
    v_mask = samples.kind == SampleKind.VERTEX
    concave_v = np.zeros(len(surface.vertices), dtype=bool)
    concave_v[surface.edges[surface.convexity == -1].ravel()] = True
    vf = surface.vertex_faces.tocsr()
    for s in np.flatnonzero(v_mask).tolist():
        v = int(samples.ref[s])
        if concave_v[v]:
            continue
        fn = n[vf.indices[vf.indptr[v] : vf.indptr[v + 1]]]
        avg = fn.sum(axis=0)
        avg /= np.linalg.norm(avg) or 1.0
        dirs = _slerp_fan(np.repeat(avg[None], len(fn), 0), fn, 3).reshape(-1, 3)
        pts.append(samples.points[s] + distance * dirs)
    cloud = np.vstack(pts)
    d, _ = cKDTree(samples.points).query(cloud)
    cloud = cloud[d >= distance * (1 - 1e-9)]
    exact, _, _ = closest_points(surface, cloud)
    return cloud[exact >= distance * (1 - 1e-9)]


def pointcloud_offset(
    surface: Surface, samples: Samples, points: np.ndarray, kind: np.ndarray, ref: np.ndarray, distance: float
) -> np.ndarray:
    """Offset mesh nodes by matching each to the nearest point of the offset cloud.

    Parameters
    ----------
    surface : Surface
    samples : Samples
    points : (n, 3) float
        Mesh nodes.
    kind, ref : (n,) arrays
        What each node lies on.
    distance : float

    Returns
    -------
    (n, 3) float
    """
    cloud = offset_cloud(surface, samples, distance)
    if len(cloud) == 0:
        raise OffsetError(f"no offset point is {distance:g} clear of the surface; use a smaller --offset")
    _, i = cKDTree(cloud).query(points + distance * node_directions(surface, kind, ref))
    return cloud[i]
