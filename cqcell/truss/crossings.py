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
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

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
    sizes = np.bincount(labels, minlength=n)
    cylinder = np.abs(radii_ends[:, 0] - radii_ends[:, 1]) <= 1e-9 * radii_ends.max(axis=1)
    ends = np.concatenate(
        [
            np.column_stack([np.arange(len(struts)), np.zeros(len(struts), int)]),
            np.column_stack([np.arange(len(struts)), np.ones(len(struts), int)]),
        ]
    )
    nodes_of = np.concatenate([struts[:, 0], struts[:, 1]])
    order = np.argsort(nodes_of, kind="stable")
    bounds = np.flatnonzero(np.r_[True, nodes_of[order][1:] != nodes_of[order][:-1], True])
    short = t.sum(axis=1) > 0.98 * length
    for s0, s1 in zip(bounds[:-1], bounds[1:]):
        idx = order[s0:s1]
        v = int(nodes_of[idx[0]])
        if len(idx) < 2 or sizes[labels[v]] != 1:
            continue
        se = ends[idx]
        sgn = np.where(se[:, 1] == 0, 1.0, -1.0)
        dirs = u[se[:, 0]] * sgn[:, None]
        alpha = np.arctan2(rho[se[:, 0], se[:, 1]], t[se[:, 0], se[:, 1]])
        sep = np.arccos(np.clip(dirs @ dirs.T, -1, 1))
        np.fill_diagonal(sep, np.inf)
        slack = sep - alpha[:, None] - alpha[None, :]
        near = slack < margin
        if not near.any() or short[se[:, 0]].any():
            continue
        _, comp = connected_components(coo_matrix(near.astype(int)), directed=False)
        counts = np.bincount(comp)
        if counts.max() != 2:
            continue
        pairs = [np.flatnonzero(comp == c) for c in np.flatnonzero(counts == 2)]
        if all(_separable(i, j, se, sep, slack, radii_ends, cylinder, length, cut, t) for i, j in pairs):
            paired[v] = True
            for i, j in pairs:
                a, b = (int(se[i, 0]), int(se[i, 1])), (int(se[j, 0]), int(se[j, 1]))
                partner[a], partner[b] = b, a
    # A strut paired at both ends needs room for both crossings.
    for (s, e), _ in list(partner.items()):
        if e == 0 and (s, 1) in partner:
            r = radii_ends[s, 0]
            ka = r / np.tan(0.5 * _angle(partner, s, 0, u, struts))
            kb = r / np.tan(0.5 * _angle(partner, s, 1, u, struts))
            if ka + kb > (1 - 2 * _ROOM) * length[s]:
                for v in (struts[s, 0], struts[s, 1]):
                    paired[v] = False
    return paired, {k: p for k, p in partner.items() if paired[struts[k[0], k[1]]]}


def _angle(partner, s: int, e: int, u: np.ndarray, struts: np.ndarray) -> float:
    s2, e2 = partner[(s, e)]
    d1 = u[s] * (1.0 if e == 0 else -1.0)
    d2 = u[s2] * (1.0 if e2 == 0 else -1.0)
    return float(np.arccos(np.clip(d1 @ d2, -1, 1)))


def _separable(i, j, se, sep, slack, radii_ends, cylinder, length, cut, t) -> bool:
    """Whether ends ``i`` and ``j`` of one node cross in a half-ellipse that the face-by-face build can use."""
    (si, ei), (sj, ej) = se[i], se[j]
    if not (cylinder[si] and cylinder[sj]):
        return False  # cones cross in a curve that is not planar
    r = radii_ends[si, ei]
    if abs(radii_ends[sj, ej] - r) > 1e-9 * r or slack[i, j] > -_CLEAR:
        return False
    k = r / np.tan(0.5 * sep[i, j])
    for s, e in ((si, ei), (sj, ej)):
        # The other end: its ring, or the cut where a boolean hub takes over; the nearer bounds the face.
        far = min(length[s] - t[s, 1 - e], cut[s] if e == 0 else length[s] - cut[s])
        if k > far - _ROOM * length[s]:
            return False
    return True
