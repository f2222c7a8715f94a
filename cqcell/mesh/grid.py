"""Grid overlay and matching on one flattened partition (thesis §3.5).

A square grid of side L, slightly larger than the flattened partition, is
laid over it. Grid vertices inside the partition are located in their
flattened triangle by barycentric coordinates and mapped back to the
un-flattened triangle (optionally snapped to the nearest sample, as the thesis
does). Vertices closer than ``margin * L`` to the partition boundary give way
to the shared boundary nodes (:mod:`cqcell.mesh.boundary`), which take
precedence as the thesis's boundary and corner points do; the band between the
inner grid squares and the boundary nodes is triangulated without new points
(constrained Delaunay, ``triangle``) and later merged into quads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import triangle
from matplotlib.path import Path as MplPath

from ..config import Flattening
from ..surface.topology import Surface, boundary_loops, edge_table
from .boundary import BoundaryNodes, loop_nodes
from .flatten import dominant_direction, flatten, rotate


@dataclass(eq=False)
class Patch:
    """The mesh of one partition.

    Attributes
    ----------
    new_points : (n, 3) float
        Inner grid nodes, mapped back to the surface.
    new_faces : (n,) int
        Surface face each inner node lies on.
    quads : (q, 4) int
        Grid squares, global node ids, counter-clockwise in the flat frame.
    tris : (t, 3) int
        Band triangles, global node ids.
    uv_vertices, uv_faces : arrays
        The flattened partition (for figures).
    grid_uv : (g, 2) float
        Grid vertices that were kept (for figures).
    node_uv : (b, 2) float
        Boundary nodes in the flat frame (for figures).
    spacing : (2,) float or None
        Grid spacing along u and v.
    """

    new_points: np.ndarray
    new_faces: np.ndarray
    quads: np.ndarray
    tris: np.ndarray
    uv_vertices: np.ndarray
    uv_faces: np.ndarray
    grid_uv: np.ndarray
    node_uv: np.ndarray
    spacing: np.ndarray | None = None


def locate(points: np.ndarray, uv: np.ndarray, faces: np.ndarray, eps: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """Find the flattened triangle of each point (cross-product test of §3.5.1).

    Parameters
    ----------
    points : (p, 2) float
    uv : (n, 2) float
    faces : (f, 3) int

    Returns
    -------
    tri : (p,) int
        Containing triangle, -1 outside.
    bary : (p, 3) float
        Barycentric coordinates in that triangle.
    """
    tri_out = np.full(len(points), -1, dtype=np.int64)
    bary_out = np.zeros((len(points), 3))
    if len(points) == 0:
        return tri_out, bary_out
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    lo = np.minimum(np.minimum(a, b), c)
    hi = np.maximum(np.maximum(a, b), c)
    # Bin the points on a grid and test each triangle against the points in the bins it spans.
    span = np.ptp(points, axis=0).max() or 1.0
    h = max(span / max(np.sqrt(len(points)), 1.0), 1e-12)
    origin = points.min(axis=0)
    key = np.floor((points - origin) / h).astype(np.int64)
    nx = int(key[:, 0].max()) + 1
    lin = key[:, 0] + nx * key[:, 1]
    order = np.argsort(lin, kind="stable")
    sorted_lin = lin[order]
    kl = np.clip(np.floor((lo - origin) / h).astype(np.int64), 0, None)
    kh = np.floor((hi - origin) / h).astype(np.int64)
    kh[:, 0] = np.minimum(kh[:, 0], nx - 1)
    # Every (triangle, bin row) pair it spans, in triangle order, then the points of each row's bin range.
    tv = np.flatnonzero((kh[:, 0] >= kl[:, 0]) & (kh[:, 1] >= kl[:, 1]))
    rows = kh[tv, 1] - kl[tv, 1] + 1
    pt = np.repeat(tv, rows)
    row = kl[pt, 1] + np.arange(len(pt)) - np.repeat(np.cumsum(rows) - rows, rows)
    s = np.searchsorted(sorted_lin, kl[pt, 0] + nx * row, side="left")
    e = np.searchsorted(sorted_lin, kh[pt, 0] + nx * row, side="right")
    count = np.maximum(e - s, 0)
    if not count.any():
        return tri_out, bary_out
    ct = np.repeat(pt, count)
    cp = order[np.repeat(s - (np.cumsum(count) - count), count) + np.arange(int(count.sum()))]
    p = points[cp]
    a, b, c = a[ct], b[ct], c[ct]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    ok = np.abs(det) > 0
    det = np.where(ok, det, 1.0)
    l1 = ((b[:, 0] - p[:, 0]) * (c[:, 1] - p[:, 1]) - (b[:, 1] - p[:, 1]) * (c[:, 0] - p[:, 0])) / det
    l2 = ((c[:, 0] - p[:, 0]) * (a[:, 1] - p[:, 1]) - (c[:, 1] - p[:, 1]) * (a[:, 0] - p[:, 0])) / det
    l3 = 1.0 - l1 - l2
    inside = ok & (l1 >= -eps) & (l2 >= -eps) & (l3 >= -eps)
    # First containing triangle wins (points on shared edges have several).
    idx = np.flatnonzero(inside)
    keep = np.unique(cp[idx], return_index=True)[1]
    sel = idx[keep]
    tri_out[cp[sel]] = ct[sel]
    bary_out[cp[sel]] = np.stack([l1[sel], l2[sel], l3[sel]], 1)
    return tri_out, bary_out


def segment_distance(points: np.ndarray, seg_a: np.ndarray, seg_b: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """(p,) float: distance from each 2-D point to the nearest of a set of segments."""
    out = np.full(len(points), np.inf)
    d = seg_b - seg_a
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    for s in range(0, len(points), chunk):
        p = points[s : s + chunk, None, :]
        t = np.clip(np.einsum("pij,ij->pi", p - seg_a[None], d) / dd, 0, 1)
        q = seg_a[None] + t[..., None] * d[None]
        out[s : s + chunk] = np.sqrt(np.min(np.sum((p - q) ** 2, axis=2), axis=1))
    return out


def _grid_spacing(node_uv: np.ndarray, segs: np.ndarray, L: float) -> np.ndarray:
    """(2,) float: grid spacing along u and v that matches the boundary nodes on axis-parallel lines.

    A boundary line of length l carries ``round(l / L)`` equal pieces, so its
    node spacing is close to, but not exactly, L. A grid with that spacing
    meets the line's nodes one for one, which keeps the band next to the line
    square. Axes without such a line keep L.
    """
    d = node_uv[segs[:, 1]] - node_uv[segs[:, 0]]
    out = np.full(2, float(L))
    for axis in (0, 1):
        other = 1 - axis
        step = np.abs(d[:, axis])
        along = (np.abs(d[:, other]) < 0.1 * step) & (step > 0.8 * L) & (step < 1.25 * L)
        if np.count_nonzero(along) >= 2:
            w = step[along]
            order = np.argsort(w)
            cum = np.cumsum(w[order])
            out[axis] = float(w[order][np.searchsorted(cum, 0.5 * cum[-1])])  # length-weighted median
    return out


def _grid_offset(node_uv: np.ndarray, segs: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Grid origin that puts grid lines on boundary segments parallel to the axes (spacing ``h`` per axis)."""
    d = node_uv[segs[:, 1]] - node_uv[segs[:, 0]]
    mid = 0.5 * (node_uv[segs[:, 1]] + node_uv[segs[:, 0]])
    w = np.linalg.norm(d, axis=1)
    out = node_uv.min(axis=0).copy()
    for axis in (0, 1):
        other = 1 - axis
        along = np.abs(d[:, axis]) < 0.1 * np.abs(d[:, other])
        if not np.any(along):
            continue
        phase = np.exp(2j * np.pi * mid[along, axis] / h[axis])
        z = np.sum(w[along] * phase)
        if abs(z) > 0:
            out[axis] = np.angle(z) / (2 * np.pi) * h[axis]
    return out


