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

    @property
    def total(self) -> int:
        return self.duplicate_triangles + self.degenerate_triangles + self.flipped_triangles

    def message(self) -> str:
        parts = []
        if self.duplicate_triangles:
            parts.append(f"removed {self.duplicate_triangles} duplicate triangle(s)")
        if self.degenerate_triangles:
            parts.append(f"removed {self.degenerate_triangles} zero-area triangle(s)")
        if self.flipped_triangles:
            parts.append(f"re-wound {self.flipped_triangles} triangle(s) to match their patch")
        return "; ".join(parts)


def repair(vertices: np.ndarray, faces: np.ndarray, area_tolerance: float = 1e-12) -> tuple[np.ndarray, RepairReport]:
    """Remove duplicates and slivers and make the winding consistent.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
    area_tolerance : float
        Faces with area below this times the squared bounding-box diagonal are slivers.

    Returns
    -------
    faces : (g, 3) int
        The repaired faces (g <= f).
    report : RepairReport
    """
    faces = np.asarray(faces, dtype=np.int64)
    diag2 = float(np.sum(np.ptp(vertices, axis=0) ** 2)) or 1.0
    _, areas = face_normals(vertices, faces)
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    degenerate = repeated | (areas <= area_tolerance * diag2)
    n_degenerate = int(np.count_nonzero(degenerate))
    faces = faces[~degenerate]
    if len(faces) == 0:
        raise InputError("the surface has no triangle of non-zero area; check the export units and tolerance")
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    keep = np.sort(first)
    n_duplicate = len(faces) - len(keep)
    faces = faces[keep]
    faces, n_flipped = orient(faces)
    return faces, RepairReport(
        duplicate_triangles=n_duplicate,
        degenerate_triangles=n_degenerate,
        flipped_triangles=n_flipped,
    )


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
