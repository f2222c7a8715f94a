"""Polycube-like partitions: the surface cut where its normal turns from one axis direction to the next.

Each point of the surface belongs to the nearest of the six directions
±X, ±Y, ±Z. A hemisphere becomes a cap and four sides, a sphere six
patches, a cone four strips: four-sided regions that suit structured
patches (:mod:`cqcell.mesh.patches`). Labelling whole triangles would give
staircase boundaries, so every triangle is clipped where the normal,
interpolated linearly from its corners, ties between two directions. The
corners take the mean normal of their smooth sector (faces reached without
crossing a crease), so planar CAD faces keep one direction up to their
edges. The cut surface lies on the same triangles as the input; every new
point is recorded as lying on an input vertex, edge or face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..surface.sampling import SampleKind
from ..surface.topology import Surface
from .partition import Partitions, _components, _relabel, _split_until_disks, merge_small

DIRECTIONS = np.vstack([np.eye(3), -np.eye(3)])  # (6, 3): +X, +Y, +Z, -X, -Y, -Z
CREASE = np.radians(40.0)  # a sharper edge separates smooth sectors
SNAP = 0.05  # cut points this close (in edge parameter) to a vertex move onto it: no slivers


@dataclass(frozen=True, eq=False)
class Cut:
    """The input surface cut along direction ties.

    Attributes
    ----------
    surface : Surface
        The cut surface: the input's triangles, clipped.
    labels : (f,) int
        Direction (row of :data:`DIRECTIONS`) of each cut face.
    parent : (f,) int
        Input face each cut face lies on.
    kind, ref : (n,) int
        What each cut vertex lies on in the input: a vertex, edge or face
        (:class:`SampleKind`), and its index.
    input_edges : (e, 2) int
        The input surface's edges, which ``ref`` of an edge point indexes.
    """

    surface: Surface
    labels: np.ndarray
    parent: np.ndarray
    kind: np.ndarray
    ref: np.ndarray
    input_edges: np.ndarray

    @property
    def changed(self) -> bool:
        """True when some input face was cut."""
        return len(self.parent) != len(np.unique(self.parent))

    def lift(self, kind: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map points given on the cut surface, as (kind, ref) (n,), to the input surface."""
        kind = np.asarray(kind)
        ref = np.asarray(ref)
        out_k = np.full(len(kind), int(SampleKind.FACE), dtype=kind.dtype)
        out_r = np.zeros(len(ref), dtype=np.int64)
        v = kind == SampleKind.VERTEX
        out_k[v], out_r[v] = self.kind[ref[v]], self.ref[ref[v]]
        e = kind == SampleKind.EDGE
        ek, er = self._edge_support()
        out_k[e], out_r[e] = ek[ref[e]], er[ref[e]]
        f = kind == SampleKind.FACE
        out_r[f] = self.parent[ref[f]]
        return out_k, out_r

    def _edge_support(self) -> tuple[np.ndarray, np.ndarray]:
        """(kind, ref) in the input of each cut edge: an input edge, or the input face it crosses."""
        s = self.surface
        a, b = s.edges[:, 0], s.edges[:, 1]
        ka, ra, kb, rb = self.kind[a], self.ref[a], self.kind[b], self.ref[b]
        owner = s.edge_faces[:, 0]
        out_k = np.full(len(a), int(SampleKind.FACE))
        out_r = self.parent[owner].astype(np.int64)
        # On an input edge: two points of it, or one of its ends and a point of it, or both its ends.
        both_edge = (ka == SampleKind.EDGE) & (kb == SampleKind.EDGE) & (ra == rb)
        out_k[both_edge], out_r[both_edge] = int(SampleKind.EDGE), ra[both_edge]
        ends = self.input_edges
        for k1, r1, k2, r2 in ((ka, ra, kb, rb), (kb, rb, ka, ra)):
            m = (k1 == SampleKind.EDGE) & (k2 == SampleKind.VERTEX)
            on = m & ((ends[np.where(m, r1, 0), 0] == r2) | (ends[np.where(m, r1, 0), 1] == r2))
            out_k[on], out_r[on] = int(SampleKind.EDGE), r1[on]
        vv = np.flatnonzero((ka == SampleKind.VERTEX) & (kb == SampleKind.VERTEX))
        if len(vv):
            # Input edges are sorted pairs (smaller index first), so their keys are sorted too.
            base = int(ends.max()) + 1
            keys = ends[:, 0] * base + ends[:, 1]
            want = np.minimum(ra[vv], rb[vv]) * base + np.maximum(ra[vv], rb[vv])
            at = np.minimum(np.searchsorted(keys, want), len(keys) - 1)
            hit = keys[at] == want
            out_k[vv[hit]], out_r[vv[hit]] = int(SampleKind.EDGE), at[hit]
        return out_k, out_r

    def partitions_on_input(self, parts: Partitions, n_faces: int) -> Partitions:
        """Each input face in the partition of its largest cut face."""
        areas = self.surface.areas
        order = np.lexsort((-areas, self.parent))  # per parent, largest first
        first = np.ones(len(order), dtype=bool)
        first[1:] = self.parent[order][1:] != self.parent[order][:-1]
        labels = np.zeros(n_faces, dtype=np.int64)
        labels[self.parent[order][first]] = parts.labels[order][first]
        return Partitions(labels=labels, count=parts.count)


