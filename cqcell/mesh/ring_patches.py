"""Annular partitions (a counterbore's floor, a washer face, a plate's top round one hole) as rows of quads.

A partition with two round boundary loops and no corners, one inside the
other, is cut open along a line from its inner loop to its outer one and
filled like a tapering patch (:mod:`cqcell.mesh.taper_patches`): rows from
the inner loop out to the outer, each with the count nearest its length
over L, joined by wedges, with the rows' two ends the same node on the cut.
Each wedge adds two segments, so the two loops' counts need an even sum,
which joins the interval assignment
(:func:`~cqcell.mesh.patches.interval_counts`); the number of rows touches
no other partition and comes from the cell size. Where the loops' lengths
differ by :data:`EQUAL_TAPER` or less, both get one count instead and the
rows need no wedge. One count for loops further apart stretches the cells
of every partition that shares them: on a CadQuery washer (radii 6 and 10,
L = 1) its candidate mesh had 228 triangles where the even sum gave none. The grid mesher
triangulates such faces: 27-30 % of the elements of flat annuli of radii
1 : 1.5 to 1 : 1.8 at L from a tenth to a fifth of the outer radius.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.path import Path as MplPath

from ..config import Flattening
from ..surface.topology import Surface
from .boundary import BoundaryNodes
from .grid import Patch, flat_partition
from .optimise import optimise_quads
from .partition import Partitions
from .patches import PATCH_CORNER, STRAIGHT, TAPER, chain_of_pairs, lift_patch, loop_rings, ring_chains, turns
from .quality import loop_area, polygon_areas
from .taper_patches import row_counts, row_widths, taper_nodes, taper_quads

EQUAL_TAPER = TAPER
"""Longest over shortest loop of a ring whose loops share one count, as for the sides of a four-sided patch."""
EVEN_TURN = 1.6
"""Largest turn at a node of a round loop of k nodes, in shares of 2 pi / k."""


@dataclass(frozen=True)
class LoopPair:
    """A partition with two boundary loops, one inside the other.

    Attributes
    ----------
    partition : int
    outer, inner : tuple of int
        The boundary lines along each loop.
    equal : bool
        Both loops take one count (no wedges); else their counts sum to an even number.
    """

    partition: int
    outer: tuple[int, ...]
    inner: tuple[int, ...]
    equal: bool


@dataclass(frozen=True)
class RingSides(LoopPair):
    """An annular partition: both loops round (:func:`find_rings`)."""


def _round(puv: np.ndarray, ring: np.ndarray) -> bool:
    """True when a loop (k, 2) turns one way everywhere and by no corner, like a circle or a rounded outline.

    A small circle of k nodes turns by 2 pi / k at each (51 degrees on a 6.6 mm hole at L = 3), more than a
    corner of a patch: a corner is a turn well above that share of the whole turn.
    """
    turn = turns(puv) * np.sign(loop_area(puv))
    return len(ring) >= 6 and turn.min() > -STRAIGHT and turn.max() <= max(PATCH_CORNER, EVEN_TURN * 2 * np.pi / len(ring))


def _outer_inner(surface: Surface, nodes: BoundaryNodes, flat: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The outer loop's nodes and flattened positions, then the inner loop's, of a two-loop partition ``flat``."""
    rings, puvs = loop_rings(surface, nodes, flat)
    o = 0 if abs(loop_area(puvs[0])) >= abs(loop_area(puvs[1])) else 1
    return rings[o], puvs[o], rings[1 - o], puvs[1 - o]