class _Region:
    """Closed loops as one region under the even-odd rule: inside an odd number of them (holes excluded).

    A matplotlib compound path tests its loops together and so fills holes;
    each loop is tested on its own here.
    """

    def __init__(self, loops: list[MplPath]) -> None:
        self.loops = loops

    def contains_point(self, pt: np.ndarray) -> bool:
        return bool(self.contains_points(np.reshape(pt, (1, 2)))[0])

    def contains_points(self, pts: np.ndarray) -> np.ndarray:
        count = np.zeros(len(pts), dtype=np.int64)
        for loop in self.loops:
            count += loop.contains_points(pts)
        return count % 2 == 1


def _polygon(points: np.ndarray, loops: list[np.ndarray]) -> _Region:
    """The region bounded by closed loops of ``points``, each given as its segments (k, 2) int."""
    return _Region([MplPath(points[seg[:, 0]]) for seg in loops])


def _remove_pinches(cells: set[tuple[int, int]]) -> set[tuple[int, int]]:
    """Drop squares that touch the rest only at a corner, so the region boundary is manifold."""
    changed = True
    while changed:
        changed = False
        corners: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for i, j in cells:
            for di in (0, 1):
                for dj in (0, 1):
                    corners.setdefault((i + di, j + dj), []).append((i, j))
        for around in corners.values():
            if len(around) != 2:
                continue
            (i1, j1), (i2, j2) = around
            if i1 != i2 and j1 != j2:  # two diagonal squares only
                nb = lambda c: sum((c[0] + a, c[1] + b) in cells for a, b in ((1, 0), (-1, 0), (0, 1), (0, -1)))
                victim = min(around, key=lambda c: (nb(c), c))
                cells.discard(victim)
                changed = True
                break
    return cells