def sector_normals(surface: Surface, crease: float = CREASE) -> np.ndarray:
    """Mean normal at each face corner over its smooth sector.

    Parameters
    ----------
    surface : Surface
    crease : float
        Dihedral angle (radians) above which an edge separates sectors.

    Returns
    -------
    (f, 3, 3) float
        Unit normal at corner k of face f.
    """
    faces, normals, areas = surface.faces, surface.normals, surface.areas
    ef, edges = surface.edge_faces, surface.edges
    inner = np.flatnonzero(ef[:, 1] >= 0)
    smooth = inner[surface.dihedral[inner] < crease]
    rows, cols = [], []
    for end in (0, 1):
        v = edges[smooth, end]
        for side in (0, 1):
            f = ef[smooth, side]
            k = np.argmax(faces[f] == v[:, None], axis=1)
            (rows if side == 0 else cols).append(3 * f + k)
    n = 3 * len(faces)
    graph = coo_matrix((np.ones(len(rows[0]) + len(rows[1])), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    _, sector = connected_components(graph, directed=False)
    weighted = np.repeat(normals * areas[:, None], 3, axis=0)
    total = np.zeros((sector.max() + 1, 3))
    np.add.at(total, sector, weighted)
    total /= np.maximum(np.linalg.norm(total, axis=1, keepdims=True), 1e-300)
    return total[sector].reshape(len(faces), 3, 3)


def _clip(poly: list, h_index: int, label: int) -> list:
    """Sutherland-Hodgman: the part of ``poly`` where score ``label`` is at least score ``h_index``.

    A polygon vertex is (barycentric (3,), scores (6,)).
    """
    out = []
    m = len(poly)
    for i in range(m):
        p, q = poly[i], poly[(i + 1) % m]
        hp = p[1][label] - p[1][h_index]
        hq = q[1][label] - q[1][h_index]
        if hp >= 0:
            out.append(p)
        if (hp >= 0) != (hq >= 0):
            t = hp / (hp - hq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


def cut_by_directions(surface: Surface, directions: np.ndarray = DIRECTIONS) -> Cut:
    """Clip every face where the nearest of ``directions`` (d, 3) changes.

    Returns
    -------
    Cut
    """
    faces, verts = surface.faces, surface.vertices
    corner_scores = np.round(sector_normals(surface) @ directions.T, 9)  # (f, 3, d)
    best = np.argmax(corner_scores, axis=2)  # (f, 3)
    peak = corner_scores.max(axis=2)
    # A face is whole when one direction is best at all three corners (scores are linear over the face).
    whole = np.all(corner_scores[np.arange(len(faces)), :, best[:, 0]] >= peak - 1e-12, axis=1)
    face_edges, edges = surface.face_edges, surface.edges

    # Pass 1: label polygons of the cut faces, as lists of barycentric points.
    pieces: list[tuple[int, int, list]] = []  # (face, label, [bary (3,)])
    for f in np.flatnonzero(~whole).tolist():
        sc = corner_scores[f]
        start = [(np.eye(3)[k], sc[k]) for k in range(3)]
        for label in np.unique(best[f]).tolist() + [a for a in range(len(directions)) if a not in best[f]]:
            poly = start
            for other in range(len(directions)):
                if other != label and poly:
                    poly = _clip(poly, other, label)
            if len(poly) >= 3:
                pieces.append((f, label, [p[0] for p in poly]))

    # Points on input edges, as parameters t from edges[e, 0] to edges[e, 1], snapped to the ends.
    def edge_point(f: int, w: np.ndarray):
        zero = np.flatnonzero(w <= 1e-12)
        if len(zero) >= 2:
            return ("v", int(faces[f, int(np.argmax(w))]))
        if len(zero) == 0:
            return None
        k = (int(zero[0]) + 1) % 3  # side k runs from corner k to corner k+1, opposite the zero corner
        e = int(face_edges[f, k])
        a = faces[f, k]
        t = w[(k + 1) % 3] if a == edges[e, 0] else w[k]
        if t < SNAP:
            return ("v", int(edges[e, 0]))
        if t > 1 - SNAP:
            return ("v", int(edges[e, 1]))
        return ("e", e, float(t))

    on_edge: dict[int, list[float]] = {}
    exact: dict = {}
    keyed: list[tuple[int, int, list]] = []
    for f, label, poly in pieces:
        keys = []
        for w in poly:
            k = edge_point(f, w)
            if k is None:
                k = ("f", f, tuple(np.round(w, 9)))  # rounded for identity, placed at the exact point
                exact.setdefault(k, w)
            elif k[0] == "e":
                on_edge.setdefault(k[1], []).append(k[2])
            keys.append(k)
        keyed.append((f, label, keys))

    # One point per cluster of nearby parameters on each edge.
    edge_ts: dict[int, np.ndarray] = {}
    for e, ts in on_edge.items():
        ts = np.sort(np.asarray(ts))
        keep = np.concatenate([[True], np.diff(ts) > 1e-7])
        edge_ts[e] = ts[keep]

    def canonical(k):
        if k[0] == "e":
            ts = edge_ts[k[1]]
            return ("e", k[1], float(ts[np.argmin(np.abs(ts - k[2]))]))
        return k

    # Uncut faces that touch a cut edge are polygons too, so that they share its new points.
    touched = np.zeros(len(faces), dtype=bool)
    if edge_ts:
        hit = np.isin(face_edges, np.fromiter(edge_ts, dtype=np.int64))
        touched = whole & hit.any(axis=1)
    for f in np.flatnonzero(touched).tolist():
        keyed.append((f, int(best[f, 0]), [("v", int(v)) for v in faces[f]]))

    # Every input vertex stays, with its own index.
    points: dict = {("v", v): v for v in range(len(verts))}
    pos: list[np.ndarray] = list(verts)
    kinds: list[int] = [int(SampleKind.VERTEX)] * len(verts)
    refs: list[int] = list(range(len(verts)))

    def point_id(k, f: int, w: np.ndarray | None = None) -> int:
        if k in points:
            return points[k]
        points[k] = len(pos)
        if k[0] == "v":
            pos.append(verts[k[1]])
            kinds.append(int(SampleKind.VERTEX))
            refs.append(k[1])
        elif k[0] == "e":
            a, b = edges[k[1]]
            pos.append(verts[a] + k[2] * (verts[b] - verts[a]))
            kinds.append(int(SampleKind.EDGE))
            refs.append(k[1])
        else:
            pos.append(w @ verts[faces[f]])
            kinds.append(int(SampleKind.FACE))
            refs.append(f)
        return points[k]

    def side_points(f: int, k0, k1) -> list:
        """Cut points strictly between consecutive polygon points k0 and k1 that lie on one side of face f."""
        e = _shared_edge(f, k0, k1)
        if e is None or e not in edge_ts:
            return []
        t0, t1 = _param(e, k0), _param(e, k1)
        ts = edge_ts[e]
        inside = ts[(ts > min(t0, t1) + 1e-9) & (ts < max(t0, t1) - 1e-9)]
        inside = np.sort(inside) if t1 > t0 else np.sort(inside)[::-1]
        return [("e", e, float(t)) for t in inside]

    def _param(e: int, k) -> float:
        if k[0] == "e":
            return k[2]
        return 0.0 if k[1] == edges[e, 0] else 1.0

    def _shared_edge(f: int, k0, k1):
        def sides(k) -> set:
            if k[0] == "e":
                return {k[1]}
            if k[0] == "v":
                return {int(face_edges[f, s]) for s in range(3) if k[1] in (faces[f, s], faces[f, (s + 1) % 3])}
            return set()

        common = sides(k0) & sides(k1)
        return next(iter(common)) if common else None

    tris: list[tuple[int, int, int]] = []
    tri_label: list[int] = []
    tri_parent: list[int] = []
    for f, label, keys in keyed:
        ring = []
        for k in keys:
            k = canonical(k)
            if not ring or ring[-1] != k:
                ring.append(k)
        if len(ring) > 1 and ring[0] == ring[-1]:
            ring.pop()
        full = []
        for i, k in enumerate(ring):
            full.append(k)
            full.extend(side_points(f, k, ring[(i + 1) % len(ring)]))
        if len(set(full)) < 3:
            continue
        ids = [point_id(k, f, exact.get(k)) for k in full]
        if len(ids) == 3:
            tris.append(tuple(ids))
        else:
            centre = np.mean([pos[i] for i in ids], axis=0)
            c = len(pos)
            pos.append(centre)
            kinds.append(int(SampleKind.FACE))
            refs.append(f)
            tris.extend((ids[i], ids[(i + 1) % len(ids)], c) for i in range(len(ids)))
        n_new = len(ids) if len(ids) > 3 else 1
        tri_label.extend([label] * n_new)
        tri_parent.extend([f] * n_new)

    kept = np.flatnonzero(whole & ~touched)
    all_faces = np.vstack([faces[kept], np.asarray(tris, dtype=np.int64).reshape(-1, 3)])
    labels = np.concatenate([best[kept, 0], np.asarray(tri_label, dtype=np.int64)])
    parent = np.concatenate([kept, np.asarray(tri_parent, dtype=np.int64)])
    cut_surface = Surface(np.asarray(pos, dtype=float), all_faces, side=surface.side)
    return Cut(cut_surface, labels, parent, np.asarray(kinds), np.asarray(refs, dtype=np.int64), edges)


def principal_partition(surface: Surface, cell_size: float) -> tuple[Cut, Partitions]:
    """The cut surface and its partitions: connected regions of one direction, split into disks."""
    cut = cut_by_directions(surface)
    labels = _components(cut.surface, cut.labels)
    labels = _split_until_disks(cut.surface, labels)
    labels = _relabel(labels)
    parts = Partitions(labels=labels, count=int(labels.max()) + 1)
    return cut, merge_small(cut.surface, parts, min_area=cell_size * cell_size)