def clockwise_loops(surface: Surface, nodes: BoundaryNodes, flat: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """:func:`_outer_inner`, both loops turned clockwise in the flattened plane, and the outer loop's own winding (sign).

    Clockwise, outwards is to the left along a row, as in a tapering patch; the winding gives the fill's quads theirs.
    """
    outer, outer_uv, inner, inner_uv = _outer_inner(surface, nodes, flat)
    orientation = float(np.sign(loop_area(outer_uv)))
    if orientation > 0:
        outer, outer_uv = outer[::-1], outer_uv[::-1]
    if loop_area(inner_uv) > 0:
        inner, inner_uv = inner[::-1], inner_uv[::-1]
    return outer, outer_uv, inner, inner_uv, orientation


def loop_pairs(
    surface: Surface, parts: Partitions, nodes: BoundaryNodes, method: Flattening, flat: dict, skip: set[int], shaped, kind: type
) -> list:
    """The partitions (none in ``skip``) with two boundary loops on boundary lines, the inner inside the outer, as ``kind`` (a :class:`LoopPair`).

    ``shaped(outer_uv, outer, inner_uv, inner)`` says whether the flattened loops have the shape ``kind`` fills;
    ``flat`` is the cache of :func:`~cqcell.mesh.patches.single_loops`.
    """
    pair_chain = chain_of_pairs(nodes)
    found = []
    for p in range(parts.count):
        if p in skip:
            continue
        if p not in flat:
            flat[p] = flat_partition(surface, parts.faces_of(p), method)
        if len(flat[p][4]) != 2:
            continue
        outer, outer_uv, inner, inner_uv = _outer_inner(surface, nodes, flat[p])
        if not shaped(outer_uv, outer, inner_uv, inner) or not MplPath(outer_uv).contains_points(inner_uv).all():
            continue
        chains = [ring_chains(outer, pair_chain), ring_chains(inner, pair_chain)]
        if any(None in c for c in chains):
            continue
        lines = [tuple(sorted(set(c))) for c in chains]
        lengths = [float(nodes.chain_lengths[list(ln)].sum()) for ln in lines]
        found.append(kind(p, lines[0], lines[1], lengths[0] <= EQUAL_TAPER * lengths[1]))
    return found


def find_rings(
    surface: Surface, parts: Partitions, nodes: BoundaryNodes, method: Flattening, flat: dict, skip: set[int]
) -> list[RingSides]:
    """The partitions with two round boundary loops, the inner one inside the outer (as :func:`loop_pairs`)."""
    return loop_pairs(surface, parts, nodes, method, flat, skip, lambda ouv, o, iuv, i: _round(ouv, o) and _round(iuv, i), RingSides)


def ring_constraints(rings: list[LoopPair]) -> tuple[list[tuple[list[int], list[int]]], list[list[int]]]:
    """The interval equalities (outer loop against inner) of the rings (or frames) with one count, and the even sums of the others' two loops."""
    equal = [(list(r.outer), list(r.inner)) for r in rings if r.equal]
    even = [list(r.outer) + list(r.inner) for r in rings if not r.equal]
    return equal, even


def ring_partition(
    surface: Surface, face_ids: np.ndarray, nodes: BoundaryNodes, ring: RingSides, first_new_node: int, flat: tuple, cell_size: float
) -> Patch | None:
    """Fill one annular partition with rows of quads, or None where its loops' counts do not fit (:attr:`RingSides.equal`) or a quad folds."""
    outer, outer_uv, inner, inner_uv, orientation = clockwise_loops(surface, nodes, flat)
    if (len(outer) != len(inner)) if ring.equal else (len(outer) + len(inner)) % 2:
        return None
    # The cut runs from inner node 0 to the outer node nearest the same direction from the inner loop's middle.
    centre = inner_uv.mean(axis=0)
    toward = (inner_uv[0] - centre) / np.linalg.norm(inner_uv[0] - centre)
    start = int(np.argmax((outer_uv - centre) @ toward - 0.5 * np.linalg.norm(outer_uv - inner_uv[0], axis=1)))
    outer, outer_uv = np.roll(outer, -start), np.roll(outer_uv, -start, axis=0)
    gap = float(np.linalg.norm(outer_uv[0] - inner_uv[0]))
    m = max(1, int(round(gap / cell_size)))
    cut = inner_uv[0] + np.linspace(0.0, 1.0, m + 1)[:, None] * (outer_uv[0] - inner_uv[0])
    bottom, top = np.vstack([inner_uv, inner_uv[:1]]), np.vstack([outer_uv, outer_uv[:1]])
    side_uv = [bottom, cut, top, cut]
    if ring.equal:
        counts = np.full(m + 1, len(outer))
    else:
        counts = row_counts(row_widths(flat, side_uv), len(inner), len(outer), cell_size)
    rows = taper_nodes(*side_uv, counts)
    # Rows close on themselves: a row's last node is its first, on the cut.
    numbers, placed, nxt = [np.r_[np.arange(len(inner)), 0] + len(outer)], [outer_uv, inner_uv], len(outer) + len(inner)
    for j in range(1, len(rows) - 1):
        own = rows[j][:-1]
        numbers.append(np.r_[nxt + np.arange(len(own)), nxt])
        placed.append(own)
        nxt += len(own)
    numbers.append(np.r_[np.arange(len(outer)), 0])
    all_uv = np.vstack(placed)
    quads = taper_quads(numbers, rows)
    if np.sign(polygon_areas(all_uv, quads).sum()) != orientation:
        quads = quads[:, ::-1]
    free = np.zeros(len(all_uv), dtype=bool)
    free[len(outer) + len(inner) :] = True
    all_uv = optimise_quads(all_uv, quads, free, cell_size)
    return lift_patch(flat, face_ids, all_uv, quads, len(outer) + len(inner), np.r_[outer, inner], first_new_node, orientation < 0)
