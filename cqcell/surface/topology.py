"""Topology of a welded triangle surface: edges, adjacency, convexity, loops (thesis §3.1)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.sparse import csr_matrix

from ..errors import InputError


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals by the right-hand rule and areas.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int

    Returns
    -------
    normals : (f, 3) float
        Unit normals; zero rows for degenerate faces.
    areas : (f,) float
    """
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(cross, axis=1)
    normals = np.divide(cross, norm[:, None], out=np.zeros_like(cross), where=norm[:, None] > 0)
    return normals, 0.5 * norm


def edge_table(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique undirected edges and the faces on each.

    Parameters
    ----------
    faces : (f, 3) int

    Returns
    -------
    edges : (e, 2) int
        Vertex pairs, smaller index first, sorted.
    face_edges : (f, 3) int
        Edge of side k (vertex k to vertex k+1) of each face.
    counts : (e,) int
        How many faces use each edge.
    """
    half = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)
    key = np.sort(half, axis=1)
    edges, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return edges, inverse.reshape(-1, 3), counts


@dataclass(eq=False)
class Surface:
    """A welded, manifold, consistently wound triangle surface.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
        Wound so that the right-hand-rule normal points to the STL's normal side.
    side : {1, -1}
        The offset side: +1 along the STL normals, -1 against them (``--flip``).
    """

    vertices: np.ndarray
    faces: np.ndarray
    side: int = 1
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        if self.side not in (1, -1):
            raise ValueError("side must be 1 or -1")
        counts = self.edge_face_counts
        if np.any(counts > 2):
            bad = self.edges[counts > 2]
            p = self.vertices[bad[0, 0]]
            raise InputError(
                f"{int(np.count_nonzero(counts > 2))} edge(s) are shared by three or more "
                f"triangles (first near ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g})); "
                "the surface must be manifold: split or clean it in your CAD tool"
            )

    # --- faces -----------------------------------------------------------------
    @cached_property
    def _normals_areas(self) -> tuple[np.ndarray, np.ndarray]:
        return face_normals(self.vertices, self.faces)

    @property
    def normals(self) -> np.ndarray:
        """(f, 3) float: unit normals by the STL winding (right-hand rule)."""
        return self._normals_areas[0]

    @property
    def offset_normals(self) -> np.ndarray:
        """(f, 3) float: unit normals pointing to the offset side."""
        return self.side * self.normals

    @property
    def areas(self) -> np.ndarray:
        """(f,) float: triangle areas."""
        return self._normals_areas[1]

    @property
    def area(self) -> float:
        return float(self.areas.sum())

    @cached_property
    def bbox(self) -> np.ndarray:
        """(2, 3) float: min and max corner."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    # --- edges -----------------------------------------------------------------
    @cached_property
    def _edge_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return edge_table(self.faces)

    @property
    def edges(self) -> np.ndarray:
        """(e, 2) int: unique edges, smaller vertex first."""
        return self._edge_table[0]

    @property
    def face_edges(self) -> np.ndarray:
        """(f, 3) int: edge of side k (vertex k to k+1) of each face."""
        return self._edge_table[1]

    @property
    def edge_face_counts(self) -> np.ndarray:
        """(e,) int: faces per edge (1 on the boundary, 2 inside)."""
        return self._edge_table[2]

    @cached_property
    def edge_faces(self) -> np.ndarray:
        """(e, 2) int: the one or two faces of each edge; -1 where there is none."""
        ef = np.full((len(self.edges), 2), -1, dtype=np.int64)
        flat = self.face_edges.ravel()
        fid = np.repeat(np.arange(len(self.faces)), 3)
        order = np.argsort(flat, kind="stable")
        flat, fid = flat[order], fid[order]
        first = np.r_[True, flat[1:] != flat[:-1]]
        ef[flat[first], 0] = fid[first]
        ef[flat[~first], 1] = fid[~first]
        return ef

    @property
    def boundary_edges(self) -> np.ndarray:
        """(e,) bool: edges with a single face."""
        return self.edge_face_counts == 1

    @cached_property
    def dihedral(self) -> np.ndarray:
        """(e,) float: angle between the two face normals in radians (0 when flat or boundary)."""
        ef = self.edge_faces
        inner = ef[:, 1] >= 0
        out = np.zeros(len(ef))
        n = self.normals
        dots = np.einsum("ij,ij->i", n[ef[inner, 0]], n[ef[inner, 1]])
        out[inner] = np.arccos(np.clip(dots, -1.0, 1.0))
        return out

    @cached_property
    def convexity(self) -> np.ndarray:
        """(e,) int: +1 convex, -1 concave, 0 flat or boundary, seen from the offset side.

        An edge is convex when the neighbouring face bends away from the offset
        side; offsetting there opens a gap that the point-cloud method fills
        with a cylindrical fan. On a concave edge offsets of the two faces overlap.
        """
        ef = self.edge_faces
        inner = np.flatnonzero(ef[:, 1] >= 0)
        f0, f1 = ef[inner, 0], ef[inner, 1]
        # The vertex of f1 that is not on the edge.
        e = self.edges[inner]
        tri1 = self.faces[f1]
        opp = tri1[np.arange(len(f1)), np.argmax((tri1 != e[:, :1]) & (tri1 != e[:, 1:]), axis=1)]
        lever = self.vertices[opp] - self.vertices[e[:, 0]]
        h = np.einsum("ij,ij->i", lever, self.offset_normals[f0])
        scale = np.linalg.norm(lever, axis=1)
        flat = (self.dihedral[inner] < 1e-6) | (np.abs(h) <= 1e-9 * np.maximum(scale, 1e-300))
        out = np.zeros(len(self.edges), dtype=np.int64)
        out[inner] = np.where(flat, 0, np.where(h < 0, 1, -1))
        return out

    # --- vertices --------------------------------------------------------------
    @cached_property
    def vertex_faces(self) -> csr_matrix:
        """(v, f) sparse bool: vertex-to-face incidence (row i lists the faces of vertex i)."""
        f = len(self.faces)
        rows = self.faces.ravel()
        cols = np.repeat(np.arange(f), 3)
        return csr_matrix((np.ones(3 * f, dtype=bool), (rows, cols)), shape=(len(self.vertices), f))

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        """(v, 3) float: unit average of the offset normals of the faces at each vertex."""
        acc = self.vertex_faces.astype(np.float64) @ self.offset_normals
        norm = np.linalg.norm(acc, axis=1, keepdims=True)
        return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0)

    @cached_property
    def edge_normals(self) -> np.ndarray:
        """(e, 3) float: unit average of the offset normals of each edge's faces."""
        ef = self.edge_faces
        n = self.offset_normals
        acc = n[ef[:, 0]] + np.where(ef[:, 1:] >= 0, n[np.maximum(ef[:, 1], 0)], 0.0)
        norm = np.linalg.norm(acc, axis=1, keepdims=True)
        return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0)

    @cached_property
    def face_adjacency(self) -> np.ndarray:
        """(a, 2) int: pairs of faces that share an edge."""
        ef = self.edge_faces
        return ef[ef[:, 1] >= 0]

    @cached_property
    def boundary_loops(self) -> list[np.ndarray]:
        """Closed boundary loops as vertex-index arrays, each in the winding direction."""
        return boundary_loops(self.faces, self.face_edges, self.boundary_edges)

    @property
    def diagonal(self) -> float:
        return float(np.linalg.norm(self.bbox[1] - self.bbox[0]))


def boundary_loops(faces: np.ndarray, face_edges: np.ndarray, on_boundary: np.ndarray) -> list[np.ndarray]:
    """Walk the boundary half-edges into closed loops.

    Parameters
    ----------
    faces : (f, 3) int
    face_edges : (f, 3) int
    on_boundary : (e,) bool

    Returns
    -------
    loops : list of (k,) int
        Vertex indices of each loop in the faces' winding direction.
    """
    mask = on_boundary[face_edges]
    fi, k = np.nonzero(mask)
    start = faces[fi, k]
    end = faces[fi, (k + 1) % 3]
    nxt = dict(zip(start.tolist(), end.tolist()))
    loops: list[np.ndarray] = []
    seen: set[int] = set()
    for s in sorted(nxt):
        if s in seen:
            continue
        loop = [s]
        seen.add(s)
        v = nxt[s]
        while v != s and v not in seen:
            loop.append(v)
            seen.add(v)
            v = nxt.get(v, s)
        loops.append(np.array(loop, dtype=np.int64))
    return loops
