"""The lattice's hub layout, with the spheres of would-be boolean nodes grown until their strut holes part.

:func:`~cqcell.truss.hubs.hub_layout` sizes each sphere to hold where its
struts overlap, up to a cap (:func:`~cqcell.truss.nodes.node_radii`). A node
whose holes still overlap there is built face by face only when they
overlap in separable pairs (:mod:`~cqcell.truss.crossings`); every other
such node costs a boolean hub, in the B-rep (about half a second each) and
in the mesh. Here those nodes, and only those, get the smallest sphere that
parts their holes (:func:`parted_radii`), so that the
B-rep, the STL, the 3MF beams and the report's viewer all see the same
spheres.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .crossings import crossing_pairs
from .hubs import HOLE_MARGIN, HubLayout, clean_nodes, end_rings, ends_by_node, hub_layout

PARTING_SCALE = 4.0
"""Largest sphere, in strut radii, that :func:`parted_radii` grows a node to."""
PARTING_GAP = 0.02
"""Radians between the rims of parted holes: four times the B-rep's own margin, so that rounding never joins them."""
END_SHARE = 0.9
"""Share of a strut's length its two end circles may take once a sphere grows (the face-by-face build needs 0.98)."""


def boolean_nodes(nodes: np.ndarray, struts: np.ndarray, radii_ends: np.ndarray, layout: HubLayout) -> np.ndarray:
    """(n,) bool: nodes alone in their hub whose strut holes overlap, other than in separable crossing pairs.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    layout : HubLayout
    """
    n = len(nodes)
    u = (nodes[struts[:, 1]] - nodes[struts[:, 0]]) / layout.length[:, None]
    t, rho = end_rings(struts, radii_ends, layout.R, layout.length)
    clean = clean_nodes(n, struts, layout.labels, layout.length, u, t, rho, HOLE_MARGIN)
    cut = np.einsum("ij,ij->i", layout.M - nodes[struts[:, 0]], u)
    paired, _ = crossing_pairs(n, struts, layout.labels, layout.length, u, t, rho, radii_ends, cut, HOLE_MARGIN, clean)
    alone = np.bincount(layout.labels, minlength=n)[layout.labels] == 1
    used = np.zeros(n, dtype=bool)
    used[struts.ravel()] = True
    return used & alone & ~clean & ~paired


def lattice_layout(nodes: np.ndarray, struts: np.ndarray, radii_ends: np.ndarray, with_nodes: bool, node_scale: float) -> HubLayout:
    """:func:`~cqcell.truss.hubs.hub_layout` with the spheres of :func:`boolean_nodes` grown until their holes part.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    with_nodes : bool
        Spheres at the nodes; without them nothing grows.
    node_scale : float
        Smallest sphere radius over the node's largest strut radius.
    """
    layout = hub_layout(nodes, struts, radii_ends, with_nodes, node_scale)
    if not with_nodes or not len(struts):
        return layout
    grow = boolean_nodes(nodes, struts, radii_ends, layout)
    if not grow.any():
        return layout
    R = parted_radii(nodes, struts, radii_ends, layout.R, grow)
    if np.array_equal(R, layout.R):
        return layout
    grown = hub_layout(nodes, struts, radii_ends, with_nodes, node_scale, R)
    return dataclasses.replace(grown, parted=int(np.count_nonzero(R > layout.R)))


def _parting_radius(dirs: np.ndarray, r: np.ndarray, cap: float) -> float:
    """The smallest sphere radius at which holes of radii ``r`` (k,) around unit ``dirs`` (k, 3) are :data:`PARTING_GAP` apart; inf above ``cap``.

    A strut of radius r leaves a sphere of radius R through a hole of angular radius asin(r / R).
    """
    i, j = np.triu_indices(len(dirs), 1)
    room = np.arccos(np.clip(np.einsum("ij,ij->i", dirs[i], dirs[j]), -1.0, 1.0)) - PARTING_GAP

    def overlap(R: np.ndarray) -> np.ndarray:
        return np.arcsin(np.minimum(r[i] / R, 1.0)) + np.arcsin(np.minimum(r[j] / R, 1.0)) - room

    if (room <= 0).any() or (overlap(np.full(len(i), cap)) > 0).any():
        return np.inf
    lo, hi = np.maximum(r[i], r[j]), np.full(len(i), cap)
    for _ in range(40):  # bisection per pair: overlap falls as R grows
        mid = 0.5 * (lo + hi)
        bad = overlap(mid) > 0
        lo, hi = np.where(bad, mid, lo), np.where(bad, hi, mid)
    return float(hi.max())


def parted_radii(nodes: np.ndarray, struts: np.ndarray, radii_ends: np.ndarray, R: np.ndarray, which: np.ndarray) -> np.ndarray:
    """(n,) float: ``R`` with each node of ``which`` ((n,) bool) grown until its strut holes part, where that is allowed.

    A node grows to at most :data:`PARTING_SCALE` times its largest strut
    radius, and not where its struts would then be too short for their two
    end circles (:data:`END_SHARE`) or its sphere would reach a neighbour's.
    Nodes whose holes already part, and free ends, keep their radius.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    R : (n,) float
        The radii before.
    which : (n,) bool
        The nodes that may grow.
    """
    length = np.linalg.norm(nodes[struts[:, 1]] - nodes[struts[:, 0]], axis=1)
    u = (nodes[struts[:, 1]] - nodes[struts[:, 0]]) / length[:, None]
    out = R.copy()
    for v, ends in ends_by_node(struts):
        if len(ends) < 2 or not which[v]:
            continue
        s, e = ends[:, 0], ends[:, 1]
        r = radii_ends[s, e]
        want = _parting_radius(u[s] * np.where(e == 0, 1.0, -1.0)[:, None], r, PARTING_SCALE * float(r.max()))
        if np.isfinite(want):
            out[v] = max(R[v], want)
    for _ in range(3):
        # A strut whose end circles take most of its length, or whose spheres touch, keeps its ends as they were.
        t, _ = end_rings(struts, radii_ends, out, length)
        grown = (out[struts[:, 0]] > R[struts[:, 0]]) | (out[struts[:, 1]] > R[struts[:, 1]])
        bad = grown & ((t.sum(axis=1) > END_SHARE * length) | (out[struts[:, 0]] + out[struts[:, 1]] >= length))
        if not bad.any():
            break
        back = np.unique(struts[bad].ravel())
        out[back] = R[back]
    return out