def flat_partition(surface: Surface, face_ids: np.ndarray, method: Flattening) -> tuple:
    """One partition, flattened.

    Returns
    -------
    verts : (n,) int
        Surface vertex of each local vertex.
    faces : (k, 3) int
        Local faces.
    xyz, uv : (n, 3), (n, 2) float
        Local vertices on the surface and flattened.
    loops : list of (m,) int
        Boundary loops in local vertex ids, in the winding direction.
    """
    verts, local = np.unique(surface.faces[face_ids], return_inverse=True)
    faces = local.reshape(-1, 3)
    xyz = surface.vertices[verts]
    uv = flatten(xyz, faces, method)
    _, fe, counts = edge_table(faces)
    return verts, faces, xyz, uv, boundary_loops(faces, fe, counts == 1)


def grid_lattice(uv: np.ndarray, origin: np.ndarray, h: np.ndarray, margin: float) -> tuple[int, int, np.ndarray]:
    """Grid vertices ``origin + (i, j) * h`` covering ``uv`` plus ``margin`` on every side.

    Returns
    -------
    i0, j0 : int
        Grid index of the first row and column.
    guv : (ni, nj, 2) float
        Vertex (i0 + a, j0 + b) at ``guv[a, b]``.
    """
    lo, hi = uv.min(axis=0) - margin, uv.max(axis=0) + margin
    i0, j0 = (int(x) for x in np.floor((lo - origin) / h))
    ni, nj = (int(x) for x in np.ceil((hi - origin) / h) - (i0, j0) + 1)
    gi, gj = np.meshgrid(np.arange(ni) + i0, np.arange(nj) + j0, indexing="ij")
    return i0, j0, np.stack([origin[0] + gi * h[0], origin[1] + gj * h[1]], -1)


