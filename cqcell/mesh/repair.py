"""Quality checks of thesis §3.6 (figure 3.19) and the triangle-pair merge of §5.3.1.

All operations act on global node ids, so a change on a partition boundary is
seen by both partitions and the mesh stays conforming.
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from ..geometry import flip_flat_corners
from .quality import corner_angles, corner_turns, quad_skew_aspect


def merge_triangle_pairs(
    points: np.ndarray,
    tris: np.ndarray,
    tri_normals: np.ndarray,
    max_corner_deviation: float = 40.0,
    max_aspect: float = 2.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge adjacent triangles that form a good convex quad: as many pairs as possible, the best among those.

    A greedy best-first pass strands triangles whose only good partner was
    taken by a slightly better pair; a maximum-cardinality matching on the
    candidate pairs (networkx, Edmonds' blossom), weighted by quad quality,
    does not.

    Parameters
    ----------
    points : (n, 3) float
    tris : (t, 3) int
        Counter-clockwise about ``tri_normals``.
    tri_normals : (t, 3) float
        Surface normal at each triangle.
    max_corner_deviation : float
        Every corner of a merged quad stays within this many degrees of 90.
    max_aspect : float
        Largest aspect ratio (eq 4-6) of a merged quad.

    Returns
    -------
    quads : (m, 4) int
    rest : (t - 2 m, 3) int
        Triangles left unmerged.
    quad_from : (m, 2) int
        The two triangle indices each quad came from.
    """
    if len(tris) < 2:
        return np.zeros((0, 4), np.int64), tris, np.zeros((0, 2), np.int64)
    d = np.stack([tris, np.roll(tris, -1, axis=1)], 2).reshape(-1, 2)
    owner = np.repeat(np.arange(len(tris)), 3)
    local = np.tile(np.arange(3), len(tris))
    key = np.sort(d, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    ks = key[order]
    same = np.flatnonzero(np.all(ks[1:] == ks[:-1], axis=1))
    i1, i2 = order[same], order[same + 1]
    t1, t2 = owner[i1], owner[i2]
    k1 = local[i1]
    k2 = local[i2]
    # tri1 = (a, b, c) with shared edge a->b; tri2's third vertex d.
    a = tris[t1, k1]
    b = tris[t1, (k1 + 1) % 3]
    c = tris[t1, (k1 + 2) % 3]
    dd = tris[t2, (k2 + 2) % 3]
    quads = np.stack([b, c, a, dd], 1)
    nrm = tri_normals[t1] + tri_normals[t2]
    convex = np.all(corner_turns(points, quads, nrm) > 0, axis=1)
    dev = np.max(np.abs(corner_angles(points[quads]) - 90.0), axis=1)
    skew, ar = quad_skew_aspect(points[quads])
    good = convex & (dev <= max_corner_deviation) & (ar <= max_aspect)
    cand = np.flatnonzero(good)
    cost = dev + 10 * (ar - 1)
    graph = nx.Graph()
    for k in cand.tolist():
        # Integer weights keep the matching exact; every weight is positive, so cardinality comes first.
        graph.add_edge(int(t1[k]), int(t2[k]), weight=int(round(1000 * (200.0 - cost[k]))), pair=k)
    # A matching is the union of its components' matchings; the blossom algorithm's cost grows
    # much faster than linearly, so the bands of triangles are matched one at a time.
    matching = set()
    for part in nx.connected_components(graph):
        if len(part) == 2:  # one pair alone, as nine in ten are: it is its own matching
            matching.add(tuple(part))
            continue
        matching |= nx.max_weight_matching(graph.subgraph(part), maxcardinality=True)
    chosen = np.array(sorted(graph.edges[u, v]["pair"] for u, v in matching), dtype=np.int64)
    used = np.zeros(len(tris), dtype=bool)
    used[t1[chosen]] = used[t2[chosen]] = True
    return (
        quads[chosen].reshape(-1, 4),
        tris[~used],
        np.stack([t1[chosen], t2[chosen]], 1).reshape(-1, 2),
    )


def collapse_short_edges(
    points: np.ndarray,
    quads: np.ndarray,
    tris: np.ndarray,
    rank: np.ndarray,
    chains_of: list[frozenset[int]],
    min_length: float,
    elem_normals: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Merge the ends of edges shorter than ``min_length`` (figure 3.19 d-f).

    The end with the higher ``rank`` (corner 2 > boundary 1 > inside 0) is
    kept; a node merges only into one that lies on every boundary line it lies
    on (``chains_of``), so inside nodes merge freely, a boundary node only
    along its own line, and the boundary never cuts a corner. A quad with a collapsed
    edge becomes a triangle and a triangle with one disappears. A collapse
    that would turn any element over is not made.

    Returns
    -------
    quads, tris : arrays
        Updated elements (node ids unchanged; merged nodes are unused).
    quad_data, tri_data : arrays
        ``elem_normals`` rows carried along with their elements.
    mapping : (n,) int
        Node each node was merged into (itself if kept).
    collapsed : int
    """
    n = len(points)
    mapping = np.arange(n)
    qn, tn = elem_normals
    collapsed = 0

    def edges_of(el: np.ndarray) -> np.ndarray:
        return np.stack([el, np.roll(el, -1, axis=1)], 2).reshape(-1, 2) if len(el) else np.zeros((0, 2), np.int64)

    for _ in range(3):
        e = np.unique(np.sort(np.vstack([edges_of(quads), edges_of(tris)]), axis=1), axis=0)
        length = np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1)
        short = np.flatnonzero(length < min_length)
        if short.size == 0:
            break
        touched = np.zeros(n, dtype=bool)
        progress = False
        for k in short[np.argsort(length[short])].tolist():
            u, v = e[k]
            if touched[u] or touched[v] or (rank[u] == 2 and rank[v] == 2):
                continue
            keep, drop = (u, v) if (rank[u], -u) >= (rank[v], -v) else (v, u)
            if not chains_of[drop] <= chains_of[keep]:
                continue
            new_q = np.where(quads == drop, keep, quads)
            new_t = np.where(tris == drop, keep, tris)
            if not _orientation_ok(points, new_q, new_t, qn, tn, drop, keep, quads, tris):
                continue
            quads, tris = new_q, new_t
            mapping[mapping == drop] = keep
            touched[u] = touched[v] = True
            collapsed += 1
            progress = True
        quads, tris, qn, tn = _degenerate_cleanup(quads, tris, qn, tn)
        if not progress:
            break
    return quads, tris, qn, tn, mapping, collapsed


def _orientation_ok(points, new_q, new_t, qn, tn, drop, keep, quads, tris) -> bool:
    """True when no element touching the moved node turns over or goes flat."""
    for new, old, nrm in ((new_q, quads, qn), (new_t, tris, tn)):
        rows = np.flatnonzero(np.any(old == drop, axis=1))
        for r in rows.tolist():
            poly = _dedupe_cycle(new[r])
            if len(poly) < 3:
                continue
            s = corner_turns(points, np.array([poly]), nrm[r : r + 1, :3])
            if np.any(s <= 0):
                return False
    return True


def _dedupe_cycle(row: np.ndarray) -> list[int]:
    out: list[int] = []
    for x in row.tolist():
        if not out or out[-1] != x:
            out.append(x)
    if len(out) > 1 and out[0] == out[-1]:
        out.pop()
    return out


def _degenerate_cleanup(quads, tris, qn, tn):
    """Quads with a repeated node become triangles; triangles with one are dropped."""
    new_t, new_tn, keep_q = [], [], []
    for i, q in enumerate(quads.tolist()):
        poly = _dedupe_cycle(np.array(q))
        if len(poly) == 4:
            keep_q.append(i)
        elif len(poly) == 3:
            new_t.append(poly)
            new_tn.append(qn[i])
    tkeep = np.array([len(set(t)) == 3 for t in tris.tolist()], dtype=bool) if len(tris) else np.zeros(0, bool)
    quads2 = quads[keep_q].reshape(-1, 4)
    qn2 = qn[keep_q].reshape(-1, qn.shape[1])
    tris2 = np.vstack([tris[tkeep].reshape(-1, 3), np.array(new_t, dtype=np.int64).reshape(-1, 3)])
    tn2 = np.vstack([tn[tkeep].reshape(-1, tn.shape[1]), np.array(new_tn).reshape(-1, qn.shape[1])])
    return quads2, tris2, qn2, tn2


def split_flat_quads(
    points: np.ndarray, quads: np.ndarray, qn: np.ndarray, limit: float = 135.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split quads with a corner of ``limit`` degrees or more into two triangles (figure 3.19 g-i).

    The cut runs from the flat corner to its opposite corner, which removes
    the near-straight angle.

    Returns
    -------
    quads, qn : kept quads and their normals
    tris, tn : new triangles and their normals
    """
    if len(quads) == 0:
        return quads, qn, np.zeros((0, 3), np.int64), np.zeros((0, qn.shape[1]))
    ang = corner_angles(points[quads])
    bad = np.max(ang, axis=1) >= limit
    k = np.argmax(ang[bad], axis=1)
    q = quads[bad]
    r = np.arange(len(q))
    t1 = np.stack([q[r, k], q[r, (k + 1) % 4], q[r, (k + 2) % 4]], 1)
    t2 = np.stack([q[r, k], q[r, (k + 2) % 4], q[r, (k + 3) % 4]], 1)
    return quads[~bad], qn[~bad], np.vstack([t1, t2]), np.vstack([qn[bad], qn[bad]])


def flip_flat_triangles(points: np.ndarray, tris: np.ndarray, tn: np.ndarray, limit: float = 135.0) -> tuple[np.ndarray, int]:
    """Fix triangles with a corner of ``limit`` degrees or more (figure 3.19 a-c).

    The edge opposite the flat corner is flipped with the triangle beyond it,
    which breaks that neighbour in two along the flat corner and removes the
    bad element, when both new triangles are better and keep their orientation
    (:func:`cqcell.geometry.flip_flat_corners`).

    Parameters
    ----------
    points : (n, 3) float
    tris : (t, 3) int
    tn : (t, k) float
        Per-triangle data whose first three columns are the reference normal.

    Returns
    -------
    tris : (t, 3) int
    flipped : int
    """
    return flip_flat_corners(points, tris, limit, tn[:, :3])
