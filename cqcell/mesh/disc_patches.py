"""Round partitions with no corners (the tops of bosses, studs and rods) as an O-grid of five structured quads.

A disc's boundary is cut into four arcs of q segments each; a square of
side q sits inside it, its corners on the lines from the centre to the
arcs' ends, and four ring patches of q x m quads join each arc to the
square's side facing it. The whole outline then needs 4 q segments: q joins
the interval assignment (:func:`~cqcell.mesh.patches.interval_counts`) as
an unknown, once per disc. The ring's depth m touches no other partition
and is chosen here, from the cell size.

The grid mesher leaves such faces to triangles (11 of them on each stud top
of the corpus brick at its default cell).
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
from .patches import PATCH_CORNER, STRAIGHT, chain_of_pairs, lift_patch, node_uv, ring_chains, single_loops, turns
from .quality import loop_area

INNER = 0.6
"""Where the inner square's corners sit, as a share of the way from the centre to the boundary."""
ROUND = 1.6
"""Farthest over nearest boundary node from the centre, at most: rounder than this is a disc."""


@dataclass(frozen=True)
class DiscSides:
    """One round partition.

    Attributes
    ----------
    partition : int
    chains : list of int
        The boundary lines around it.
    perimeter : float
    """

    partition: int
    chains: list[int]
    perimeter: float


def find_discs(
    surface: Surface, parts: Partitions, nodes: BoundaryNodes, method: Flattening, flat: dict, skip: set[int]
) -> list[DiscSides]:
    """The partitions with one convex, round boundary loop that turns nowhere by a corner (none in ``skip``; ``flat`` as in :func:`~cqcell.mesh.patches.single_loops`)."""
    pair_chain = chain_of_pairs(nodes)
    found = []
    for p, ring, puv in single_loops(surface, parts, nodes, method, flat, skip):
        turn = turns(puv) * np.sign(loop_area(puv))
        if len(ring) < 8 or turn.min() < -STRAIGHT or (turn[nodes.is_corner[ring]] > PATCH_CORNER).any():
            continue
        r = np.linalg.norm(puv - puv.mean(axis=0), axis=1)
        if r.max() > ROUND * r.min():
            continue
        chains = ring_chains(ring, pair_chain)
        if None in chains:
            continue
        found.append(DiscSides(p, sorted(set(chains)), float(nodes.chain_lengths[sorted(set(chains))].sum())))
    return found


def disc_constraints(discs: list[DiscSides], first_curve: int) -> tuple[list[tuple[list[int], list[int]]], np.ndarray]:
    """The interval equalities of ``discs`` (outline = 4 q), their q numbered from ``first_curve`` on, and the quarter perimeters as q's lengths."""
    equal = [(list(d.chains), [first_curve + k] * 4) for k, d in enumerate(discs)]
    return equal, np.array([d.perimeter / 4 for d in discs])


def disc_partition(
    surface: Surface, face_ids: np.ndarray, nodes: BoundaryNodes, disc: DiscSides, first_new_node: int, flat: tuple, cell_size: float
) -> Patch | None:
    """Fill one round partition with an O-grid, or None where its outline's count is no multiple of 4 or a quad folds.

    Built in the flattened partition, like :func:`~cqcell.mesh.ngon_patches.ngon_partition`: the square,
    the spokes to it and the inner nodes are squared up together and mapped back to the surface.
    """
    verts, _, _, uv, loops = flat
    ring = np.array(loop_nodes(verts[loops[0]], surface, nodes), dtype=np.int64)
    if len(ring) % 4:
        return None
    q = len(ring) // 4
    ring_uv = node_uv(nodes, surface, verts, uv, ring)
    centre = ring_uv.mean(axis=0)
    ends = np.arange(4) * q  # ring positions of the arcs' ends
    # The ring's depth from the cell budget: q^2 + 4 q m cells of about L^2 in the disc's area (a deeper ring crowds them).
    m = max(1, int(round((abs(loop_area(ring_uv)) / cell_size**2 - q * q) / (4 * q))))
    # The square's corners, then each spoke's inner nodes (arc end -> square corner), then the square's sides' inner nodes.
    corners = centre + INNER * (ring_uv[ends] - centre)
    pts = [ring_uv, corners]
    nxt = len(ring) + 4
    spokes = []
    t = np.linspace(0.0, 1.0, m + 1)[1:-1, None]
    for k in range(4):
        pts.append(ring_uv[ends[k]] + t * (corners[k] - ring_uv[ends[k]]))
        spokes.append(np.r_[ends[k], np.arange(nxt, nxt + m - 1), len(ring) + k])
        nxt += m - 1
    sides = []  # square side k from corner k to corner k + 1
    t = np.linspace(0.0, 1.0, q + 1)[1:-1, None]
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        pts.append(a + t * (b - a))
        sides.append(np.r_[len(ring) + k, np.arange(nxt, nxt + q - 1), len(ring) + (k + 1) % 4])
        nxt += q - 1
    placed = np.vstack(pts)
    blocks, quads = [placed], []
    for k in range(4):
        arc = np.r_[np.arange(ends[k], ends[k] + q), (ends[k] + q) % len(ring)]
        inner, qs, nxt = numbered_patch(placed, arc, spokes[(k + 1) % 4], sides[k], spokes[k], nxt)
        blocks.append(inner)
        quads.append(qs)
    inner, qs, nxt = numbered_patch(placed, sides[0], sides[1], sides[2][::-1], sides[3][::-1], nxt)
    blocks.append(inner)
    quads.append(qs)
    all_uv = np.vstack(blocks)
    quads = np.vstack(quads)
    free = np.zeros(len(all_uv), dtype=bool)
    free[len(ring) :] = True
    all_uv = optimise_quads(all_uv, quads, free, cell_size)
    return lift_patch(flat, face_ids, all_uv, quads, len(ring), ring, first_new_node, loop_area(ring_uv) < 0)
