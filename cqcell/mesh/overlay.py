"""The thesis's grid overlay and point matching on one partition (§3.5.1-3.5.3).

Every grid location holds at most one matched *sample*: its index in
:class:`~cqcell.surface.sampling.Samples` is the point's identity, so grid
locations of different partitions matched to the same sample are one point.

* Inside points: grid vertices inside a flattened triangle, mapped back to the
  un-flattened triangle with their barycentric ratios and matched to the
  nearest sample.
* Boundary points: grid locations outside the partition that are next to an
  inside point along a row or column. The line from the inside point crosses a
  partition boundary edge; the crossing's ratio along the edge gives the point
  on the un-flattened edge, which is matched to that edge's nearest sample.
* Corners: the ends of the partition's boundary lines, each put on its nearest
  grid location, replacing whatever was matched there.
* Initial quality check: points closer than L/4 are merged, keeping corner over
  boundary over inside.
* Elements: every 2x2 block of grid locations gives a quad from four unique
  points, a triangle from three and nothing from fewer.

The matched elements of all partitions are joined by :mod:`.matching`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..config import Flattening
from ..surface.sampling import SampleKind, Samples
from ..surface.topology import Surface
from .boundary import _edge_lookup
from .flatten import dominant_direction, rotate
from .grid import _grid_offset, _polygon, flat_partition, grid_lattice, locate

INSIDE, BOUNDARY, CORNER = 0, 1, 2


@dataclass(frozen=True, eq=False)
class SampleIndex:
    """Which samples lie on each surface vertex and edge.

    Attributes
    ----------
    vertex : (v,) int
        Sample of each surface vertex (-1 if none).
    edge_start : (e + 1,) int
        Samples ``edge_order[edge_start[e]:edge_start[e + 1]]`` lie inside edge e.
    edge_order : (s_e,) int
    """

    vertex: np.ndarray
    edge_start: np.ndarray
    edge_order: np.ndarray

    @classmethod
    def of(cls, samples: Samples, n_vertices: int, n_edges: int) -> SampleIndex:
        vertex = np.full(n_vertices, -1, dtype=np.int64)
        on_v = np.flatnonzero(samples.kind == SampleKind.VERTEX)
        vertex[samples.ref[on_v]] = on_v
        on_e = np.flatnonzero(samples.kind == SampleKind.EDGE)
        order = on_e[np.argsort(samples.ref[on_e], kind="stable")]
        start = np.searchsorted(samples.ref[order], np.arange(n_edges + 1))
        return cls(vertex, start, order)

    def on_edge(self, edge: int, ends: np.ndarray) -> np.ndarray:
        """(k,) int: the samples inside an edge and at its two end vertices."""
        inner = self.edge_order[self.edge_start[edge] : self.edge_start[edge + 1]]
        v = self.vertex[ends]
        return np.concatenate([inner, v[v >= 0]])


@dataclass(eq=False)
class PartitionGrid:
    """The matched grid of one partition.

    Attributes
    ----------
    quads : (q, 4) int
    tris : (t, 3) int
        Elements as sample indices, counter-clockwise in the flat frame.
    uv_vertices, uv_faces : arrays
        The flattened, rotated partition (for figures).
    grid_uv : (g, 2) float
        Grid locations that hold an inside point.
    boundary_uv : (b, 2) float
        Flat positions of the boundary and corner points.
    """

    quads: np.ndarray
    tris: np.ndarray
    uv_vertices: np.ndarray
    uv_faces: np.ndarray
    grid_uv: np.ndarray
    boundary_uv: np.ndarray


def _first_crossing(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray, chunk: int = 4096):
    """First crossing of each segment p->q with any of the segments a->b.

    Returns
    -------
    s : (m,) float
        Parameter along p->q of the first crossing (inf if none).
    edge : (m,) int
        Crossed segment (-1 if none).
    t : (m,) float
        Parameter along that segment a->b.
    """
    m = len(p)
    s_out = np.full(m, np.inf)
    e_out = np.full(m, -1, dtype=np.int64)
    t_out = np.zeros(m)
    r = b - a
    for lo in range(0, m, chunk):
        d = q[lo : lo + chunk, None, :] - p[lo : lo + chunk, None, :]
        w = a[None] - p[lo : lo + chunk, None, :]
        den = d[..., 0] * r[None, :, 1] - d[..., 1] * r[None, :, 0]
        ok = np.abs(den) > 1e-300
        den = np.where(ok, den, 1.0)
        s = (w[..., 0] * r[None, :, 1] - w[..., 1] * r[None, :, 0]) / den
        t = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / den
        hit = ok & (s >= -1e-12) & (s <= 1 + 1e-12) & (t >= -1e-12) & (t <= 1 + 1e-12)
        s = np.where(hit, s, np.inf)
        k = np.argmin(s, axis=1)
        rows = np.arange(len(k))
        s_out[lo : lo + chunk] = s[rows, k]
        e_out[lo : lo + chunk] = np.where(np.isfinite(s[rows, k]), k, -1)
        t_out[lo : lo + chunk] = np.clip(t[rows, k], 0.0, 1.0)
    return s_out, e_out, t_out


def overlay_partition(
    surface: Surface,
    face_ids: np.ndarray,
    samples: Samples,
    index: SampleIndex,
    corner: np.ndarray,
    cell_size: float,
    method: Flattening = Flattening.LSCM,
) -> PartitionGrid:
    """Overlay a square grid on one flattened partition and match it to samples.

    Parameters
    ----------
    surface : Surface
    face_ids : (k,) int
        Faces of the partition (a disk).
    samples : Samples
    index : SampleIndex
    corner : (v,) bool
        Surface vertices that end a boundary line.
    cell_size : float
        Grid side L.
    method : Flattening

    Returns
    -------
    PartitionGrid
    """
    L = float(cell_size)
    verts_g, faces_l, V, uv, loops = flat_partition(surface, face_ids, method)
    loops = [lp for lp in loops if len(lp) >= 3]
    segs = np.concatenate([np.stack([lp, np.roll(lp, -1)], 1) for lp in loops])

    # Orientation control (§5.3.2): grid axes and lines follow the boundary.
    uv = rotate(uv, dominant_direction(uv, segs))
    origin = _grid_offset(uv, segs, np.full(2, L))
    i0, j0, guv = grid_lattice(uv, origin, np.full(2, L), L)
    ni, nj = guv.shape[:2]

    ids = np.full((ni, nj), -1, dtype=np.int64)  # matched sample per location
    rank = np.full((ni, nj), -1, dtype=np.int64)
    puv = guv.copy()  # flat position of each location's point

    # Inside points (§3.5.1).
    tri, bary = locate(guv.reshape(-1, 2), uv, faces_l)
    inside = (tri >= 0).reshape(ni, nj)
    host = tri[tri >= 0]
    xyz = np.einsum("ij,ijk->ik", bary[tri >= 0], V[faces_l[host]])
    _, nearest = cKDTree(samples.points).query(xyz)
    ids[inside] = nearest
    rank[inside] = INSIDE

    # Boundary points (§3.5.2): outside locations next to an inside one along a row or column.
    cand_out, cand_in = [], []
    for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        src = np.argwhere(inside)
        dst = src + (di, dj)
        ok = (dst[:, 0] >= 0) & (dst[:, 0] < ni) & (dst[:, 1] >= 0) & (dst[:, 1] < nj)
        src, dst = src[ok], dst[ok]
        out = ~inside[dst[:, 0], dst[:, 1]]
        cand_in.append(src[out])
        cand_out.append(dst[out])
    cin, cout = np.concatenate(cand_in), np.concatenate(cand_out)
    p, q = guv[cin[:, 0], cin[:, 1]], guv[cout[:, 0], cout[:, 1]]
    s, e, t = _first_crossing(p, q, uv[segs[:, 0]], uv[segs[:, 1]])
    hit = e >= 0
    cin, cout, s, e, t = cin[hit], cout[hit], s[hit], e[hit], t[hit]
    # Each outside location keeps the crossing nearest to it.
    order = np.lexsort((-s, cout[:, 1], cout[:, 0]))
    first = np.ones(len(order), dtype=bool)
    first[1:] = np.any(cout[order][1:] != cout[order][:-1], axis=1)
    pick = order[first]
    edge_of = _edge_lookup(surface)
    for k in pick.tolist():
        a_l, b_l = segs[e[k]]
        a, b = int(verts_g[a_l]), int(verts_g[b_l])
        ei = edge_of[(min(a, b), max(a, b))]
        point = (1 - t[k]) * surface.vertices[a] + t[k] * surface.vertices[b]
        cands = index.on_edge(ei, np.array([a, b]))
        best = cands[np.argmin(np.linalg.norm(samples.points[cands] - point, axis=1))]
        i, j = cout[k]
        ids[i, j] = best
        rank[i, j] = BOUNDARY
        puv[i, j] = (1 - t[k]) * uv[a_l] + t[k] * uv[b_l]

    # Corners (§3.5.3): nearest grid location, replacing what is there.
    loop_v = np.unique(np.concatenate(loops))
    corners_l = loop_v[corner[verts_g[loop_v]]]
    taken: set[tuple[int, int]] = set()
    for c in corners_l.tolist():
        f = (uv[c] - origin) / L - (i0, j0)
        near = sorted(
            ((int(np.floor(f[0])) + a, int(np.floor(f[1])) + b) for a in (-1, 0, 1, 2) for b in (-1, 0, 1, 2)),
            key=lambda ij: float(np.sum((np.array(ij) - f) ** 2)),
        )
        for i, j in near:
            if 0 <= i < ni and 0 <= j < nj and (i, j) not in taken:
                taken.add((i, j))
                ids[i, j] = index.vertex[verts_g[c]]
                rank[i, j] = CORNER
                puv[i, j] = uv[c]
                break

    _merge_close(ids, rank, samples.points, 0.25 * L)

    # Elements from 2x2 blocks, kept when they lie in the partition.
    blocks = np.stack([ids[:-1, :-1], ids[1:, :-1], ids[1:, 1:], ids[:-1, 1:]], -1).reshape(-1, 4)
    block_uv = np.stack([puv[:-1, :-1], puv[1:, :-1], puv[1:, 1:], puv[:-1, 1:]], -2).reshape(-1, 4, 2)
    poly = _polygon(uv, [np.stack([lp, np.roll(lp, -1)], 1) for lp in loops])
    quads, tris = [], []
    for row, corners_uv in zip(blocks.tolist(), block_uv):
        cyc = [(x, k) for k, x in enumerate(row) if x >= 0]
        cyc = [c for n, c in enumerate(cyc) if c[0] != cyc[n - 1][0]] if len(cyc) > 1 else cyc
        if len(cyc) < 3 or len({x for x, _ in cyc}) != len(cyc):
            continue
        ring = corners_uv[[k for _, k in cyc]]
        # A corner or boundary point moved past its neighbours turns the element over.
        area = 0.5 * np.sum(ring[:, 0] * np.roll(ring[:, 1], -1) - np.roll(ring[:, 0], -1) * ring[:, 1])
        if area <= 1e-3 * L * L or not poly.contains_point(ring.mean(axis=0)):
            continue
        (quads if len(cyc) == 4 else tris).append([x for x, _ in cyc])
    used = rank >= 0
    bmask = used & (rank > INSIDE)
    return PartitionGrid(
        quads=np.array(quads, dtype=np.int64).reshape(-1, 4),
        tris=np.array(tris, dtype=np.int64).reshape(-1, 3),
        uv_vertices=uv,
        uv_faces=faces_l,
        grid_uv=guv[used & (rank == INSIDE)],
        boundary_uv=puv[bmask],
    )


def _merge_close(ids: np.ndarray, rank: np.ndarray, points: np.ndarray, min_distance: float) -> None:
    """Merge matched points closer than ``min_distance``, keeping corner > boundary > inside (in place)."""
    used = np.argwhere(rank >= 0)
    if len(used) < 2:
        return
    sid = ids[used[:, 0], used[:, 1]]
    rk = rank[used[:, 0], used[:, 1]]
    best_rank: dict[int, int] = {}
    for x, r in zip(sid.tolist(), rk.tolist()):
        best_rank[x] = max(best_rank.get(x, -1), r)
    uniq = np.array(sorted(best_rank))
    urank = np.array([best_rank[x] for x in uniq.tolist()])
    parent = np.arange(len(uniq))

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    pairs = cKDTree(points[uniq]).query_pairs(min_distance, output_type="ndarray")
    for a, b in pairs.tolist():
        ra, rb = root(a), root(b)
        if ra == rb or (urank[ra] == CORNER and urank[rb] == CORNER):
            continue
        keep, drop = (ra, rb) if (urank[ra], -ra) >= (urank[rb], -rb) else (rb, ra)
        parent[drop] = keep
    target = {int(uniq[k]): (int(uniq[root(k)]), int(urank[root(k)])) for k in range(len(uniq))}
    for (i, j), x in zip(used.tolist(), sid.tolist()):
        ids[i, j], rank[i, j] = target[x]
