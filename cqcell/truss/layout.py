"""The lattice's hub layout, with the spheres of would-be boolean nodes grown until their strut holes part.

:func:`~cqcell.truss.hubs.hub_layout` sizes each sphere to hold where its
struts overlap, up to a cap (:func:`~cqcell.truss.nodes.node_radii`). A node
whose holes still overlap there is built face by face only when they
overlap in separable pairs (:mod:`~cqcell.truss.crossings`); every other
such node costs a boolean hub, in the B-rep (about half a second each) and
in the mesh. Here those nodes, and only those, get the smallest sphere that
parts their holes (:func:`~cqcell.truss.nodes.parted_radii`), so that the
B-rep, the STL, the 3MF beams and the report's viewer all see the same
spheres.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .crossings import crossing_pairs
from .hubs import HOLE_MARGIN, HubLayout, clean_nodes, end_rings, hub_layout
from .nodes import parted_radii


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
    paired, _ = crossing_pairs(n, struts, layout.labels, layout.length, u, t, rho, radii_ends, cut, HOLE_MARGIN)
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
