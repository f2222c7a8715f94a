"""L-shaped partitions (five convex corners and one reflex) as two structured quads, on the surface's one interval assignment.

Number the corners from the reflex one, R = c0, and side k from corner k to
corner k + 1. A structured grid fills the L when the two long sides equal
the short ones they face:

    n2 = n0 + n4,    n3 = n1 + n5.

It is cut along the grid line that continues side 5 past R: that line
meets side 2 at its n0-th node X, and takes n1 segments. The quad R, c1,
c2, X and the quad X, c3, c4, c5 (whose fourth side runs c5 -> R -> X) are
Coons patches. The two equalities join the interval assignment
(:func:`~cqcell.mesh.patches.interval_counts`) with no new curves. CAD faces
of brackets and flanges (a leg and its web, a face around a notch) are
often L-shaped, and the plain patches leave them to the grid mesher.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Flattening
from ..surface.topology import Surface
from .boundary import BoundaryNodes, loop_nodes
from .coons import numbered_patch
from .grid import Patch
from .optimise import optimise_quads
from .partition import Partitions
from .patches import chain_of_pairs, corner_positions, corner_sides, lift_patch, node_uv, ring_run, single_loops, turns
from .quality import loop_area


@dataclass(frozen=True)
class EllSides:
    """One L-shaped partition.

    Attributes
    ----------
    partition : int
    corners : (6,) int
        Surface vertices at the corners in the partition's winding order, the reflex one first.
    chains : list of 6 lists of int
        Boundary lines along each side, from corner k to corner k + 1.
    """

    partition: int
    corners: tuple[int, ...]
    chains: list[list[int]]


def find_ells(surface: Surface, parts: Partitions, nodes: BoundaryNodes, method: Flattening, flat: dict, skip: set[int]) -> list[EllSides]:
    """The partitions with one boundary loop, five convex corners and one reflex corner (none in ``skip``; ``flat`` as in :func:`~cqcell.mesh.patches.single_loops`)."""
    pair_chain = chain_of_pairs(nodes)
    found = []
    for p, ring, puv in single_loops(surface, parts, nodes, method, flat, skip):
        got = corner_sides(ring, puv, nodes, pair_chain, reflex=True)
        if got is None or len(got[0]) != 6:
            continue
        at, sides = got
        turn = turns(puv)[at] * np.sign(loop_area(puv))
        if np.count_nonzero(turn < 0) != 1:
            continue
        r = int(np.argmin(turn))
        order = [(r + k) % 6 for k in range(6)]
        found.append(EllSides(p, tuple(int(nodes.ref[ring[at[i]]]) for i in order), [sides[i] for i in order]))
    return found


def ell_constraints(ells: list[EllSides]) -> list[tuple[list[int], list[int]]]:
    """The interval equalities of ``ells``: side 2 against sides 0 and 4, side 3 against sides 1 and 5."""
    equal = []
    for ell in ells:
        c = ell.chains
        equal.append((list(c[2]), list(c[0]) + list(c[4])))
        equal.append((list(c[3]), list(c[1]) + list(c[5])))
    return equal


def ell_partition(
    surface: Surface, face_ids: np.ndarray, nodes: BoundaryNodes, ell: EllSides, first_new_node: int, flat: tuple, cell_size: float
) -> Patch | None:
    """Fill one L-shaped partition with two structured quads, or None where the counts do not fit or a quad folds.

    Built in the flattened partition, like :func:`~cqcell.mesh.ngon_patches.ngon_partition`: the cut's
    inner nodes and the patches' inner nodes are squared up together and mapped back to the surface.
    """
    verts, _, _, uv, loops = flat
    ring = np.array(loop_nodes(verts[loops[0]], surface, nodes), dtype=np.int64)
    at = corner_positions(nodes, ring, ell.corners)
    runs = [ring_run(np.arange(len(ring)), at, k) for k in range(6)]
    n = [len(r) - 1 for r in runs]
    if n[2] != n[0] + n[4] or n[3] != n[1] + n[5]:
        return None
    ring_uv = node_uv(nodes, surface, verts, uv, ring)
    x = int(runs[2][n[0]])
    r = int(runs[0][0])
    t = np.linspace(0.0, 1.0, n[1] + 1)[1:-1, None]
    pts = [ring_uv, ring_uv[r] + t * (ring_uv[x] - ring_uv[r])]
    cut = np.r_[r, len(ring) + np.arange(n[1] - 1), x]  # R -> X
    nxt = len(ring) + n[1] - 1
    placed = np.vstack(pts)
    # Quad R, c1, c2, X: bottom R -> c1, right c1 -> c2, top X -> c2, left R -> X.
    in1, q1, nxt = numbered_patch(placed, runs[0], runs[1], runs[2][: n[0] + 1][::-1], cut, nxt)
    # Quad X, c3, c4, c5: bottom X -> c3, right c3 -> c4, top c5 -> c4, left X -> R -> c5.
    left = np.r_[cut[::-1], runs[5][::-1][1:]]
    in2, q2, nxt = numbered_patch(placed, runs[2][n[0] :], runs[3], runs[4][::-1], left, nxt)
    all_uv = np.vstack([placed, in1, in2])
    quads = np.vstack([q1, q2])
    free = np.zeros(len(all_uv), dtype=bool)
    free[len(ring) :] = True
    all_uv = optimise_quads(all_uv, quads, free, cell_size)
    return lift_patch(flat, face_ids, all_uv, quads, len(ring), ring, first_new_node, loop_area(ring_uv) < 0)
