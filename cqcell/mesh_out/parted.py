"""How many solids a trimmed lattice makes: touching node spheres join pieces only while their trimmed parts still meet.

Untrimmed, two pieces of the lattice's graph whose node spheres overlap are
one solid (:func:`cqcell.truss.hubs.pieces`). The trim cuts can take away
where they overlapped: in a wall thinner than two layers, the layers from
its two faces meet in its middle, and each is cut back to its own far
offset there, so the two print as separate pieces. The trimmed mesh then
has more shells than the untrimmed count, and was wrongly refused.

Here each pair of touching spheres from different pieces of the graph is
cut as the mesh cuts it (:func:`~cqcell.mesh_out.stitch.node_ball`), and the
pieces join only where the two cut spheres still share volume. Struts of
different pieces that overlap are not counted: where they join pieces the
mesh has fewer shells than this count, and its check refuses it.

A hub that held the touching spheres is split between the pieces as well,
so that each boolean hub unites only what touches: the cut spheres of two
parted pieces would meet face to face on the plane that parts them. No
strut joins two pieces of the graph, so no strut changes from whole to cut.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..truss.hubs import HubLayout
from ..truss.trim import TrimPlan
from .stitch import node_ball

#: Cut spheres sharing less than this share of the smaller sphere's volume only touch (cuts at one plane): they do not join.
SHARED = 1e-6


def _components(n: int, edges: np.ndarray) -> np.ndarray:
    """(n,) int: the connected component of each of ``n`` nodes joined by ``edges`` (e, 2) int."""
    g = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    return connected_components(g, directed=False)[1]


def trimmed_hubs(nodes: np.ndarray, struts: np.ndarray, layout: HubLayout, trim: TrimPlan, segments: int) -> tuple[np.ndarray, int]:
    """Hubs split between the pieces that the cuts part, and how many separate solids the trimmed lattice makes.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    layout : HubLayout
        Its ``labels`` (n,) join touching spheres into hubs, ``R`` (n,) are the sphere radii.
    trim : TrimPlan
        Its node cuts, as the hub unions take them.
    segments : int
        Segments round a sphere, as the mesh is built.

    Returns
    -------
    labels : (n,) int
        Hub of each node: ``layout.labels`` itself where no hub holds nodes of two pieces of the graph.
    pieces : int
    """
    n = len(nodes)
    used = np.unique(struts)
    if not len(used):
        return layout.labels, 0
    part = _components(n, struts)  # pieces of the graph: struts alone
    order = np.lexsort((part[used], layout.labels[used]))
    members = used[order]  # by hub, then by piece
    starts = np.flatnonzero(np.r_[True, np.diff(layout.labels[members]) != 0])
    ends = np.r_[starts[1:], len(members)]
    mixed = part[members[starts]] != part[members[ends - 1]]
    if not mixed.any():
        return layout.labels, int(len(np.unique(part[used])))
    tol = 1e-6 * float(np.median(layout.length))  # as the hub unions filter their cuts
    balls: dict[int, object] = {}

    def ball(v: int):
        if v not in balls:
            r = float(layout.R[v])
            balls[v] = node_ball(nodes[v], r, trim.sphere_cuts(v, nodes[v], r, tol), segments)
        return balls[v]

    joins = []  # pairs of nodes of different pieces whose cut spheres still share volume
    for a, b in zip(starts[mixed], ends[mixed]):
        hub = members[a:b]
        for i, u in enumerate(hub):
            for v in hub[i + 1 :]:
                if part[u] == part[v] or np.linalg.norm(nodes[u] - nodes[v]) >= layout.R[u] + layout.R[v]:
                    continue
                small = 4.0 / 3.0 * np.pi * min(layout.R[u], layout.R[v]) ** 3
                if (ball(int(u)) ^ ball(int(v))).volume() > SHARED * small:
                    joins.append((u, v))
    joins = np.asarray(joins, dtype=np.int64).reshape(-1, 2)
    # A hub keeps together its nodes of one piece (struts may join them) and the pairs that still share volume.
    same = (layout.labels[members[1:]] == layout.labels[members[:-1]]) & (part[members[1:]] == part[members[:-1]])
    ties = np.column_stack([members[:-1][same], members[1:][same]])
    labels = _components(n, np.vstack([ties, joins]))
    pieces = _components(n, np.vstack([struts, joins]))
    return labels.astype(layout.labels.dtype), int(len(np.unique(pieces[used])))
