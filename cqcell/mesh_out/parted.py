"""How many solids a trimmed lattice makes: touching node spheres join pieces only while their trimmed parts still meet.

Untrimmed, two pieces of the lattice's graph whose node spheres overlap are
one solid (:func:`cqcell.truss.hubs.pieces`). The trim cuts can take away
where they overlapped: in a wall thinner than two layers, the layers from
its two faces meet in its middle, and each is cut back to its own far
offset there, so the two print as separate pieces. The trimmed mesh then
has more shells than the untrimmed count, and was wrongly refused.

Here each pair of touching spheres from different pieces of the graph is
cut as the mesh cuts it (the same polyhedral sphere and planes), and the
pieces join only where the two cut spheres still share volume. Struts of
different pieces that overlap are not counted: where they join pieces the
mesh has fewer shells than this count, and its check refuses it.

A hub that held the touching spheres is split between the pieces as well,
so that each boolean hub unites only what touches: the cut spheres of two
parted pieces would meet face to face on the plane that parts them. No
strut joins two pieces of the graph, so no strut changes from whole to cut.
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..truss.hubs import HubLayout
from ..truss.trim import TrimPlan, sphere_crosses
from .stitch import trimmed_manifold

#: Cut spheres sharing less than this share of the smaller sphere's volume only touch (cuts at one plane): they do not join.
SHARED = 1e-6


def trimmed_hubs(nodes: np.ndarray, struts: np.ndarray, layout: HubLayout, trim: TrimPlan, segments: int) -> tuple[np.ndarray, int]:
    """Hubs split between the pieces that the cuts part, and how many separate solids the trimmed lattice makes.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    layout : HubLayout
        Its ``labels`` (n,) join touching spheres into hubs, ``R`` (n,) are the sphere radii.
    trim : TrimPlan
        Its ``node_cuts`` per node, as :func:`~cqcell.mesh_out.stitch.trimmed_manifold` takes them.
    segments : int
        Segments round a sphere, as the mesh is built.

    Returns
    -------
    labels : (n,) int
        Hub of each node: ``layout.labels`` where nothing parts.
    pieces : int
    """
    n = len(nodes)
    used = np.unique(struts)
    graph = coo_matrix((np.ones(len(struts)), (struts[:, 0], struts[:, 1])), shape=(n, n))
    _, part = connected_components(graph, directed=False)
    joins = []
    order = np.argsort(layout.labels[used], kind="stable")
    members = used[order]
    bounds = np.flatnonzero(np.r_[True, np.diff(layout.labels[members]) != 0, True])
    balls: dict[int, m3.Manifold] = {}
    sphere = m3.Manifold.sphere(1.0, segments)
    scale = (4.0 / 3.0 * np.pi / sphere.volume()) ** (1.0 / 3.0)  # as the hub unions scale it

    def ball(v: int) -> m3.Manifold:
        if v not in balls:
            c, r = nodes[v], float(layout.R[v])
            tol = 1e-6 * r
            cuts = [cut for cut in trim.node_cuts[v] if sphere_crosses(cut, c, r, tol)]
            b = sphere.scale([scale * r] * 3).translate(c.tolist())
            balls[v] = trimmed_manifold(b, cuts, c, 2 * r) if cuts else b
        return balls[v]

    starts = bounds[:-1]
    if not len(members):
        return layout.labels, 0
    mixed = np.minimum.reduceat(part[members], starts) != np.maximum.reduceat(part[members], starts)
    labels = layout.labels.copy()
    fresh = int(labels.max()) + 1
    for a, b in zip(starts[mixed], bounds[1:][mixed]):  # only hubs that hold nodes of two pieces of the graph
        hub = members[a:b]
        # Within the hub, a node stays with the nodes of its own piece (struts may join them) and with any
        # sphere of another piece that its cut sphere still shares volume with.
        side = {int(q): int(q) for q in np.unique(part[hub])}

        def root(q: int) -> int:
            while side[q] != q:
                q = side[q]
            return q

        for i, u in enumerate(hub):
            for v in hub[i + 1 :]:
                if part[u] == part[v] or root(int(part[u])) == root(int(part[v])):
                    continue
                if np.linalg.norm(nodes[u] - nodes[v]) >= layout.R[u] + layout.R[v]:
                    continue
                small = 4.0 / 3.0 * np.pi * min(layout.R[u], layout.R[v]) ** 3
                if (ball(int(u)) ^ ball(int(v))).volume() > SHARED * small:
                    joins.append((part[u], part[v]))
                    side[root(int(part[u]))] = root(int(part[v]))
        roots = sorted({root(q) for q in side})
        for q in roots[1:]:  # the first keeps the hub's label
            labels[hub[[root(int(x)) == q for x in part[hub]]]] = fresh
            fresh += 1
    k = int(part.max()) + 1
    if joins:
        j = np.asarray(joins)
        _, merged = connected_components(coo_matrix((np.ones(len(j)), (j[:, 0], j[:, 1])), shape=(k, k)), directed=False)
    else:
        merged = np.arange(k)
    return labels, int(len(np.unique(merged[part[used]])))
