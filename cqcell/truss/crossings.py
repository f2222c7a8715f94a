"""Nodes where two struts cross outside the sphere, in pairs that need no boolean.

Two cylinders of equal radius r whose axes meet at the node centre at an
angle theta cross in one half-ellipse in their bisector plane. It reaches
``k = r / tan(theta / 2)`` along each axis, and its tip lies outside the
sphere of radius R when the two strut holes on the sphere overlap. The
node sphere grows to swallow such crossings only up to
:func:`cqcell.truss.nodes.node_radii`'s cap (3 r), so narrow pairs (the
thesis cell's 31 to 39 degree struts) stick out. Where every overlap at a
node joins just two holes, the union of sphere and struts still has a known
boundary: the sphere with one two-arc hole per pair, and each strut's side
face bounded by its ring arc and the shared half-ellipse
(:mod:`cqcell.cad.crossing` builds it).
"""

from __future__ import annotations

import numpy as np

from .hubs import hole_slack, holes_by_node

_CLEAR = 1e-4  # radians by which a pair's holes must overlap: less leaves an ellipse arc near the tolerances
_ROOM = 0.05  # of the strut's length kept between a crossing's tip and the strut's other end or cut


def crossing_pairs(
    n: int,
    struts: np.ndarray,
    labels: np.ndarray,
    length: np.ndarray,
    u: np.ndarray,
    t: np.ndarray,
    rho: np.ndarray,
    radii_ends: np.ndarray,
    cut: np.ndarray,
    margin: float,
    clean: np.ndarray | None = None,
    min_overlap: float = _CLEAR,
) -> tuple[np.ndarray, dict[tuple[int, int], tuple[int, int]]]:
    """Nodes whose overlapping strut holes all come in separable pairs, and the pairs.

    Parameters
    ----------
    n : int
        Number of nodes.
    struts : (m, 2) int
    labels : (n,) int
        Hub of each node (:func:`cqcell.truss.hubs.hub_layout`).
    length : (m,) float
    u : (m, 3) float
        Unit strut directions, first node to second.
    t, rho : (m, 2) float
        End circles (:func:`cqcell.truss.hubs.end_rings`).
    radii_ends : (m, 2) float
    cut : (m,) float
        Axial distance of each strut's cut point from its first node.
    margin : float
        Radians kept between holes that do not overlap.
    clean : (n,) bool or None
        Nodes already known to be clean (:func:`~cqcell.truss.hubs.clean_nodes` with the same
        ``margin``): their holes do not overlap, so they are not looked at.
    min_overlap : float
        Radians by which a pair's holes must overlap. The B-rep needs a clear
        overlap for its ellipse arcs; the mesh (:mod:`cqcell.mesh_out.crossings`)
        takes any pair nearer than ``margin``, as its mirrored polygons part at the bisector plane.

    Returns
    -------
    paired : (n,) bool
        Nodes with at least one pair, alone in their hub, whose other holes
        are disjoint (with ``margin``) from each other and from the pairs.
    partner : dict
        ``(strut, end) -> (strut, end)`` for both ends of every pair at a
        ``paired`` node; ``end`` is 0 at the strut's first node.
    """
    paired = np.zeros(n, dtype=bool)
    partner: dict[tuple[int, int], tuple[int, int]] = {}
    tip: dict[tuple[int, int], float] = {}  # axial reach of each pair's crossing
    sizes = np.bincount(labels, minlength=n)
    cylinder = np.abs(radii_ends[:, 0] - radii_ends[:, 1]) <= 1e-9 * radii_ends.max(axis=1)
    short = t.sum(axis=1) > 0.98 * length
    for v, dirs, alpha, se in holes_by_node(struts, u, t, rho):
        if (clean is not None and clean[v]) or len(se) < 2 or sizes[labels[v]] != 1 or short[se[:, 0]].any():
            continue
        sep, slack = hole_slack(dirs, alpha)
        near = slack < margin
        if not near.any():
            continue
        if near.sum(axis=1).max() > 1:
            continue  # a hole near two others: a group of three or more
        pairs = np.argwhere(np.triu(near))
        reach = [_reach(i, j, se, sep, slack, radii_ends, cylinder, length, cut, t, min_overlap) for i, j in pairs]
        if all(k is not None for k in reach):
            paired[v] = True
            for (i, j), k in zip(pairs, reach):
                a, b = (int(se[i, 0]), int(se[i, 1])), (int(se[j, 0]), int(se[j, 1]))
                partner[a], partner[b] = b, a
                tip[a] = tip[b] = k
    # A strut paired at both ends needs room for both crossings.
    for s, e in list(partner):
        if e == 0 and (s, 1) in partner and tip[(s, 0)] + tip[(s, 1)] > (1 - 2 * _ROOM) * length[s]:
            paired[struts[s]] = False
    return paired, {k: p for k, p in partner.items() if paired[struts[k[0], k[1]]]}


def _reach(i, j, se, sep, slack, radii_ends, cylinder, length, cut, t, min_overlap=_CLEAR) -> float | None:
    """Axial reach of the half-ellipse where ends ``i`` and ``j`` of one node cross; None if the face-by-face build cannot use it."""
    (si, ei), (sj, ej) = se[i], se[j]
    if not (cylinder[si] and cylinder[sj]):
        return None  # cones cross in a curve that is not planar
    r = radii_ends[si, ei]
    if abs(radii_ends[sj, ej] - r) > 1e-9 * r or slack[i, j] > -min_overlap:
        return None
    k = float(r / np.tan(0.5 * sep[i, j]))
    for s, e in ((si, ei), (sj, ej)):
        # The other end: its ring, or the cut where a boolean hub takes over; the nearer bounds the face.
        far = min(length[s] - t[s, 1 - e], cut[s] if e == 0 else length[s] - cut[s])
        if k > far - _ROOM * length[s]:
            return None
    return k
