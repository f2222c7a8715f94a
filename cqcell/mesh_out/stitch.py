"""The printable lattice mesh, built node by node and stitched, without one global boolean.

A strut's polygonal tube meets its node sphere in an exact ring, because the
tube's axis passes through the sphere's centre. So most of the lattice needs
no boolean at all:

* a *clean* node (a sphere whose strut holes are disjoint, alone in its hub)
  is the convex hull of points on its sphere plus the rings where its struts
  leave it, with the ring caps removed;
* a *paired* node, whose struts cross outside the sphere in separable
  pairs (:mod:`cqcell.truss.crossings`), is such a hull too, with each
  pair's two tubes cut at their bisector plane, where they share vertices
  (:mod:`.crossings`);
* a strut between two rings is a tube of ``2 * segments`` triangles;
* every other hub (touching spheres, overlapping holes, no spheres) is a
  small manifold3d union of its spheres and half-struts, which end in the
  strut's cut ring at the middle of its free length. That ring's vertices
  are computed once and given to both sides, so they match exactly.

Ring vertices are shared by index, so the pieces join into one closed
surface with every edge used twice. The caller checks the result; a failed
stitch falls back to one batch union.
"""

from __future__ import annotations

import dataclasses
import functools
import logging

import manifold3d as m3
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..geometry import cross_rows, exact_rows
from ..truss.clear_cuts import MERGE_SHARE, cleared_layout
from ..truss.crossings import crossing_pairs
from ..truss.hubs import HubLayout, clean_nodes, end_rings
from ..truss.trim import TrimPlan, crosses
from .crossings import mirrored_circles, paired_ends, strip_faces

log = logging.getLogger(__name__)


class StitchError(RuntimeError):
    """The stitched mesh could not be assembled; use the batch union.

    ``overlapping`` counts the struts that overlap another strut of their
    node along their whole free length (:func:`~cqcell.truss.clear_cuts.cleared_layout`'s
    blocked struts), the usual cause.
    """

    def __init__(self, message: str, overlapping: int = 0) -> None:
        super().__init__(message)
        self.overlapping = overlapping


def polygon_scale(segments: int) -> float:
    """Circumradius over radius of a regular n-gon with the circle's area."""
    return float(np.sqrt(2 * np.pi / (segments * np.sin(2 * np.pi / segments))))


