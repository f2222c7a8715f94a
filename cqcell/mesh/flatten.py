"""Flatten a partition onto the plane (thesis §3.4), and better alternatives.

Three methods share one signature:

* ``unfold``: the thesis's procedure. The first edge keeps its length, each
  further vertex is the intersection of two circles around the already-placed
  vertices of its face, a vertex reached from several faces is averaged, and
  the radii grow when the circles miss.
* ``lscm``: least-squares conformal map (libigl), scaled to the partition's
  area. The default: ``benchmarks/thesis_tables.py --compare-flattening``
  measured it best on the eight examples (mean skew 1.92 degrees against
  1.98 for ARAP and 2.47 for the thesis's unfolding; fewest triangles).
* ``arap``: as-rigid-as-possible (libigl), started from LSCM.

Every result is oriented so that triangles wound like the STL have positive
signed area, and it is rotated (orientation control, thesis §5.3.2) so that the
grid's axes follow the dominant direction of the partition's boundary.
"""

from __future__ import annotations

from collections import deque

import igl
import numpy as np

from ..config import Flattening


def signed_areas(uv: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(f,) float: signed area of each flattened triangle."""
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def _far_boundary_pair(vertices: np.ndarray, faces: np.ndarray) -> tuple[int, int]:
    loop = igl.boundary_loop(faces)
    if len(loop) < 2:
        return 0, int(faces[0, 1])
    pts = vertices[loop]
    i = int(np.argmax(np.linalg.norm(pts - pts[0], axis=1)))
    j = int(np.argmax(np.linalg.norm(pts - pts[i], axis=1)))
    return int(loop[i]), int(loop[j])


def lscm(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Least-squares conformal map with two far boundary vertices pinned at their true distance.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (f, 3) int

    Returns
    -------
    uv : (n, 2) float
    """
    i, j = _far_boundary_pair(vertices, faces)
    d = float(np.linalg.norm(vertices[i] - vertices[j]))
    uv, _ = igl.lscm(vertices, faces, np.array([i, j], dtype=np.int64), np.array([[0.0, 0.0], [d, 0.0]]))
    # LSCM is conformal only: rescale so that the flattened area equals the 3-D area.
    area3 = (
        0.5
        * np.linalg.norm(
            np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]), axis=1
        ).sum()
    )
    area2 = abs(signed_areas(uv, faces).sum())
    if area2 > 0:
        uv *= np.sqrt(area3 / area2)
    return uv


def arap(vertices: np.ndarray, faces: np.ndarray, iterations: int = 30) -> np.ndarray:
    """As-rigid-as-possible parameterisation started from LSCM (libigl)."""
    uv0 = lscm(vertices, faces)
    data = igl.ARAPData()
    data.max_iter = iterations
    data.energy = igl.ARAP_ENERGY_TYPE_ELEMENTS
    # One pinned vertex removes the translation; rotation is fixed later by orientation control.
    pin = np.array([int(faces[0, 0])], dtype=np.int64)
    igl.arap_precomputation(vertices, faces, 2, pin, data)
    uv = igl.arap_solve(uv0[pin], data, uv0)
    if not np.all(np.isfinite(uv)):
        return uv0
    return uv


def unfold(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The thesis's circle-intersection unfolding, breadth first from face 0.

    Parameters
    ----------
    vertices : (n, 3) float
        Partition vertices (already in their own frame; only lengths are used).
    faces : (f, 3) int

    Returns
    -------
    uv : (n, 2) float
    """
    n = len(vertices)
    uv = np.zeros((n, 2))
    hits = np.zeros(n, dtype=np.int64)
    edges_of: dict[tuple[int, int], list[int]] = {}
    for fi, (a, b, c) in enumerate(faces.tolist()):
        for e in ((a, b), (b, c), (c, a)):
            edges_of.setdefault((min(e), max(e)), []).append(fi)
    a, b, c = faces[0]
    uv[a] = 0.0
    uv[b] = [np.linalg.norm(vertices[b] - vertices[a]), 0.0]
    hits[a] = hits[b] = 1
    done = np.zeros(len(faces), dtype=bool)
    queue = deque([0])
    while queue:
        fi = queue.popleft()
        if done[fi]:
            continue
        tri = faces[fi].tolist()
        placed = [v for v in tri if hits[v] > 0]
        if len(placed) < 2:
            queue.append(fi)  # reached before a neighbour placed two of its vertices
            continue
        done[fi] = True
        # Keep the face's winding: walk from a placed edge (p, q) to the third vertex r.
        for k in range(3):
            p, q, r = tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]
            if hits[p] and hits[q]:
                break
        pos = _circle_intersection(uv[p], uv[q], np.linalg.norm(vertices[r] - vertices[p]), np.linalg.norm(vertices[r] - vertices[q]))
        uv[r] = (uv[r] * hits[r] + pos) / (hits[r] + 1)
        hits[r] += 1
        for e in ((p, q), (q, r), (r, p)):
            for g in edges_of[(min(e), max(e))]:
                if not done[g]:
                    queue.append(g)
    return uv


def _circle_intersection(p: np.ndarray, q: np.ndarray, rp: float, rq: float) -> np.ndarray:
    """The intersection left of p->q of circles about p and q; radii grow by 1 % until they meet."""
    d = float(np.linalg.norm(q - p))
    if d == 0:
        return p.copy()
    while rp + rq < d:
        rp *= 1.01
        rq *= 1.01
    x = (d * d + rp * rp - rq * rq) / (2 * d)
    y = np.sqrt(max(rp * rp - x * x, 0.0))
    ex = (q - p) / d
    ey = np.array([-ex[1], ex[0]])
    return p + x * ex + y * ey


def dominant_direction(uv: np.ndarray, segments: np.ndarray) -> float:
    """Angle in radians, modulo 90 degrees, that the boundary segments follow most.

    Segment directions are averaged as ``exp(4 i theta)`` weighted by length, so
    that directions 90 degrees apart reinforce each other.
    """
    d = uv[segments[:, 1]] - uv[segments[:, 0]]
    theta = np.arctan2(d[:, 1], d[:, 0])
    w = np.linalg.norm(d, axis=1)
    z = np.sum(w * np.exp(4j * theta))
    return float(np.angle(z) / 4) if abs(z) > 0 else 0.0


def flatten(vertices: np.ndarray, faces: np.ndarray, method: Flattening | str = Flattening.LSCM) -> np.ndarray:
    """Flatten a disk-like partition.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (f, 3) int
    method : Flattening

    Returns
    -------
    uv : (n, 2) float
        Oriented so that STL-wound triangles have positive area.
    """
    method = Flattening(method)
    if method is Flattening.UNFOLD:
        uv = unfold(vertices, faces)
    elif method is Flattening.LSCM:
        uv = lscm(vertices, faces)
    else:
        uv = arap(vertices, faces)
    if signed_areas(uv, faces).sum() < 0:
        uv[:, 0] *= -1
    return uv


def rotate(uv: np.ndarray, angle: float) -> np.ndarray:
    """Rotate points by ``-angle`` so that direction ``angle`` becomes the u axis."""
    c, s = np.cos(angle), np.sin(angle)
    return uv @ np.array([[c, -s], [s, c]])
