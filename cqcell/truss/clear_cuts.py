"""Cut points that clear the other struts of a node.

A strut is cut between its two hubs at the middle of its free length
(:func:`cqcell.truss.hubs.hub_layout`). Where two struts leave a node at a
small angle, as in thinned or squeezed cells, they still overlap there: the
cut ring lies inside the other strut, and the pieces on either side of it
overlap as well. Beyond a certain distance from the node they are apart:
a point of strut *i* at axial distance ``t`` lies at least
``t sin(theta) - rho_i`` from the axis of strut *j*, so the two polygonal
tubes (circumradii ``rho_i``, ``rho_j``) are disjoint from

    t_sep = (rho_i + rho_j) / sin(min(theta, 90°)).

A strut whose cut lies nearer a node than that is cut further out, where
it clears the struts of both its nodes, if there is such a place between
them. Struts with no such place keep their cut; the caller merges their
two hubs.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .hubs import HubLayout, ends_by_node

#: Extra distance, as a share of t_sep, so that the cut ring does not just touch the other strut.
MARGIN = 0.05
#: Largest share of the struts whose two hubs the STL merges one by one; beyond it, merging would grow hubs into
#: most of the lattice, and the STL unites everything in one batch instead.
MERGE_SHARE = 0.10


def cleared_layout(
    nodes: np.ndarray, struts: np.ndarray, radii_ends: np.ndarray, layout: HubLayout, scale: float
) -> tuple[HubLayout, int, np.ndarray]:
    """``layout`` with each strut's cut point moved, where needed and possible, past the struts it overlaps.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    layout : HubLayout
    scale : float
        Circumradius over radius of the struts' polygons.

    Returns
    -------
    layout : HubLayout
        ``M`` and ``r_M`` replaced for the struts that moved; the others keep theirs.
    moved : int
        How many cut points moved.
    blocked : (m,) bool
        Struts whose cut another strut of a node overlaps, with no clear
        place to move it to: their two hubs have to be one (the B-rep merges
        them; the STL merges the hubs whose union shows it).
    """
    h = layout.length
    p = nodes[struts[:, 0]]
    t_m, lo_a, hi_a = _room(nodes, struts, radii_ends, layout, scale)
    inside = (t_m < lo_a) | (t_m > hi_a)
    move = inside & (lo_a <= hi_a)
    blocked = inside & (lo_a > hi_a)
    if not move.any():
        return layout, 0, blocked
    t = np.clip(t_m, lo_a, hi_a)[move]
    u = (nodes[struts[move, 1]] - p[move]) / h[move, None]
    M = layout.M.copy()
    M[move] = p[move] + t[:, None] * u
    w = t / h[move]
    r_M = layout.r_M.copy()
    r_M[move] = (1 - w) * radii_ends[move, 0] + w * radii_ends[move, 1]
    return dataclasses.replace(layout, M=M, r_M=r_M), int(np.count_nonzero(move)), blocked


def _room(nodes: np.ndarray, struts: np.ndarray, radii_ends: np.ndarray, layout: HubLayout, scale: float) -> tuple:
    """Each strut's cut and the span where a cut clears both nodes' struts, as axial distances from its first node, (m,) each."""
    lo = _clearance(nodes, struts, radii_ends, layout, scale)  # (m, 2): axial distance from each node
    t_a = np.linalg.norm(layout.A - nodes[struts[:, 0]], axis=1)
    t_m = t_a + 0.5 * layout.free  # the middle of the free length, from the first node
    # The ring stays outside both spheres too: A and B lie 0.2 r inside them.
    lo_a = np.maximum(lo[:, 0], t_a + 0.4 * layout.r_A)
    hi_a = np.minimum(layout.length - lo[:, 1], t_a + layout.free - 0.4 * layout.r_B)
    return t_m, lo_a, hi_a


def _clearance(nodes: np.ndarray, struts: np.ndarray, radii_ends: np.ndarray, layout: HubLayout, scale: float) -> np.ndarray:
    """(m, 2) float: how far from each of its nodes a strut's cut must lie to clear that node's other struts.

    Zero where no other strut at that node comes near.
    """
    h = layout.length
    u = (nodes[struts[:, 1]] - nodes[struts[:, 0]]) / h[:, None]
    rho = scale * radii_ends.max(axis=1)
    lo = np.zeros((len(struts), 2))
    for _, ends in ends_by_node(struts):
        if len(ends) < 2:
            continue
        s, e = ends[:, 0], ends[:, 1]
        dirs = u[s] * np.where(e == 0, 1.0, -1.0)[:, None]
        cos = np.clip(dirs @ dirs.T, -1.0, 1.0)
        sin = np.where(cos > 0, np.sqrt(np.maximum(1.0 - cos**2, 0.0)), 1.0)  # beyond 90° the half-lines only part further
        need = (rho[s][:, None] + rho[s][None, :]) / np.maximum(sin, 1e-12) * (1 + MARGIN)
        np.fill_diagonal(need, 0.0)
        lo[s, e] = need.max(axis=1)
    return lo