def strut_frames(d: np.ndarray) -> np.ndarray:
    """(m, 3, 3) orthonormal frames with columns x, y, z = the unit direction ``d`` (m, 3)."""
    helper = np.where(np.abs(d[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    x = np.cross(d, helper)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(d, x)
    return np.stack([x, y, d], axis=2)


def sphere_points(segments: int) -> tuple[np.ndarray, float]:
    """Quasi-uniform unit-sphere points (Fibonacci) at about the ring spacing, and the radius scale that gives their hull the sphere's volume."""
    n = max(32, int(round(segments**2 / 2.7)))
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i
    rho = np.sqrt(1 - z**2)
    pts = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])
    scale = (4.0 / 3.0 * np.pi / ConvexHull(pts).volume) ** (1.0 / 3.0)
    return pts, float(scale)


class _Builder:
    def __init__(self) -> None:
        self.blocks: list[np.ndarray] = []
        self.faces: list[np.ndarray] = []
        self.n = 0

    def add_vertices(self, v: np.ndarray) -> np.ndarray:
        idx = np.arange(self.n, self.n + len(v))
        self.blocks.append(v)
        self.n += len(v)
        return idx

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.vstack(self.blocks), np.vstack(self.faces).astype(np.int64)


def stitched_lattice(
    nodes: np.ndarray,
    struts: np.ndarray,
    radii_ends: np.ndarray,
    layout: HubLayout,
    with_nodes: bool,
    segments: int = 24,
    engine=None,
    trim: TrimPlan | None = None,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Vertices and triangles of the lattice surface.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    layout : HubLayout
        Spheres, cut points and hubs, as the B-rep uses them.
    with_nodes : bool
    segments : int
        Sides of each strut's polygon.
    engine : cqcell.engine.Engine or None
        Where the hub unions run, in chunks, once there are enough; None: here.
        An engine whose cluster has not started lends its side process a
        share of the hulls and unions instead, when they would take a second or more.
    trim : TrimPlan or None
        Cuts at the cells' envelope: its nodes become union hubs, each piece
        cut before the union; a strut in the envelope is a half prism whose
        flat side lies in its axis plane, so its two hubs share one half ring.

    Returns
    -------
    vertices : (v, 3) float
    faces : (f, 3) int
        Outward wound.
    stats : dict
        ``clean_nodes``, ``union_hubs``, ``side_share`` (the largest share of a
        round's hulls and unions that the side process built), ``struts_merged_into_hubs`` (struts
        whose cut ring a hub's other pieces overlapped, so that the hubs at
        both ends became one), ``struts_overlapping_a_neighbour`` (struts
        that overlap another strut of their node along their whole free
        length, so that only merging their hubs joins them), and
        ``first_union_face``: faces from there on
        come from boolean unions (the others have no needles).
    """
    n = segments
    k = polygon_scale(n)
    p, q = nodes[struts[:, 0]], nodes[struts[:, 1]]
    h = layout.length
    u = (q - p) / h[:, None]
    F = strut_frames(u)
    ang = 2 * np.pi * np.arange(n) / n
    circle = np.cos(ang)[None, :, None] * F[:, None, :, 0] + np.sin(ang)[None, :, None] * F[:, None, :, 1]  # (m, n, 3)
    if trim is not None and trim.axis_planes.any():
        circle = _sector_rings(circle, u, trim, n)
    unit, ks = sphere_points(n)
    gap = 2 * np.pi / n  # angular sample spacing on the sphere

    # Ring of each strut end on its sphere: axial distance t from the node with rho(t)^2 + t^2 = Rs^2.
    Rs = ks * layout.R
    t_end, rho_end = end_rings(struts, k * radii_ends, Rs, h)
    clean = clean_nodes(len(nodes), struts, layout.labels, h, u, t_end, rho_end, 0.02 * gap) if with_nodes else np.zeros(len(nodes), bool)
    if trim is not None:
        clean &= ~trim.forced
    # A cut ring inside another strut of its node would move in the hub union: cut where the struts part.
    # On the thin-walled vase this took the struts that failed so from 15,125 of 29,836 to 175.
    layout, moved, blocked = cleared_layout(nodes, struts, radii_ends, layout, k)
    overlapping = int(np.count_nonzero(blocked))
    layout = dataclasses.replace(layout, labels=layout.labels.copy())  # hubs may be merged below
    paired, partner, circle = _pairs(nodes, struts, radii_ends, layout, clean, u, t_end, rho_end, k, gap, circle, trim, with_nodes)
    rounds = _Rounds()
    merged_struts = 0
    for _ in range(8):
        split = layout.split(struts)
        try:
            pairs = {e: o for e, o in partner.items() if paired[struts[e]]}
            v, f, stats = _assemble(
                nodes,
                struts,
                radii_ends,
                layout,
                clean,
                paired,
                pairs,
                split,
                u,
                circle,
                unit,
                gap,
                Rs,
                t_end,
                rho_end,
                k,
                n,
                rounds,
                engine,
                trim,
            )
            if paired.any():
                v, f = _referenced(v, f)  # the ring vertices of paired ends that lie inside the other tube
            return (
                v,
                f,
                stats
                | {
                    "struts_merged_into_hubs": merged_struts,
                    "cut_points_moved": moved,
                    "struts_overlapping_a_neighbour": overlapping,
                    "side_share": max(rounds.shares),
                },
            )
        except _NodeFailed as exc:
            clean[exc.nodes] = paired[exc.nodes] = False  # build them as unions instead
        except _HubFailed as exc:
            # A cut ring that another piece of its hub overlaps cannot be kept: the strut goes whole into
            # one hub with the node at its other end, and only that hub is united again. That is a local
            # repair; when a large share of the struts fail, merging would grow hubs into most of the lattice.
            if len(exc.struts) > MERGE_SHARE * len(struts):
                raise StitchError(
                    f"the cut rings of {len(exc.struts)} of {len(struts)} struts overlapped their hubs", overlapping
                ) from None
            labels = layout.labels
            for s in exc.struts:
                a, b = labels[struts[s, 0]], labels[struts[s, 1]]
                labels[labels == b] = a
            merged = np.isin(labels, labels[struts[exc.struts].ravel()])
            clean[merged] = paired[merged] = False
            merged_struts += len(exc.struts)
    raise StitchError("node hulls or hub unions kept failing", overlapping)


def _pairs(nodes, struts, radii_ends, layout, clean, u, t_end, rho_end, k, gap, circle, trim, with_nodes):
    """Nodes built as hulls with crossing pairs, their pairs, and the ring frames mirrored for them."""
    paired = np.zeros(len(nodes), dtype=bool)
    if not with_nodes:
        return paired, {}, circle
    cut = np.einsum("ij,ij->i", layout.M - nodes[struts[:, 0]], u)
    paired, partner = crossing_pairs(
        len(nodes), struts, layout.labels, layout.length, u, t_end, rho_end, k * radii_ends, cut, 0.02 * gap, clean, -np.inf
    )
    if trim is not None:
        paired &= ~trim.forced
        paired[struts[trim.axis_planes > 0].ravel()] = False  # their rings are sectors, not mirror images
    partner = {e: o for e, o in partner.items() if paired[struts[e]]}
    circle, unpaired = mirrored_circles(circle, u, struts, partner, t_end, rho_end)
    paired[unpaired] = False
    return paired, {e: o for e, o in partner.items() if paired[struts[e]]}, circle


def _referenced(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``v`` without the vertices no face uses, and ``f`` renumbered."""
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    if used.all():
        return v, f
    new = np.cumsum(used) - 1
    return v[used], new[f]


@dataclasses.dataclass
class _Rounds:
    """What a retry of the assembly keeps from the rounds before it."""

    unions: dict = dataclasses.field(default_factory=dict)  # hub unions by their pieces: a retry unites only the hubs it changed
    hulls: dict = dataclasses.field(default_factory=dict)  # clean nodes' hull triangles, which a retry does not change
    shares: list = dataclasses.field(default_factory=list)  # of each round's hulls and unions, what the side process built


class _NodeFailed(Exception):
    def __init__(self, nodes: list[int]) -> None:
        self.nodes = nodes


class _HubFailed(Exception):
    def __init__(self, struts: list[int]) -> None:
        self.struts = struts


def _sector_rings(circle: np.ndarray, u: np.ndarray, trim: TrimPlan, n: int) -> np.ndarray:
    """``circle`` with the struts in the envelope as the part of their ring that their axis planes keep.

    One axis plane keeps a half ring: n points on the half circle, both ends
    on the plane. Two (a strut along an envelope edge) keep a sector: the
    axis point, then n - 1 points on its arc. Either way both hubs of the
    strut share that ring, and its polygon stays convex.
    """
    out = circle.copy()
    for s in np.flatnonzero(trim.axis_planes).tolist():
        w = trim.strut_cuts[s][0][0, :3]
        v = np.cross(w, u[s])  # v x w = u: the same turning sense as the full ring
        lo, hi = 0.0, np.pi
        for cut in trim.strut_cuts[s][1 : trim.axis_planes[s]]:
            phi = np.arctan2(cut[0, :3] @ w, cut[0, :3] @ v)
            lo, hi = max(lo, phi - np.pi / 2), min(hi, phi + np.pi / 2)
        if hi - lo > np.pi - 1e-9:
            theta = np.linspace(lo, hi, n)
            out[s] = np.cos(theta)[:, None] * v + np.sin(theta)[:, None] * w
        else:
            theta = np.linspace(lo, hi, n - 1)
            out[s, 0] = 0.0
            out[s, 1:] = np.cos(theta)[:, None] * v + np.sin(theta)[:, None] * w
    return out


def _assemble(
    nodes,
    struts,
    radii_ends,
    layout,
    clean,
    paired,
    partner,
    split,
    u,
    circle,
    unit,
    gap,
    Rs,
    t_end,
    rho_end,
    k,
    n,
    rounds,
    engine=None,
    trim=None,
):
    unions, hulls = rounds.unions, rounds.hulls
    mesh = _Builder()
    rho_m = k * layout.r_M
    m = len(struts)
    direct = clean | paired  # nodes built as hulls
    pe = paired_ends(nodes, struts, u, t_end, rho_end, circle, partner)
    # Vertex blocks: a ring on the sphere at each hull's end, a cut ring at M for struts touching a union hub,
    # and the paired ends' generator starts and cusps.
    end_ring = np.full((m, 2, n), -1, dtype=np.int64)
    cut_ring = np.full((m, n), -1, dtype=np.int64)
    for e, sign in ((0, 1.0), (1, -1.0)):
        sel = np.flatnonzero(direct[struts[:, e]])
        c = nodes[struts[sel, e]]
        pts = c[:, None, :] + sign * t_end[sel, e, None, None] * u[sel, None, :] + rho_end[sel, e, None, None] * circle[sel]
        end_ring[sel, e] = mesh.add_vertices(pts.reshape(-1, 3)).reshape(-1, n)
    needs_cut = split & ~(direct[struts[:, 0]] & direct[struts[:, 1]])
    sel = np.flatnonzero(needs_cut)
    cut_pts = np.zeros((m, n, 3))
    cut_pts[sel] = layout.M[sel, None, :] + rho_m[sel, None, None] * circle[sel]
    cut_ring[sel] = mesh.add_vertices(cut_pts[sel].reshape(-1, 3)).reshape(-1, n)
    base = mesh.add_vertices(pe.points)[0] if len(pe.points) else 0
    ring_xyz = np.vstack(mesh.blocks) if mesh.blocks else np.zeros((0, 3))
    # Hull nodes' strut ends, by node: their hulls are built below.
    inc_s = np.concatenate([np.arange(m), np.arange(m)])
    inc_e = np.concatenate([np.zeros(m, np.int64), np.ones(m, np.int64)])
    inc_v = np.concatenate([struts[:, 0], struts[:, 1]])
    keep = direct[inc_v]
    inc_s, inc_e, inc_v = inc_s[keep], inc_e[keep], inc_v[keep]
    order = np.argsort(inc_v, kind="stable")
    inc_s, inc_e, inc_v = inc_s[order], inc_e[order], inc_v[order]
    bounds = np.flatnonzero(np.r_[True, inc_v[1:] != inc_v[:-1], True]) if len(inc_v) else np.zeros(1, np.int64)
    known = np.array([int(v) in hulls for v in inc_v[bounds[:-1]]], dtype=bool)  # hulls of an earlier round
    hulls_n = int(np.count_nonzero(~known))
    # Hub unions go to the workers first, or a share of them and of the hulls to the side process; the rest is built here.
    by_hub = _hub_pieces(nodes, struts, radii_ends, layout, direct, split, circle, k)
    workers = engine if _workers_help(engine) else None
    beside = engine if workers is None and engine is not None and not engine.started else None  # no dask workers at work
    hull_seconds = _HULL_POINT_SECONDS * hulls_n * (len(inc_v) * n // max(len(known), 1) + len(unit) // 2)
    unions_done, share, side = _start_unions(
        workers, by_hub, unions, nodes, struts, radii_ends, layout, circle, cut_pts, k, n, trim, beside, hull_seconds
    )
    side_from = hulls_n - int(round(share * hulls_n))  # clean nodes from here on go to the side process
    rounds.shares.append(round(share, 3))

    # Tubes between the two rings each strut shows outside its hubs; a paired end's generators may start on its pair's plane.
    start = np.where(direct[struts[:, 0], None], end_ring[:, 0], cut_ring)
    stop = np.where(direct[struts[:, 1], None], end_ring[:, 1], cut_ring)
    start = np.where(pe.start[:, 0] >= 0, base + pe.start[:, 0], start)
    stop = np.where(pe.start[:, 1] >= 0, base + pe.start[:, 1], stop)
    has = split & (start[:, 0] >= 0) & (stop[:, 0] >= 0) & (start[:, 0] != stop[:, 0])
    cusped = (pe.extra >= 0).any(axis=(1, 2))
    S, E = start[has & ~cusped], stop[has & ~cusped]
    S1, E1 = np.roll(S, -1, axis=1), np.roll(E, -1, axis=1)
    mesh.faces.append(np.stack([S, S1, E], axis=2).reshape(-1, 3))
    mesh.faces.append(np.stack([S1, E1, E], axis=2).reshape(-1, 3))
    if cusped.any():
        sel = has & cusped
        ex = np.where(pe.extra[sel] >= 0, base + pe.extra[sel], -1)
        mesh.faces.append(strip_faces(start[sel], stop[sel], ex[:, 0], ex[:, 1]))
    cusps_of = _cusps_by_node(pe.cusps, base)

    # Hull nodes: hull of sphere points, rings and cusps, caps removed.
    failed: list[int] = []
    blocks = []  # per block of nodes: what stays here to place the hull, and the hull's triangles (or their task)
    pending: list = []
    aside: list = []
    again: list = []
    todo = np.cumsum(~known) - 1  # each new hull's place among the new ones
    # The side process's nodes (the last ones) are prepared and sent first, so that it builds them while this
    # process builds its own; they are placed last all the same.
    count = len(bounds) - 1
    split = int(np.searchsorted(todo, side_from)) if hulls_n > side_from else count
    task = None
    for i in [*range(split, count), *range(split)]:
        if i < split and aside and task is None:  # sent after the side's unions: placed after this process's own unions
            task = side.submit(hull_faces, [item for *_, item in aside], n)
        b0, b1 = bounds[i], bounds[i + 1]
        v = int(inc_v[b0])
        s_idx, e_idx = inc_s[b0:b1], inc_e[b0:b1]
        dirs = np.where((e_idx == 0)[:, None], u[s_idx], -u[s_idx])
        alpha = np.arctan2(rho_end[s_idx, e_idx], t_end[s_idx, e_idx])
        near = (unit @ dirs.T > np.cos(alpha + 0.5 * gap)[None, :]).any(axis=1)
        samples = nodes[v] + Rs[v] * unit[~near]
        fixed, lab, caps = _rims(v, s_idx, e_idx, end_ring, pe.start, cusps_of, n)
        if known[i]:
            again.append((i, v, samples, fixed))
            continue
        local = np.vstack([ring_xyz[fixed], samples])
        (aside if i >= split else pending).append((v, samples, fixed, (local, lab, caps, nodes[v])))
        if len(pending) == _HULL_BLOCK:
            blocks.append(_start_hulls(workers, pending, n))
            pending = []
    if aside and task is None:
        task = side.submit(hull_faces, [item for *_, item in aside], n)
    if pending:
        blocks.append(_start_hulls(workers, pending, n))
    # Hulls of earlier rounds first, so that the vertices come in the same order whichever process built the new ones.
    again = [meta for _, *meta in sorted(again, key=lambda a: a[0])]
    _place(mesh, again, [hulls[v] for v, *_ in again], hulls, failed)
    for meta, hulls_of in blocks:
        _place(mesh, meta, hulls_of(), hulls, failed)
    unions_done()  # kept for a retry, whose unchanged hubs are not united again
    if aside:
        _place(mesh, [(v, samples, fixed) for v, samples, fixed, _ in aside], task.result(), hulls, failed)
    if failed:
        raise _NodeFailed(failed)
    # Every other hub: a manifold union of its spheres and half-struts, joined at the cut rings.
    first_union_face = sum(len(f) for f in mesh.faces)
    hubs = _stitch_hubs(mesh, struts, by_hub, cut_ring, cut_pts, unions)
    used = np.unique(struts)
    stats = {
        "clean_nodes": int(np.count_nonzero(clean[used])),
        "paired_nodes": int(np.count_nonzero(paired[used])),
        "union_hubs": hubs,
        "first_union_face": first_union_face,
    }
    return mesh.arrays() + (stats,)


def _cusps_by_node(cusps: np.ndarray, base: int) -> dict[int, np.ndarray]:
    """Per paired node, its pairs' rows of :attr:`~.crossings.PairedEnds.cusps`, with the cusps as global vertex indices."""
    rows = cusps.copy()
    rows[:, 1:3] += base
    order = np.argsort(rows[:, 0], kind="stable")
    rows = rows[order]
    bounds = np.flatnonzero(np.r_[True, rows[1:, 0] != rows[:-1, 0], True]) if len(rows) else np.zeros(1, np.int64)
    return {int(rows[a, 0]): rows[a:b] for a, b in zip(bounds[:-1], bounds[1:])}


def _rims(v, s_idx, e_idx, end_ring, start, cusps_of, n) -> tuple[np.ndarray, np.ndarray, int]:
    """The rim points of one hull node's holes: global vertex indices (p,), their hole labels (p,) or (p, 2), and the cap count.

    A clean node's rims are its rings; each ring's cap is ``n - 2`` hull triangles. A paired
    end keeps the ring vertices on its side of the pair's plane, and both ends of a pair share its two cusps
    (labelled with both holes), so the pair's two caps are ``kept`` triangles each.
    """
    ring_idx = end_ring[s_idx, e_idx]  # (j, n)
    j = len(s_idx)
    if v not in cusps_of:
        return ring_idx.ravel(), np.repeat(np.arange(j), n), j * (n - 2)
    kept = start[s_idx, e_idx] < 0  # (j, n)
    cut = ~kept.all(axis=1)
    lab = np.repeat(np.arange(j), kept.sum(axis=1))
    rows = cusps_of[v]
    pos = {(int(s), int(e)): q for q, (s, e) in enumerate(zip(s_idx, e_idx))}
    qa = np.array([pos[(int(r[3]), int(r[4]))] for r in rows])
    qb = np.array([pos[(int(r[5]), int(r[6]))] for r in rows])
    fixed = np.r_[ring_idx[kept], rows[:, 1], rows[:, 2]]
    lab2 = np.column_stack([np.r_[lab, qa, qa], np.r_[lab, qb, qb]])
    caps = int(np.count_nonzero(kept)) - 2 * int(np.count_nonzero(~cut))
    return fixed, lab2, caps


def _place(mesh: _Builder, meta: list, tris: list, hulls: dict, failed: list[int]) -> None:
    """Add each hull node's hull to ``mesh``: ``meta`` holds (node, samples, rim indices), ``tris`` its triangles or None.

    Every hull is kept in ``hulls`` for a retry; a node without one goes into ``failed``.
    """
    for (v, samples, fixed), tri in zip(meta, tris, strict=True):
        hulls[v] = tri
        if tri is None:
            failed.append(v)  # qhull failed, a point fell inside the hull, or a ring cap was not one facet
            continue
        glob = np.r_[fixed, mesh.add_vertices(samples)]
        mesh.faces.append(glob[tri])


_HULL_BLOCK = 2048  # clean nodes per block, and per task when there are workers enough (see _MIN_TASK_WORKERS)


def hull_faces(items: list[tuple[np.ndarray, np.ndarray, int, np.ndarray]], segments: int) -> list[np.ndarray | None]:
    """Each hull node's hull without its hole caps, wound outwards: triangles (t, 3) into its points, or None.

    ``items`` holds, per node, its points (the rim points of its holes
    first, then the sphere samples), the hole of each rim point ((r,) int,
    or (r, 2) for a pair's cusps, which lie on both its holes' rims), how
    many cap triangles its holes span, and its centre (3,). A cap triangle
    has all three corners on one hole's rim. None means that qhull failed,
    that a point fell inside the hull, or that the caps were not as many:
    the node is then built as a union. An engine task.
    """
    out: list[np.ndarray | None] = []
    for local, rim, caps, centre in items:
        two = rim.ndim == 2
        label = np.r_[rim, np.full((len(local) - len(rim),) + rim.shape[1:], -1)]
        try:
            # Joggled ("QJ"): every point lies on the hull, and merging the rings' coplanar facets took half of
            # qhull's time (10,000 struts: 2.5 s against 5.1 s, the same triangle counts). The joggle is seeded alike
            # in every run, so the mesh stays the same; the caps are found from the labels, not from merged facets.
            tri = ConvexHull(local, qhull_options="QJ").simplices
        except QhullError:
            out.append(None)
            continue
        lab = label[tri]
        if two:
            cap = np.zeros(len(tri), dtype=bool)
            for q in (lab[:, 0, 0], lab[:, 0, 1]):
                cap |= (q >= 0) & ((lab[:, :, 0] == q[:, None]) | (lab[:, :, 1] == q[:, None])).all(axis=1)
        else:
            cap = (lab[:, 0] >= 0) & (lab[:, 0] == lab[:, 1]) & (lab[:, 1] == lab[:, 2])
        if not np.bincount(tri.ravel(), minlength=len(local)).all() or np.count_nonzero(cap) != caps:
            out.append(None)
            continue
        tri = tri[~cap]
        a, b, c = local[tri[:, 0]], local[tri[:, 1]], local[tri[:, 2]]
        flip = np.einsum("ij,ij->i", cross_rows(b - a, c - a), (a + b + c) / 3 - centre) < 0
        tri[flip] = tri[flip][:, ::-1]
        out.append(tri)
    return out


def _workers_help(engine) -> bool:
    """True when the hulls and unions are worth sending: an engine of at least :data:`_MIN_TASK_WORKERS` workers."""
    return engine is not None and not engine.serial and engine.nworkers() >= _MIN_TASK_WORKERS


def _start_hulls(workers, pending: list, n: int) -> tuple[list, object]:
    """Hulls of one block of clean nodes: as a task on ``workers`` (an engine, or None), else here at once."""
    meta = [(v, samples, fixed) for v, samples, fixed, _ in pending]
    items = [item for *_, item in pending]
    if workers is None or len(pending) < _HULL_BLOCK:
        tris = hull_faces(items, n)  # now, so that the block's points are not held to the end
        return meta, lambda: tris
    return meta, workers.submit(hull_faces, items, n).result


def _prism(ring0: np.ndarray, ring1: np.ndarray) -> m3.Manifold:
    """Closed prism between two (n, 3) rings of the same angular frame, ring0 -> ring1 along +axis."""
    v = np.vstack([ring0, ring1])
    return m3.Manifold(m3.Mesh64(vert_properties=v.astype(np.float64), tri_verts=_prism_triangles(len(ring0))))


@functools.cache
def _prism_triangles(n: int) -> np.ndarray:
    """(4 n - 4, 3) uint32: the sides and both end fans of a prism on two n-rings; a hub union builds thousands."""
    j = np.arange(n)
    j1 = (j + 1) % n
    side = np.r_[np.column_stack([j, j1, n + j]), np.column_stack([j1, n + j1, n + j])]
    fan = np.arange(1, n - 1)
    bottom = np.column_stack([np.zeros(n - 2, np.int64), fan + 1, fan])
    top = np.column_stack([np.full(n - 2, n), n + fan, n + fan + 1])
    tri = np.vstack([side, bottom, top]).astype(np.uint32)
    tri.flags.writeable = False
    return tri


def _hub_pieces(nodes, struts, radii_ends, layout, clean, split, circle, k) -> dict[int, dict]:
    """Every hub with a node not built as a hull: its nodes, half-struts (strut, sign, start, radius) and whole struts."""
    used = np.unique(struts)
    hubs_of = layout.labels
    by_hub: dict[int, dict] = {}
    for v in used[~clean[used]].tolist():
        by_hub.setdefault(int(hubs_of[v]), {"nodes": [], "stubs": [], "whole": []})["nodes"].append(v)
    for s in range(len(struts)):
        a, b = int(struts[s, 0]), int(struts[s, 1])
        ha = int(hubs_of[a])
        if not split[s]:
            if ha in by_hub:
                by_hub[ha]["whole"].append(s)
            continue
        for v, sign, start, r_start in ((a, 1.0, layout.A[s], layout.r_A[s]), (b, -1.0, layout.B[s], layout.r_B[s])):
            if not clean[v]:
                by_hub[int(hubs_of[v])]["stubs"].append((s, sign, start, r_start))
    return by_hub


def _hub_key(hub: dict) -> tuple:
    return (tuple(hub["nodes"]), tuple(s for s, *_ in hub["stubs"]), tuple(hub["whole"]))


def _hub_spec(hub: dict, nodes, struts, radii_ends, layout, circle, cut_pts, k, trim=None) -> tuple[list, list]:
    """What one hub's union needs, as plain arrays.

    Spheres are (centre (3,), radius, cuts) and prisms (ring0 (n, 3), ring1 (n, 3), cuts); a cut is (j, 4) planes
    (:class:`~cqcell.truss.trim.TrimPlan`), here only those that reach the piece.
    """
    tol = 1e-6 * float(np.median(layout.length))

    def cuts_of(s, ring0, ring1, r0, r1):
        if trim is None:
            return []
        cuts = trim.strut_cuts[s][trim.axis_planes[s] :]  # the axis planes are in the rings already
        c0, c1 = ring0.mean(axis=0), ring1.mean(axis=0)
        return [c for c in cuts if crosses(c, c0, c1, r0, r1, tol)]

    spheres = []
    if layout.R.any():
        for v in hub["nodes"]:
            cuts = [] if trim is None else trim.sphere_cuts(v, nodes[v], float(layout.R[v]), tol)
            spheres.append((nodes[v], float(layout.R[v]), cuts))
    prisms = []
    for s, sign, start, r_start in hub["stubs"]:
        ring_s = start + k * r_start * circle[s]
        r0, r1 = (r_start, layout.r_M[s]) if sign > 0 else (layout.r_M[s], r_start)
        pair = (ring_s, cut_pts[s]) if sign > 0 else (cut_pts[s], ring_s)
        prisms.append((*pair, cuts_of(s, *pair, k * r0, k * r1)))
    for s in hub["whole"]:
        a, b = struts[s]
        pair = (nodes[a] + k * radii_ends[s, 0] * circle[s], nodes[b] + k * radii_ends[s, 1] * circle[s])
        prisms.append((*pair, cuts_of(s, *pair, k * radii_ends[s, 0], k * radii_ends[s, 1])))
    return spheres, prisms


def trimmed_manifold(part: m3.Manifold, cuts: list[np.ndarray], centre: np.ndarray, size: float) -> m3.Manifold:
    """``part`` less what its cuts remove; a cut (j, 4) keeps the union of {x : n·x ≥ c} over its rows."""
    for cut in cuts:
        if len(cut) == 1:
            part = part.trim_by_plane(cut[0, :3].tolist(), float(cut[0, 3]))
            continue
        removed = m3.Manifold.cube([2 * size] * 3, True).translate(np.asarray(centre, float).tolist())
        for row in cut:
            removed = removed.trim_by_plane((-row[:3]).tolist(), float(-row[3]))
        part = part - removed
    return part


@functools.cache
def _unit_ball(segments: int) -> tuple[m3.Manifold, float]:
    """The polyhedral unit sphere of ``segments`` round, and the scale that gives it the sphere's volume."""
    sphere = m3.Manifold.sphere(1.0, segments)
    return sphere, (4.0 / 3.0 * np.pi / sphere.volume()) ** (1.0 / 3.0)


def node_ball(centre: np.ndarray, r: float, cuts: list, segments: int) -> m3.Manifold:
    """A node sphere as every mesh of the lattice builds it: a polyhedron with the sphere's volume, less what ``cuts`` remove."""
    unit, scale = _unit_ball(segments)
    ball = unit.scale([scale * r] * 3).translate(np.asarray(centre, float).tolist())
    return trimmed_manifold(ball, cuts, centre, 2 * r) if cuts else ball


def unite_hubs(specs: list[tuple[list, list]], segments: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The manifold union of each hub's spheres and prisms: vertices (v, 3) float and triangles (t, 3) int; an engine task."""
    out = []
    for spheres, prisms in specs:
        parts = []
        for c, r, *rest in spheres:
            parts.append(node_ball(c, r, rest[0] if rest else [], segments))
        for r0, r1, *rest in prisms:
            piece = _prism(r0, r1)
            if rest and rest[0]:
                c0, c1 = r0.mean(axis=0), r1.mean(axis=0)
                piece = trimmed_manifold(piece, rest[0], 0.5 * (c0 + c1), float(np.linalg.norm(c1 - c0)) + 2 * float(np.abs(r0 - c0).max()))
            parts.append(piece)
        m = m3.Manifold.batch_boolean(parts, m3.OpType.Add).to_mesh64()
        out.append((np.asarray(m.vert_properties)[:, :3], np.asarray(m.tri_verts, dtype=np.int64)))
    return out


_MIN_TASK_HUBS = 256  # fewer unions are computed here: they take about 30 ms each, a worker's start about 2 s
# manifold3d's unions already use a second core here, and the hulls run here meanwhile: on 2 cores, 2 workers
# gave no gain (23.0 s against 22.6 s for the STL of 10,800 struts with 1,716 union hubs).
_MIN_TASK_WORKERS = 3


def _start_unions(
    workers, by_hub: dict, unions: dict, nodes, struts, radii_ends, layout, circle, cut_pts, k, n, trim=None, beside=None, other_seconds=0.0
):
    """Send the unions of the hubs not in ``unions`` to ``workers`` (an engine, or None: here), or a share to a side process.

    ``beside`` is the engine whose side process (:meth:`~cqcell.engine.Engine.side`) may take a share of
    the unions and of ``other_seconds`` of other work, when there is enough. Returns a callable that
    stores the unions in ``unions`` when done, the share the side process takes, and that process (or None).
    """
    missing = [(key, hub) for hub in by_hub.values() if (key := _hub_key(hub)) not in unions]
    specs = [_hub_spec(hub, nodes, struts, radii_ends, layout, circle, cut_pts, k, trim) for _, hub in missing]
    keys = [key for key, _ in missing]
    if workers is None:
        pieces = np.cumsum([0] + [len(a) + len(b) for a, b in specs])  # (len(specs) + 1,): pieces before each spec, and all
        seconds = _UNION_PIECE_SECONDS * int(pieces[-1]) + other_seconds
        side = beside.side((__name__,)) if beside is not None and seconds >= _SIDE_MIN_SECONDS else None
        share = side_share(seconds, side.age()) if side is not None else 0.0
        # The side's unions are the last ones, a share of their pieces (merged hubs are far larger than the rest).
        cut = min(int(np.searchsorted(pieces, (1.0 - share) * pieces[-1])), len(specs)) if share > 0 else len(specs)
        task = side.submit(unite_hubs, specs[cut:], n) if cut < len(specs) else None

        def here():
            unions.update(zip(keys[:cut], unite_hubs(specs[:cut], n), strict=True))
            if task is not None:
                unions.update(zip(keys[cut:], task.result(), strict=True))

        return here, share, side
    if len(specs) < _MIN_TASK_HUBS:
        return lambda: unions.update(zip(keys, unite_hubs(specs, n), strict=True)), 0.0, None
    # Chunks of neighbouring hubs (the graph's node order follows the cells), a few per worker.
    parts = min(len(specs) // 32, 4 * workers.nworkers())
    bounds = np.linspace(0, len(specs), parts + 1).astype(int)
    batch = workers.start_map(unite_hubs, [specs[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)], segments=n)

    def finish():
        try:
            unions.update(zip(keys, [u for chunk in batch.wait() for u in chunk], strict=True))
        except BaseException:
            batch.cancel()
            raise

    return finish, 0.0, None


#: Seconds per point of a clean node's hull (qhull and its bookkeeping: 2,970 nodes of 255 points took 2.5 s).
_HULL_POINT_SECONDS = 3.3e-6
#: Seconds per piece of a hub union (822 unions of 10,440 spheres and prisms took 10.2 s).
_UNION_PIECE_SECONDS = 1.0e-3
#: Below this much work the side process is not worth a message. Its answers come this late, and a process just
#: started is ready after about this long: spawning it and importing this module took 1.0 s.
_SIDE_MIN_SECONDS, _SIDE_LATENCY, _SIDE_START = 1.0, 0.2, 1.0


def side_share(seconds: float, age: float) -> float:
    """The share of ``seconds`` of divisible work for a side process started ``age`` seconds ago: half, less its latency, or none."""
    if seconds < _SIDE_MIN_SECONDS:
        return 0.0
    late = _SIDE_LATENCY + max(0.0, _SIDE_START - age)
    return max(0.0, 0.5 - late / (2 * seconds))


def _stitch_hubs(mesh, struts, by_hub: dict, cut_ring, cut_pts, unions: dict) -> int:
    """Add every hub's union to ``mesh``, its cut rings shared by index with the tubes; returns how many."""
    failed: list[int] = []
    for hub in by_hub.values():
        V, T = unions[_hub_key(hub)]
        rings = [s for s, *_ in hub["stubs"]]
        glob = np.full(len(V), -1, dtype=np.int64)
        ring_label = np.full(len(V), -1, dtype=np.int64)
        before = len(failed)
        found = exact_rows(V, cut_pts[rings]) if rings else np.zeros((0, cut_pts.shape[1]), np.int64)  # (r, n)
        for s, i in zip(rings, found, strict=True):
            if (i < 0).any():
                failed.append(s)  # a cut ring vertex moved in the union
                continue
            glob[i] = cut_ring[s]
            ring_label[i] = s
        lab = ring_label[T]
        cap = (lab[:, 0] >= 0) & (lab[:, 0] == lab[:, 1]) & (lab[:, 1] == lab[:, 2])
        caps = np.bincount(lab[cap, 0], minlength=len(struts)) if cap.any() else np.zeros(len(struts), np.int64)
        failed.extend(s for s in rings if caps[s] != cut_pts.shape[1] - 2 and s not in failed)  # a cut ring cap was re-triangulated
        if len(failed) > before:
            continue
        T = T[~cap]
        rest = np.flatnonzero(glob < 0)
        glob[rest] = mesh.add_vertices(V[rest])
        mesh.faces.append(glob[T])
    if failed:
        raise _HubFailed(sorted(set(failed)))
    return len(by_hub)
