"""Three-, five- and six-sided partitions as n structured quads, on the surface's one interval assignment.

An n-sided partition is split from a centre point to the midpoints of its
sides (:mod:`cqcell.mesh.ngon`): quad k stands on corner k, between the
first part of side k, the last part of side k - 1 and the spokes to their
split points. Its opposite sides need equal counts, so side k takes
s_{k-1} + s_{k+1} segments, where s_j is the count of spoke j. The spokes
join the boundary lines as unknowns of the interval assignment
(:func:`~cqcell.mesh.patches.interval_counts`), so every n-gon's sides are
counted with the rest of the surface, and the split point of side k is its
s_{k-1}-th node from corner k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Flattening
from ..surface.topology import Surface
from .boundary import BoundaryNodes, loop_nodes
from .coons import numbered_patch
from .grid import Patch
from .ngon import split_at
from .optimise import optimise_quads
from .partition import Partitions
from .patches import chain_of_pairs, corner_positions, corner_sides, lift_patch, node_uv, ring_run, single_loops
from .quality import loop_area

SIDES = (3, 5, 6)
"""Corner counts split this way; four-sided partitions are plain patches."""


@dataclass(frozen=True)
class NgonSides:
    """One n-sided partition.

    Attributes
    ----------
    partition : int
    corners : (n,) int
        Surface vertices at the corners, in the partition's winding order.
    chains : list of n lists of int
        Boundary lines along each side, from corner k to corner k + 1.
    spoke_lengths : (n,) float
        Estimated length of each spoke, from the centre to side k's midpoint.
    """

    partition: int
    corners: tuple[int, ...]
    chains: list[list[int]]
    spoke_lengths: np.ndarray


def find_ngons(
    surface: Surface, parts: Partitions, nodes: BoundaryNodes, method: Flattening, flat: dict, skip: set[int]
) -> list[NgonSides]:
    """The partitions with one boundary loop and 3, 5 or 6 corners (none in ``skip``), and their sides (``flat`` as in :func:`~cqcell.mesh.patches.single_loops`)."""
    pair_chain = chain_of_pairs(nodes)
    found = []
    for p, ring, puv in single_loops(surface, parts, nodes, method, flat, skip):
        got = corner_sides(ring, puv, nodes, pair_chain)
        if got is None or len(got[0]) not in SIDES:
            continue
        at, sides = got
        mids = np.array([split_at(nodes.points[ring_run(ring, at, k)], 0.5)[0][-1] for k in range(len(at))])
        spokes = np.linalg.norm(mids - mids.mean(axis=0), axis=1)
        found.append(NgonSides(p, tuple(int(nodes.ref[ring[i]]) for i in at), sides, spokes))
    return found


def ngon_constraints(ngons: list[NgonSides], first_spoke: int) -> tuple[list[tuple[list[int], list[int]]], np.ndarray]:
    """The interval equalities of ``ngons``, with their spokes numbered from ``first_spoke`` on.

    Returns
    -------
    equal : list of (list of int, list of int)
        Side k's boundary lines against spokes k - 1 and k + 1.
    spoke_lengths : (s,) float
        Length of every spoke, in number order.
    """
    equal, lengths = [], []
    at = first_spoke
    for ng in ngons:
        n = len(ng.corners)
        for k in range(n):
            equal.append((list(ng.chains[k]), [at + (k - 1) % n, at + (k + 1) % n]))
        lengths.append(ng.spoke_lengths)
        at += n
    return equal, (np.concatenate(lengths) if lengths else np.zeros(0))


def spoke_counts(side_counts: np.ndarray) -> np.ndarray | None:
    """(n,) int: the spoke counts s with side k = s_{k-1} + s_{k+1}, or None when they are not positive integers.

    For n = 3, 5 and 6 this system has one solution (for n = 6, one per
    three alternate spokes).
    """
    n = len(side_counts)
    A = np.zeros((n, n))
    for k in range(n):
        A[k, (k - 1) % n] += 1.0
        A[k, (k + 1) % n] += 1.0
    s = np.linalg.solve(A, np.asarray(side_counts, float))
    r = np.round(s)
    if np.abs(s - r).max() > 1e-6 or (r < 1).any():
        return None
    return r.astype(np.int64)


def ngon_partition(
    surface: Surface, face_ids: np.ndarray, nodes: BoundaryNodes, ngon: NgonSides, first_new_node: int, flat: tuple, cell_size: float
) -> Patch | None:
    """Fill one n-sided partition with n structured quads, or None where that would fold or the counts do not split.

    The quads are built in the flattened partition, where the boundary
    nodes lie on its outline; the centre, the spokes and the inner nodes are
    moved to square the quads up (:func:`~cqcell.mesh.optimise.optimise_quads`)
    and mapped back to the surface through the flattened triangle that
    holds them.
    """
    verts, _, _, uv, loops = flat
    ring = np.array(loop_nodes(verts[loops[0]], surface, nodes), dtype=np.int64)
    n = len(ngon.corners)
    at = corner_positions(nodes, ring, ngon.corners)
    # Runs of ring positions: the ring's nodes come first in the fill's numbering, in ring order.
    runs = [ring_run(np.arange(len(ring)), at, k) for k in range(n)]
    s = spoke_counts(np.array([len(r) - 1 for r in runs]))
    if s is None:
        return None
    ring_uv = node_uv(nodes, surface, verts, uv, ring)
    mids = [int(runs[k][s[(k - 1) % n]]) for k in range(n)]
    centre_uv = ring_uv[mids].mean(axis=0)
    # Then the centre, the spokes' inner nodes, and each quad's inner nodes.
    pts = [ring_uv, centre_uv[None, :]]
    centre = len(ring)
    spoke_ids = []  # spoke k from its midpoint to the centre
    nxt = centre + 1
    for k in range(n):
        t = np.linspace(0.0, 1.0, s[k] + 1)[1:-1, None]
        pts.append(ring_uv[mids[k]] + t * (centre_uv - ring_uv[mids[k]]))
        spoke_ids.append(np.r_[mids[k], np.arange(nxt, nxt + s[k] - 1), centre])
        nxt += s[k] - 1
    quads = []
    for k in range(n):
        j = (k - 1) % n
        bottom = runs[k][: s[j] + 1]  # corner k to midpoint k
        left = runs[j][s[(j - 1) % n] :][::-1]  # corner k to midpoint k - 1
        right, top = spoke_ids[k], spoke_ids[j]
        inner, q, nxt = numbered_patch(np.vstack(pts), bottom, right, top, left, nxt)
        pts.append(inner)
        quads.append(q)
    quads = np.vstack(quads)
    all_uv = np.vstack(pts)
    free = np.zeros(len(all_uv), dtype=bool)
    free[centre:] = True
    all_uv = optimise_quads(all_uv, quads, free, cell_size)
    return lift_patch(flat, face_ids, all_uv, quads, centre, ring, first_new_node, loop_area(ring_uv) < 0)
