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

from .hubs import hole_slack_blocks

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
    for v, ends, sep, slack in hole_slack_blocks(struts, u, t, rho):
        near = slack < margin
        holes = ends[:, :, 0] >= 0
        has_short = (short[np.maximum(ends[:, :, 0], 0)] & holes).any(axis=1)
        # At most one near neighbour per hole: the overlaps come in pairs, not in groups of three or more.
        ok = near.any(axis=(1, 2)) & (near.sum(axis=2).max(axis=1) <= 1) & (sizes[labels[v]] == 1) & ~has_short
        if clean is not None:
            ok &= ~clean[v]
        b, i, j = np.nonzero(np.triu(near) & ok[:, None, None])
        if not len(b):
            continue
        a_end, b_end = ends[b, i], ends[b, j]
        reach = _reach(a_end, b_end, sep[b, i, j], slack[b, i, j], radii_ends, cylinder, length, cut, t, min_overlap)
        good = ok.copy()
        np.logical_and.at(good, b, np.isfinite(reach))  # a node pairs when all its pairs do
        keep = good[b]
        paired[v[good]] = True
        for (sa, ea), (sb, eb), k in zip(a_end[keep].tolist(), b_end[keep].tolist(), reach[keep].tolist()):
            partner[(sa, ea)], partner[(sb, eb)] = (sb, eb), (sa, ea)
            tip[(sa, ea)] = tip[(sb, eb)] = k
    # A strut paired at both ends needs room for both crossings.
    for s, e in list(partner):
        if e == 0 and (s, 1) in partner and tip[(s, 0)] + tip[(s, 1)] > (1 - 2 * _ROOM) * length[s]:
            paired[struts[s]] = False
    return paired, {k: p for k, p in partner.items() if paired[struts[k[0], k[1]]]}


def _reach(a, b, sep, slack, radii_ends, cylinder, length, cut, t, min_overlap=_CLEAR) -> np.ndarray:
    """Axial reach of the half-ellipse where the holes of ends ``a`` and ``b`` (p, 2) of one node cross; inf where the face-by-face build cannot use it.

    ``sep`` and ``slack`` (p,) are the pairs' angle and rim gap (:func:`~cqcell.truss.hubs.hole_slack_blocks`).
    """
    (si, ei), (sj, ej) = a.T, b.T
    r = radii_ends[si, ei]
    # Cones cross in a curve that is not planar; unequal radii cross off the bisector.
    usable = cylinder[si] & cylinder[sj] & (np.abs(radii_ends[sj, ej] - r) <= 1e-9 * r) & (slack <= -min_overlap)
    k = r / np.tan(0.5 * sep)
    for s, e in ((si, ei), (sj, ej)):
        # The other end: its ring, or the cut where a boolean hub takes over; the nearer bounds the face.
        far = np.minimum(length[s] - t[s, 1 - e], np.where(e == 0, cut[s], length[s] - cut[s]))
        usable &= k <= far - _ROOM * length[s]
    return np.where(usable, k, np.inf)
