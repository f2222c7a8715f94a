"""Repair what is repairable in a welded STL surface, and count every fix.

Fixes: duplicate triangles, zero-area slivers, and faces wound against their
connected patch. Nothing is repaired silently: :class:`RepairReport` counts each
fix so that the caller can warn.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from ..errors import InputError
from .topology import edge_table, face_normals

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RepairReport:
    """Counts of the fixes applied to a surface."""

    welded_vertices: int = 0
    duplicate_triangles: int = 0
    degenerate_triangles: int = 0
    flipped_triangles: int = 0
    nonmanifold_edges: int = 0
    dropped_fragments: int = 0
    dropped_triangles: int = 0

    @property
    def total(self) -> int:
        return (
            self.duplicate_triangles + self.degenerate_triangles + self.flipped_triangles + self.nonmanifold_edges + self.dropped_fragments
        )

    def message(self) -> str:
        parts = []
        if self.duplicate_triangles:
            parts.append(f"removed {self.duplicate_triangles} duplicate triangle(s)")
        if self.degenerate_triangles:
            parts.append(f"removed {self.degenerate_triangles} zero-area triangle(s)")
        if self.flipped_triangles:
            parts.append(f"re-wound {self.flipped_triangles} triangle(s) to match their patch")
        if self.nonmanifold_edges:
            parts.append(f"split {self.nonmanifold_edges} edge(s) shared by three or more triangles")
        if self.dropped_fragments:
            parts.append(f"dropped {self.dropped_fragments} loose fragment(s) smaller than one cell ({self.dropped_triangles} triangles)")
        return "; ".join(parts)

    def plus(self, **counts: int) -> RepairReport:
        """This report with ``counts`` added to its fields."""
        return RepairReport(**{k: v + counts.get(k, 0) for k, v in self.__dict__.items()})


def repair(
    vertices: np.ndarray, faces: np.ndarray, area_tolerance: float = 1e-12
) -> tuple[np.ndarray, np.ndarray, RepairReport, np.ndarray]:
    """Remove duplicates and slivers, split non-manifold edges and make the winding consistent.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
    area_tolerance : float
        Faces with area below this times the squared bounding-box diagonal are slivers.

    Returns
    -------
    vertices : (w, 3) float
        The vertices, with a copy of each one that a non-manifold split separates (w >= v).
    faces : (g, 3) int
        The repaired faces (g <= f).
    report : RepairReport
    kept : (g,) int
        For each repaired face, its index in ``faces`` as given.
    """
    faces = np.asarray(faces, dtype=np.int64)
    diag2 = float(np.sum(np.ptp(vertices, axis=0) ** 2)) or 1.0
    _, areas = face_normals(vertices, faces)
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    degenerate = repeated | (areas <= area_tolerance * diag2)
    n_degenerate = int(np.count_nonzero(degenerate))
    kept = np.flatnonzero(~degenerate)
    faces = faces[kept]
    if len(faces) == 0:
        raise InputError("the surface has no triangle of non-zero area; check the export units and tolerance")
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    keep = np.sort(first)
    n_duplicate = len(faces) - len(keep)
    faces, kept = faces[keep], kept[keep]
    faces, source, n_split = split_nonmanifold(faces)
    vertices = np.asarray(vertices)[source]
    faces, n_flipped = orient(faces)
    return (
        vertices,
        faces,
        RepairReport(
            duplicate_triangles=n_duplicate,
            degenerate_triangles=n_degenerate,
            flipped_triangles=n_flipped,
            nonmanifold_edges=n_split,
        ),
        kept,
    )


def split_nonmanifold(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Give every sheet that meets others at an edge or vertex its own vertices.

    Faces stay joined only across edges used by exactly two faces. Around each
    vertex, the faces so joined form fans; each fan gets its own copy of the
    vertex. An edge shared by three or more triangles becomes an open edge of
    each sheet, as admesh and slicers treat it, and a vertex where two sheets
    touch (a bow tie) is separated too.

    Parameters
    ----------
    faces : (f, 3) int

    Returns
    -------
    faces : (f, 3) int
        Faces on the new vertices.
    source : (w,) int
        The original vertex of each new vertex.
    split_edges : int
        How many edges were shared by three or more faces.
    """
    edges, face_edges, counts = edge_table(faces)
    f = len(faces)
    corner = np.arange(3 * f).reshape(f, 3)  # one node per (face, corner)
    # Corners k and k+1 of a face lie on its edge k; link them with the matching corners across manifold edges.
    links = []
    manifold = counts[face_edges] == 2  # (f, 3): edge k of face i is shared by exactly two faces
    fi, ki = np.nonzero(manifold)
    e = face_edges[fi, ki]
    order = np.argsort(e, kind="stable")
    fi, ki, e = fi[order], ki[order], e[order]
    a, b = slice(0, None, 2), slice(1, None, 2)  # each manifold edge appears exactly twice, adjacent after sorting
    v0, v1 = faces[fi, ki], faces[fi, (ki + 1) % 3]
    for end in (v0, v1):
        ca = corner[fi[a], _corner_of(faces[fi[a]], end[a])]
        cb = corner[fi[b], _corner_of(faces[fi[b]], end[a])]
        links.append((ca, cb))
    src = np.concatenate([x for x, _ in links]) if links else np.zeros(0, np.int64)
    dst = np.concatenate([y for _, y in links]) if links else np.zeros(0, np.int64)
    g = coo_matrix((np.ones(len(src)), (src, dst)), shape=(3 * f, 3 * f))
    _, label = connected_components(g, directed=False)
    new_ids, first = np.unique(label, return_index=True)
    source = faces.ravel()[first]
    remap = np.empty(label.max() + 1, dtype=np.int64)
    remap[new_ids] = np.arange(len(new_ids))
    return remap[label].reshape(f, 3), source, int(np.count_nonzero(counts > 2))


