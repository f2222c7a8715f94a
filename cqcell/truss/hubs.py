"""Where each strut leaves its node spheres, and which nodes share a hub.

The B-rep and the printable mesh are both built node by node. A node's
*hub* is its sphere plus the half-struts that start there, cut at the middle
of each strut's free length (the part outside both spheres). Nodes whose
spheres touch, or that a very short strut joins, share one hub. Both
builders take this layout from here. The printable mesh moves the cut of a
strut that another strut of its node still overlaps there
(:mod:`cqcell.truss.clear_cuts`); the B-rep cuts at the middle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .nodes import node_radii

HOLE_MARGIN = 0.005
"""Radians between strut holes on a sphere built face by face; any gap is valid B-rep."""


@dataclass(frozen=True)
class HubLayout:
    """Per-node spheres and per-strut cut points.

    Attributes
    ----------
    R : (n,) float
        Sphere radius per node (zeros without spheres).
    A, B : (m, 3) float
        Where each strut's half-struts start: just inside the sphere at its
        first (A) and second (B) node.
    M : (m, 3) float
        The cut point, the middle of the free length (:func:`~cqcell.truss.clear_cuts.cleared_layout` moves some).
    r_A, r_B, r_M : (m,) float
        Strut radius at A, B and M (they differ for graded struts).
    length : (m,) float
    free : (m,) float
        Length between A and B.
    labels : (n,) int
        Hub of each node.
    parted : int
        Nodes whose spheres grew past their size to part their strut holes (:mod:`~cqcell.truss.layout`).
    """

    R: np.ndarray
    A: np.ndarray
    B: np.ndarray
    M: np.ndarray
    r_A: np.ndarray
    r_B: np.ndarray
    r_M: np.ndarray
    length: np.ndarray
    free: np.ndarray
    labels: np.ndarray
    parted: int = 0

    def split(self, struts: np.ndarray) -> np.ndarray:
        """(m,) bool: struts cut between two hubs (the others lie inside one hub)."""
        return self.labels[struts[:, 0]] != self.labels[struts[:, 1]]


def hub_layout(
    nodes: np.ndarray, struts: np.ndarray, radii_ends: np.ndarray, with_nodes: bool, node_scale: float, R: np.ndarray | None = None
) -> HubLayout:
    """Spheres, cut points and hub groups of a lattice.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    with_nodes : bool
        Spheres at the nodes; without them half-struts start at the node.
    node_scale : float
        Smallest sphere radius over the node's largest strut radius.
    R : (n,) float or None
        Sphere radii to use instead of :func:`~cqcell.truss.nodes.node_radii`'s.
    """
    if R is None:
        R = node_radii(nodes, struts, radii_ends, node_scale) if with_nodes else np.zeros(len(nodes))
    p, q = nodes[struts[:, 0]], nodes[struts[:, 1]]
    length = np.linalg.norm(q - p, axis=1)
    u = (q - p) / length[:, None]
    if with_nodes:
        ra, rb = radii_ends[:, 0], radii_ends[:, 1]
        Ra, Rb = R[struts[:, 0]], R[struts[:, 1]]
        # Start 0.2 r inside the sphere so the boolean sees a real overlap.
        oa = np.maximum(0.0, np.sqrt(np.maximum(Ra**2 - ra**2, 0.0)) - 0.2 * ra)
        ob = np.maximum(0.0, np.sqrt(np.maximum(Rb**2 - rb**2, 0.0)) - 0.2 * rb)
    else:
        oa = ob = np.zeros(len(struts))
    free = length - oa - ob
    A = p + oa[:, None] * u
    B = q - ob[:, None] * u
    M = 0.5 * (A + B)
    t_m = (oa + 0.5 * free) / length
    r_m = (1 - t_m) * radii_ends[:, 0] + t_m * radii_ends[:, 1]
    r_a = radii_ends[:, 0] + (oa / length) * (radii_ends[:, 1] - radii_ends[:, 0])
    r_b = radii_ends[:, 1] + (ob / length) * (radii_ends[:, 0] - radii_ends[:, 1])
    min_free = 0.05 * float(np.median(length))
    labels = _groups(nodes, struts, R if with_nodes else np.full(len(nodes), 1e-12), free, min_free)
    return HubLayout(R, A, B, M, r_a, r_b, r_m, length, free, labels)


def _groups(nodes, struts, R, free, min_free) -> np.ndarray:
    """(n,) int: hub of each node; nodes whose spheres touch, or that a too short strut joins, share one."""
    n = len(nodes)
    short = struts[free < min_free]
    pairs = cKDTree(nodes).query_pairs(2.0 * R.max(), output_type="ndarray")
    if len(pairs):
        dist = np.linalg.norm(nodes[pairs[:, 0]] - nodes[pairs[:, 1]], axis=1)
        pairs = pairs[dist < (R[pairs[:, 0]] + R[pairs[:, 1]]) * 1.0001]
    edges = np.vstack([short.reshape(-1, 2), pairs.reshape(-1, 2)])
    g = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, labels = connected_components(g, directed=False)
    return labels


def merged(labels: np.ndarray, struts: np.ndarray) -> np.ndarray:
    """(n,) int: ``labels`` with the two hubs of each of ``struts`` (k, 2) int made one, numbered from 0."""
    if not len(struts):
        return labels
    k = int(labels.max()) + 1
    pairs = labels[struts]
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(k, k))
    _, comp = connected_components(g, directed=False)
    return comp[labels]


def pieces(n_nodes: int, struts: np.ndarray, labels: np.ndarray) -> int:
    """How many separate solids a lattice makes: struts join their nodes, and so does a hub (touching spheres).

    Parameters
    ----------
    n_nodes : int
    struts : (m, 2) int
    labels : (n,) int
        Hub of each node (:attr:`HubLayout.labels`).
    """
    used = np.unique(struts)
    first = np.full(labels.max() + 1, -1, dtype=np.int64)
    first[labels[used][::-1]] = used[::-1]  # one node per hub, to tie the hub's other nodes to
    ties = np.stack([used, first[labels[used]]], axis=1)
    edges = np.vstack([struts, ties])
    g = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n_nodes, n_nodes))
    _, comp = connected_components(g, directed=False)
    return int(len(np.unique(comp[used])))


def end_rings(struts: np.ndarray, radii_ends: np.ndarray, R: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each strut's surface meets its end spheres.

    A strut's axis passes through its nodes, so its cylinder (or cone) meets
    a node sphere in one circle: at axial distance ``t`` from the node, with
    radius ``rho`` and ``rho(t)^2 + t^2 = R^2``.

    Parameters
    ----------
    struts : (m, 2) int
    radii_ends : (m, 2) float
        Strut radius at each end.
    R : (n,) float
        Sphere radius per node.
    length : (m,) float

    Returns
    -------
    t, rho : (m, 2) float
        Axial distance from the node and circle radius, at each end.
    """
    t = np.zeros((len(struts), 2))
    rho = np.zeros((len(struts), 2))
    for e, (a, b) in enumerate(((radii_ends[:, 0], radii_ends[:, 1]), (radii_ends[:, 1], radii_ends[:, 0]))):
        Rn = R[struts[:, e]]
        slope = (b - a) / length
        qa, qb, qc = 1 + slope**2, 2 * a * slope, a**2 - Rn**2
        t[:, e] = (-qb + np.sqrt(np.maximum(qb**2 - 4 * qa * qc, 0.0))) / (2 * qa)
        rho[:, e] = a + slope * t[:, e]
    return t, rho