def mesh_partition(
    surface: Surface,
    face_ids: np.ndarray,
    nodes: BoundaryNodes,
    cell_size: float,
    first_new_node: int,
    method: Flattening = Flattening.LSCM,
    margin: float = 0.6,
    match_spacing: bool = True,
) -> Patch:
    """Mesh one partition with grid squares and band triangles.

    Parameters
    ----------
    surface : Surface
    face_ids : (k,) int
        Faces of the partition (a disk).
    nodes : BoundaryNodes
        Shared nodes on all partition boundaries.
    cell_size : float
        Grid side L.
    first_new_node : int
        Global id of the first inner node this partition adds.
    method : Flattening
    margin : float
        Inner grid vertices keep at least ``margin * L`` from the boundary nodes' polygon.
    match_spacing : bool
        Grid spacing per axis from the boundary nodes (:func:`_grid_spacing`) instead of L.

    Returns
    -------
    Patch
    """
    L = cell_size
    verts_g, faces_l, V, uv, loops_l = flat_partition(surface, face_ids, method)

    # Boundary loops of the partition, as node sequences in winding order.
    loops_nodes = [loop_nodes(verts_g[lp], surface, nodes) for lp in loops_l]
    loops_nodes = [ln for ln in loops_nodes if len(ln) >= 3]
    pos = {int(g): i for i, g in enumerate(verts_g)}
    E = surface.edges

    def node_uv(n: int) -> np.ndarray:
        if nodes.kind[n] == 0:
            return uv[pos[int(nodes.ref[n])]]
        a, b = E[nodes.ref[n]]
        t = nodes.t[n]
        return (1 - t) * uv[pos[int(a)]] + t * uv[pos[int(b)]]

    all_nodes = np.array([n for ln in loops_nodes for n in ln], dtype=np.int64)
    empty = Patch(
        np.zeros((0, 3)),
        np.zeros(0, np.int64),
        np.zeros((0, 4), np.int64),
        np.zeros((0, 3), np.int64),
        uv,
        faces_l,
        np.zeros((0, 2)),
        np.zeros((0, 2)),
    )
    if all_nodes.size < 3:
        return empty
    nuv = np.array([node_uv(int(n)) for n in all_nodes])
    seg_list, start = [], 0
    for ln in loops_nodes:
        k = len(ln)
        idx = np.arange(start, start + k)
        seg_list.append(np.stack([idx, np.roll(idx, -1)], 1))
        start += k
    segs = np.concatenate(seg_list)

    # Orientation control (thesis §5.3.2): grid axes follow the boundary.
    angle = dominant_direction(nuv, segs)
    uv_r = rotate(uv, angle)
    nuv = rotate(nuv, angle)
    h = _grid_spacing(nuv, segs, L) if match_spacing else np.full(2, float(L))
    origin = _grid_offset(nuv, segs, h)

    i0, j0, guv = grid_lattice(uv_r, origin, h, L)
    ni, nj = guv.shape[:2]
    gi, gj = np.meshgrid(np.arange(ni) + i0, np.arange(nj) + j0, indexing="ij")
    gi, gj, guv = gi.ravel(), gj.ravel(), guv.reshape(-1, 2)
    tri, bary = locate(guv, uv_r, faces_l)
    inside = tri >= 0
    poly = _polygon(nuv, seg_list)
    inside &= poly.contains_points(guv)
    true_segs = np.concatenate([np.stack([lp, np.roll(lp, -1)], 1) for lp in loops_l])
    cand = np.flatnonzero(inside)
    d_nodes = segment_distance(guv[cand], nuv[segs[:, 0]], nuv[segs[:, 1]])
    d_true = segment_distance(guv[cand], uv_r[true_segs[:, 0]], uv_r[true_segs[:, 1]])
    ok = (d_nodes >= margin * L) & (d_true >= 0.3 * L)
    inner = np.zeros(len(guv), dtype=bool)
    inner[cand[ok]] = True

    inner_set = {(int(a), int(b)) for a, b in zip(gi[inner], gj[inner])}
    cells = {(a, b) for a, b in inner_set if (a + 1, b) in inner_set and (a, b + 1) in inner_set and (a + 1, b + 1) in inner_set}
    cells = _remove_pinches(cells)

    # Number the grid vertices the squares use.
    gid: dict[tuple[int, int], int] = {}
    for i, j in sorted(cells):
        for c in ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)):
            if c not in gid:
                gid[c] = len(gid)
    flat_index = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(gi, gj))}
    gkeys = list(gid)
    gflat = np.array([flat_index[c] for c in gkeys], dtype=np.int64)
    quads_l = np.array(
        [[gid[(i, j)], gid[(i + 1, j)], gid[(i + 1, j + 1)], gid[(i, j + 1)]] for i, j in sorted(cells)], dtype=np.int64
    ).reshape(-1, 4)

    # Staircase outline of the squares: edges used by one square only.
    edge_use: dict[tuple[int, int], int] = {}
    for q in quads_l.tolist():
        for k in range(4):
            e = (min(q[k], q[(k + 1) % 4]), max(q[k], q[(k + 1) % 4]))
            edge_use[e] = edge_use.get(e, 0) + 1
    stair = np.array([e for e, c in edge_use.items() if c == 1], dtype=np.int64).reshape(-1, 2)

    # Band triangulation: boundary nodes + staircase, no new points.
    nb = len(nuv)
    stair_v = np.unique(stair)
    stair_pos = {int(g): nb + k for k, g in enumerate(stair_v)}
    pts = np.vstack([nuv, guv[gflat[stair_v]]]) if len(stair_v) else nuv
    pslg_segs = np.vstack([segs, np.vectorize(stair_pos.get)(stair)]) if len(stair) else segs
    tri_out = triangle.triangulate({"vertices": pts, "segments": pslg_segs}, "pQ")
    band = tri_out.get("triangles", np.zeros((0, 3), np.int64))
    if len(tri_out["vertices"]) != len(pts):
        # Boundary and staircase crossed: a tighter partition needs a wider margin.
        if margin < 1.5:
            return mesh_partition(surface, face_ids, nodes, cell_size, first_new_node, method, margin + 0.25, match_spacing)
        band = band[np.all(band < len(pts), axis=1)]
    cen = pts[band].mean(axis=1)
    keep = poly.contains_points(cen)
    ci = np.floor((cen[:, 0] - origin[0]) / h[0] + 1e-9).astype(np.int64)
    cj = np.floor((cen[:, 1] - origin[1]) / h[1] + 1e-9).astype(np.int64)
    keep &= np.array([(a, b) not in cells for a, b in zip(ci.tolist(), cj.tolist())], dtype=bool)
    band = band[keep]
    # Counter-clockwise in the flat frame, like the STL winding.
    sa = (pts[band[:, 1], 0] - pts[band[:, 0], 0]) * (pts[band[:, 2], 1] - pts[band[:, 0], 1]) - (
        pts[band[:, 1], 1] - pts[band[:, 0], 1]
    ) * (pts[band[:, 2], 0] - pts[band[:, 0], 0])
    band[sa < 0] = band[sa < 0][:, ::-1]
    band = band[np.abs(sa) > 1e-14 * L * L]

    # Global ids: boundary nodes keep theirs, grid vertices become new nodes.
    to_global = np.concatenate([all_nodes, first_new_node + stair_v]) if len(stair_v) else all_nodes
    tris_g = to_global[band]
    quads_g = first_new_node + quads_l

    # Map the grid vertices back to the surface through their flattened triangle.
    host = tri[gflat]
    b = bary[gflat]
    tri3 = V[faces_l[host]]
    new_points = np.einsum("ij,ijk->ik", b, tri3)
    return Patch(
        new_points=new_points,
        new_faces=face_ids[host],
        quads=quads_g,
        tris=tris_g,
        uv_vertices=uv_r,
        uv_faces=faces_l,
        grid_uv=guv[gflat],
        node_uv=nuv,
        spacing=h,
    )