def _corner_of(face_rows: np.ndarray, vertex: np.ndarray) -> np.ndarray:
    """(k,) int: which corner of each face row (k, 3) holds ``vertex`` (k,)."""
    return np.argmax(face_rows == vertex[:, None], axis=1)


def orient(faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Make every connected patch consistently wound, keeping its majority winding.

    Parameters
    ----------
    faces : (f, 3) int

    Returns
    -------
    faces : (f, 3) int
        Re-wound faces.
    flipped : int
        How many faces were re-wound.

    Raises
    ------
    InputError
        For a non-orientable patch (a Moebius strip), which has no offset side.
    """
    edges, face_edges, counts = edge_table(faces)
    if np.any(counts > 2):
        return faces, 0  # the manifold check in Surface reports this clearly
    f = len(faces)
    flat = face_edges.ravel()
    fid = np.repeat(np.arange(f), 3)
    # Direction of each half-edge relative to its sorted edge: +1 or -1.
    direction = np.where(
        np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)[:, 0] == edges[flat, 0],
        1,
        -1,
    )
    order = np.argsort(flat, kind="stable")
    fl, fi, di = flat[order], fid[order], direction[order]
    pair = np.flatnonzero(fl[1:] == fl[:-1])
    a, b = fi[pair], fi[pair + 1]
    # Two faces agree when they traverse their shared edge in opposite directions.
    agree = di[pair] != di[pair + 1]
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(f, f)).tocsr()
    n_comp, labels = connected_components(graph, directed=False)
    sign = np.zeros(f, dtype=np.int64)
    nbr: dict[int, list[tuple[int, bool]]] = {}
    for x, y, g in zip(a.tolist(), b.tolist(), agree.tolist()):
        nbr.setdefault(x, []).append((y, g))
        nbr.setdefault(y, []).append((x, g))
    for comp in range(n_comp):
        root = int(np.flatnonzero(labels == comp)[0])
        order_c, _ = breadth_first_order(graph, root, directed=False)
        sign[root] = 1
        for v in order_c:
            for w, g in nbr.get(int(v), ()):
                want = sign[v] if g else -sign[v]
                if sign[w] == 0:
                    sign[w] = want
                elif sign[w] != want:
                    raise InputError(
                        "the surface is non-orientable (a Moebius-like patch) and has no offset side; cut it into orientable pieces"
                    )
    # Keep each patch's majority winding so one stray triangle is the one re-wound.
    for comp in range(n_comp):
        members = labels == comp
        if np.count_nonzero(sign[members] < 0) > np.count_nonzero(sign[members] > 0):
            sign[members] *= -1
    flip = sign < 0
    out = faces.copy()
    out[flip] = out[flip][:, ::-1]
    return out, int(np.count_nonzero(flip))
