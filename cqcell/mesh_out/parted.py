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


def trimmed_pieces(nodes: np.ndarray, struts: np.ndarray, layout: HubLayout, trim: TrimPlan, segments: int) -> int:
    """Separate solids of the trimmed lattice.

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
    mixed = np.minimum.reduceat(part[members], starts) != np.maximum.reduceat(part[members], starts) if len(members) else []
    for a, b in zip(starts[mixed], bounds[1:][mixed]):  # only hubs that hold nodes of two pieces of the graph
        hub = members[a:b]
        for i, u in enumerate(hub):
            for v in hub[i + 1 :]:
                if part[u] == part[v] or np.linalg.norm(nodes[u] - nodes[v]) >= layout.R[u] + layout.R[v]:
                    continue
                small = 4.0 / 3.0 * np.pi * min(layout.R[u], layout.R[v]) ** 3
                if (ball(int(u)) ^ ball(int(v))).volume() > SHARED * small:
                    joins.append((part[u], part[v]))
    k = int(part.max()) + 1 if n else 0
    if joins:
        j = np.asarray(joins)
        _, merged = connected_components(coo_matrix((np.ones(len(j)), (j[:, 0], j[:, 1])), shape=(k, k)), directed=False)
    else:
        merged = np.arange(k)
    return int(len(np.unique(merged[part[used]])))