def _ends_sorted(struts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every strut end, grouped by node: ``(strut, end)`` rows (2m, 2), their nodes (2m,), and where each node's run starts, then 2m."""
    m = len(struts)
    ends = np.column_stack([np.tile(np.arange(m), 2), np.repeat([0, 1], m)])
    nodes_of = np.concatenate([struts[:, 0], struts[:, 1]])
    order = np.argsort(nodes_of, kind="stable")
    ends, nodes_of = ends[order], nodes_of[order]
    return ends, nodes_of, np.flatnonzero(np.r_[True, nodes_of[1:] != nodes_of[:-1], True]) if m else np.zeros(1, np.int64)


def ends_by_node(struts: np.ndarray):
    """Yield, node by node, the strut ends that meet there.

    Yields
    ------
    node : int
    ends : (k, 2) int
        ``(strut, end)`` rows; ``end`` is 0 at the strut's first node.
    """
    ends, nodes_of, bounds = _ends_sorted(struts)
    for s, e in zip(bounds[:-1], bounds[1:]):
        yield int(nodes_of[s]), ends[s:e]


def holes_by_node(struts: np.ndarray, u: np.ndarray, t: np.ndarray, rho: np.ndarray):
    """Yield, node by node, where its struts leave its sphere.

    Parameters
    ----------
    struts : (m, 2) int
    u : (m, 3) float
        Unit strut directions, first node to second.
    t, rho : (m, 2) float
        End circles, from :func:`end_rings`.

    Yields
    ------
    node : int
    dirs : (k, 3) float
        Unit directions of the node's k struts, leaving the node.
    alpha : (k,) float
        Angular radius of each strut's hole on the sphere.
    ends : (k, 2) int
        The ``(strut, end)`` of each hole (:func:`ends_by_node`).
    """
    for v, se in ends_by_node(struts):
        dirs = u[se[:, 0]] * np.where(se[:, 1] == 0, 1.0, -1.0)[:, None]
        yield v, dirs, np.arctan2(rho[se[:, 0], se[:, 1]], t[se[:, 0], se[:, 1]]), se


def hole_slack_blocks(struts: np.ndarray, u: np.ndarray, t: np.ndarray, rho: np.ndarray, block: int = 4096):
    """Yield, for blocks of nodes at once, the angles between each node's holes and the gaps between their rims.

    Each node's holes are padded to the block's largest count. A negative gap means the two holes overlap.

    Parameters
    ----------
    struts : (m, 2) int
    u : (m, 3) float
    t, rho : (m, 2) float
        End circles, from :func:`end_rings`.
    block : int
        Nodes per block.

    Yields
    ------
    nodes : (b,) int
        In increasing order, as :func:`holes_by_node` yields them.
    ends : (b, k, 2) int
        The ``(strut, end)`` of each hole; -1 in the padding.
    sep, slack : (b, k, k) float
        Radians between the holes' axes, and between their rims; inf on the diagonal and in the padding.
    """
    ends, nodes_of, bounds = _ends_sorted(struts)
    first, counts = bounds[:-1], np.diff(bounds)
    slot = np.arange(len(nodes_of)) - np.repeat(first, counts)
    for b0 in range(0, len(first), block):
        b1 = min(b0 + block, len(first))
        lo, hi = bounds[b0], bounds[b1]
        k = int(counts[b0:b1].max())
        row = np.repeat(np.arange(b1 - b0), counts[b0:b1])
        padded = np.full((b1 - b0, k, 2), -1, dtype=np.int64)
        padded[row, slot[lo:hi]] = ends[lo:hi]
        s, e = ends[lo:hi, 0], ends[lo:hi, 1]
        dirs = np.zeros((b1 - b0, k, 3))
        dirs[row, slot[lo:hi]] = u[s] * np.where(e == 0, 1.0, -1.0)[:, None]
        alpha = np.zeros((b1 - b0, k))
        alpha[row, slot[lo:hi]] = np.arctan2(rho[s, e], t[s, e])
        sep = np.arccos(np.clip(np.einsum("bij,bkj->bik", dirs, dirs), -1, 1))
        valid = padded[:, :, 0] >= 0
        sep[~(valid[:, :, None] & valid[:, None, :])] = np.inf
        idx = np.arange(k)
        sep[:, idx, idx] = np.inf
        yield nodes_of[first[b0:b1]], padded, sep, sep - alpha[:, :, None] - alpha[:, None, :]


def clean_nodes(
    n: int, struts: np.ndarray, labels: np.ndarray, length: np.ndarray, u: np.ndarray, t: np.ndarray, rho: np.ndarray, margin: float
) -> np.ndarray:
    """(n,) bool: nodes whose union with their struts needs no boolean.

    Such a node is alone in its hub, its strut holes on the sphere are
    disjoint with at least ``margin`` (radians) between them, and each of
    its struts is long enough to leave room for both end circles. Its
    surface is then the sphere with one circular hole per strut.

    Parameters
    ----------
    n : int
        Number of nodes.
    struts : (m, 2) int
    labels : (n,) int
        Hub of each node.
    length : (m,) float
    u : (m, 3) float
        Unit strut directions, first node to second.
    t, rho : (m, 2) float
        End circles, from :func:`end_rings`.
    margin : float
    """
    clean = np.zeros(n, dtype=bool)
    used = np.unique(struts)
    sizes = np.bincount(labels, minlength=n)
    clean[used] = sizes[labels[used]] == 1
    clean[struts[t.sum(axis=1) > 0.98 * length].ravel()] = False
    for v, _, _, slack in hole_slack_blocks(struts, u, t, rho):
        clean[v[(slack < margin).any(axis=(1, 2))]] = False
    return clean
