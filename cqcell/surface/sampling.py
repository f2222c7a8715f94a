"""Vertex, line and face sampling of thesis §3.2, vectorised.

Every sample refers to what it lies on: a vertex, an edge or a face of the
surface. Shared edges are sampled once, because edges are unique in
:class:`~cqcell.surface.topology.Surface`.

Face sampling uses the face's first two lines, vertex 1 to 2 and vertex 2 to 3,
both measured from their shared vertex 2; corresponding points on them are
joined by temporary lines parallel to the third side, and each temporary line
is sampled like an edge, keeping only its interior points. The sides themselves
are already covered by line sampling, so the temporary end points are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .topology import Surface


class SampleKind(IntEnum):
    """What a sample lies on."""

    VERTEX = 0
    EDGE = 1
    FACE = 2


@dataclass(frozen=True, eq=False)
class Samples:
    """Sampled points of a surface.

    Attributes
    ----------
    points : (s, 3) float
    kind : (s,) int8
        A :class:`SampleKind` per sample.
    ref : (s,) int
        Index of the vertex, edge or face the sample lies on.
    increment : float
        The universal sampling increment used.
    """

    points: np.ndarray
    kind: np.ndarray
    ref: np.ndarray
    increment: float

    def __len__(self) -> int:
        return len(self.points)

    def count(self, kind: SampleKind) -> int:
        return int(np.count_nonzero(self.kind == kind))


def segment_divisions(length: np.ndarray, increment: float) -> np.ndarray:
    """Number of pieces a line is cut into: ceil(length / increment), at least 2.

    Parameters
    ----------
    length : (n,) float
    increment : float

    Returns
    -------
    (n,) int
    """
    # A tiny relative slack keeps exact multiples (2.0 / 0.5) from rounding up.
    ratio = np.asarray(length, dtype=np.float64) / increment
    return np.maximum(2, np.ceil(ratio * (1 - 1e-12))).astype(np.int64)


def _interior_points(start: np.ndarray, end: np.ndarray, increment: float) -> tuple[np.ndarray, np.ndarray]:
    """Interior sample points of many lines at once.

    Returns
    -------
    points : (k, 3) float
    owner : (k,) int
        Which line each point came from.
    """
    n = segment_divisions(np.linalg.norm(end - start, axis=1), increment)
    per_line = n - 1
    owner = np.repeat(np.arange(len(start)), per_line)
    offsets = np.cumsum(per_line) - per_line
    j = np.arange(owner.size) - np.repeat(offsets, per_line) + 1
    t = (j / n[owner])[:, None]
    return start[owner] + t * (end[owner] - start[owner]), owner


def sample(surface: Surface, increment: float) -> Samples:
    """Sample vertices, lines and faces of a surface.

    Parameters
    ----------
    surface : Surface
    increment : float
        The universal sampling increment (``--sample-length``), in model units.

    Returns
    -------
    Samples
        Vertices first, then edge samples, then face samples.
    """
    if not increment > 0:
        raise ValueError("the sampling increment must be positive")
    v = surface.vertices
    e = surface.edges
    edge_pts, edge_owner = _interior_points(v[e[:, 0]], v[e[:, 1]], increment)

    tri = v[surface.faces]
    shared, a_end, b_end = tri[:, 1], tri[:, 0], tri[:, 2]
    n = np.maximum(
        segment_divisions(np.linalg.norm(a_end - shared, axis=1), increment),
        segment_divisions(np.linalg.norm(b_end - shared, axis=1), increment),
    )
    rows = n - 1
    face_of_row = np.repeat(np.arange(len(tri)), rows)
    offsets = np.cumsum(rows) - rows
    k = np.arange(face_of_row.size) - np.repeat(offsets, rows) + 1
    t = (k / n[face_of_row])[:, None]
    s = shared[face_of_row]
    pa = s + t * (a_end[face_of_row] - s)
    pb = s + t * (b_end[face_of_row] - s)
    face_pts, row_owner = _interior_points(pa, pb, increment)
    face_owner = face_of_row[row_owner]

    points = np.concatenate([v, edge_pts, face_pts])
    kind = np.concatenate(
        [
            np.full(len(v), SampleKind.VERTEX, dtype=np.int8),
            np.full(len(edge_pts), SampleKind.EDGE, dtype=np.int8),
            np.full(len(face_pts), SampleKind.FACE, dtype=np.int8),
        ]
    )
    ref = np.concatenate([np.arange(len(v)), edge_owner, face_owner]).astype(np.int64)
    return Samples(points=points, kind=kind, ref=ref, increment=float(increment))


def estimate_sample_count(surface: Surface, increment: float) -> int:
    """Close estimate of ``len(sample(surface, increment))`` without building it.

    Used by the resource guard before sampling a surface finely.
    """
    lengths = np.linalg.norm(np.diff(surface.vertices[surface.edges], axis=1)[:, 0], axis=1)
    n_edge = int(np.sum(segment_divisions(lengths, increment) - 1))
    n_face = int(np.sum(np.maximum(1.0, 2.0 * surface.areas / increment**2)))
    return len(surface.vertices) + n_edge + n_face
