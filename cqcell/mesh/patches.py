"""Four-sided partitions as structured Coons patches, on one interval assignment for the whole surface.

A partition whose boundary turns by about a right angle at exactly four of
its boundary-line corners, and nowhere else by much, is a patch: its four
sides are runs of boundary lines. A structured grid fills it without a
triangle when opposite sides have as many segments, so the segment count of
every boundary line is chosen once, for all partitions together, by
:func:`~cqcell.mesh.intervals.assign_intervals`. The other partitions keep
the grid mesher and take whatever counts their lines get.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Flattening
from ..surface.topology import Surface
from .boundary import BoundaryNodes, loop_nodes
from .coons import coons_grid, grid_quads
from .grid import Patch, flat_partition, locate
from .intervals import Layout, assign_intervals, quad_constraints
from .optimise import optimise_quads
from .partition import Partitions
from .quality import loop_area, polygon_areas

PATCH_CORNER = np.radians(50.0)
"""A boundary node turning by more than this (in the flattened partition) is a patch corner."""
STRAIGHT = np.radians(30.0)
"""Every other boundary node must turn by less, or the partition is no patch."""
TAPER = 1.3
"""Longest over shortest of two opposite sides: with equal counts, a patch that tapers more stretches its cells."""


@dataclass(frozen=True)
class PatchSides:
    """One four-sided partition.

    Attributes
    ----------
    partition : int
    corners : (4,) int
        Surface vertices at the patch corners, in the partition's winding order.
    chains : list of 4 lists of int
        Boundary lines along each side, from corner k to corner k + 1.
    """

    partition: int
    corners: tuple[int, int, int, int]
    chains: list[list[int]]


def node_uv(nodes: BoundaryNodes, surface: Surface, verts: np.ndarray, uv: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(k, 2) float: flattened position of boundary nodes ``ids`` in one partition."""
    pos = np.full(len(surface.vertices), -1, dtype=np.int64)
    pos[verts] = np.arange(len(verts))
    out = np.empty((len(ids), 2))
    for i, n in enumerate(ids.tolist()):
        if nodes.kind[n] == 0:
            out[i] = uv[pos[nodes.ref[n]]]
        else:
            a, b = surface.edges[nodes.ref[n]]
            t = nodes.t[n]
            out[i] = (1 - t) * uv[pos[a]] + t * uv[pos[b]]
    return out


def ring_run(ring: np.ndarray, at: np.ndarray, k: int) -> np.ndarray:
    """(r,) int: the entries of a closed ring (k,) from position ``at[k]`` to ``at[k + 1]``, both included."""
    a, b = at[k], at[(k + 1) % len(at)]
    return ring[np.arange(a, b + 1)] if b > a else np.r_[ring[a:], ring[: b + 1]]


def corner_positions(nodes: BoundaryNodes, ring: np.ndarray, corners: tuple[int, ...]) -> np.ndarray:
    """(n,) int: where the surface vertices ``corners`` stand in a ring of boundary nodes."""
    return np.array([int(np.flatnonzero((nodes.kind[ring] == 0) & (nodes.ref[ring] == c))[0]) for c in corners])


def loop_rings(surface: Surface, nodes: BoundaryNodes, flat: tuple) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The boundary nodes (k,) int around each loop of a flattened partition ``flat``, and their flattened positions (k, 2)."""
    verts, _, _, uv, loops = flat
    rings = [np.array(loop_nodes(verts[lp], surface, nodes), dtype=np.int64) for lp in loops]
    return rings, [node_uv(nodes, surface, verts, uv, r) for r in rings]


def single_loops(surface: Surface, parts: Partitions, nodes: BoundaryNodes, method: Flattening, flat: dict, skip=()):
    """Yield (partition, ring, its flattened positions) for every partition with one boundary loop of three nodes or more.

    Parameters
    ----------
    flat : dict
        Cache of :func:`~cqcell.mesh.grid.flat_partition` per partition, filled here.
    skip : collection of int
        Partitions left out.
    """
    for p in range(parts.count):
        if p in skip:
            continue
        if p not in flat:
            flat[p] = flat_partition(surface, parts.faces_of(p), method)
        verts, _, _, uv, loops = flat[p]
        if len(loops) != 1:
            continue
        ring = np.array(loop_nodes(verts[loops[0]], surface, nodes), dtype=np.int64)
        if len(ring) >= 3:
            yield p, ring, node_uv(nodes, surface, verts, uv, ring)


def lift_patch(
    flat: tuple,
    face_ids: np.ndarray,
    uv_nodes: np.ndarray,
    quads: np.ndarray,
    fixed: int,
    numbers: np.ndarray,
    first_new_node: int,
    mirrored: bool,
) -> Patch | None:
    """A structured fill of a flattened partition mapped back to its surface; None where a quad folds or a node leaves the partition.

    Parameters
    ----------
    flat : tuple
        The flattened partition (:func:`~cqcell.mesh.grid.flat_partition`).
    uv_nodes : (n, 2) float
        Every node of the fill, its ``fixed`` boundary nodes first.
    quads : (q, 4) int
        Into ``uv_nodes``.
    numbers : (fixed,) int
        The boundary nodes' numbers in the surface mesh; the other nodes are numbered from ``first_new_node`` on.
    mirrored : bool
        The flattening mirrors the partition's winding: every quad area changes sign.
    """
    _, faces_l, V, uv, _ = flat
    area = polygon_areas(uv_nodes, quads)
    if ((-area if mirrored else area) <= 0).any():
        return None
    inner = uv_nodes[fixed:]
    tri, bary = locate(inner, uv, faces_l)
    if (tri < 0).any():
        return None
    to_mesh = np.r_[numbers, first_new_node + np.arange(len(inner))]
    return Patch(
        new_points=np.einsum("ij,ijk->ik", bary, V[faces_l[tri]]),
        new_faces=face_ids[tri],
        quads=to_mesh[quads],
        tris=np.zeros((0, 3), dtype=np.int64),
        uv_vertices=uv,
        uv_faces=faces_l,
        grid_uv=inner,
        node_uv=uv_nodes[:fixed],
    )


def turns(p: np.ndarray) -> np.ndarray:
    """(k,) float: signed turn at each vertex of a closed polygon (k, 2), positive to the left."""
    d1 = p - np.roll(p, 1, axis=0)
    d2 = np.roll(p, -1, axis=0) - p
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return np.arctan2(cross, np.einsum("ij,ij->i", d1, d2))


def chain_of_pairs(nodes: BoundaryNodes) -> dict[tuple[int, int], int]:
    """(node, node) -> the boundary line that joins them, for every pair of consecutive nodes on a line."""
    out = {}
    for c, ids in enumerate(nodes.chains):
        for a, b in zip(ids[:-1].tolist(), ids[1:].tolist()):
            out[(min(a, b), max(a, b))] = c
    return out


def ring_chains(ring: np.ndarray, pair_chain: dict) -> list[int | None]:
    """The boundary line of each step of a closed ``ring`` (k,) int of nodes, None where a step is on none."""
    return [pair_chain.get((min(a, b), max(a, b))) for a, b in zip(ring.tolist(), np.roll(ring, -1).tolist())]


def corner_sides(
    ring: np.ndarray, puv: np.ndarray, nodes: BoundaryNodes, pair_chain: dict, orientation: float = 0.0, reflex: bool = False
) -> tuple[np.ndarray, list[list[int]]] | None:
    """The corners of a boundary loop and the boundary lines between them, or None when it has a bend that is no corner.

    Parameters
    ----------
    ring : (k,) int
        Boundary nodes of the loop, in walking order.
    puv : (k, 2) float
        Their flattened positions.
    pair_chain : dict
        (node, node) -> boundary line, from :func:`chain_of_pairs`.
    orientation : float
        Sign of the loop's winding in the flat frame; 0 takes it from the loop's own area.
    reflex : bool
        Boundary-line corners that turn the other way by as much are corners too.

    Returns
    -------
    corners : (n,) int
        Positions in ``ring`` of the boundary-line corners that turn by more than :data:`PATCH_CORNER`.
    sides : list of n lists of int
        Boundary lines from corner k to corner k + 1, each line on one side only.
    """
    if orientation == 0.0:
        orientation = np.sign(loop_area(puv))
    turn = turns(puv) * orientation
    corner = ((np.abs(turn) if reflex else turn) > PATCH_CORNER) & nodes.is_corner[ring]
    bent = (np.abs(turn) > STRAIGHT) & ~corner
    if np.count_nonzero(corner) < 3 or bent.any():
        return None
    at = np.flatnonzero(corner)
    sides = []
    for k in range(len(at)):
        idx = ring_run(np.arange(len(ring)), at, k)
        side: list[int] = []
        for x, y in zip(ring[idx[:-1]].tolist(), ring[idx[1:]].tolist()):
            c = pair_chain.get((min(x, y), max(x, y)))
            if c is None:
                return None
            if not side or side[-1] != c:
                side.append(c)
        sides.append(side)
    if len({c for s in sides for c in s}) != sum(len(s) for s in sides):
        return None  # a line on two sides of one patch (a slit) cannot be structured
    return at, sides


def four_sides(
    ring: np.ndarray, puv: np.ndarray, nodes: BoundaryNodes, pair_chain: dict, orientation: float = 0.0
) -> tuple[np.ndarray, list[list[int]]] | None:
    """The four corners and sides of a boundary loop (:func:`corner_sides`), or None when it is not four-sided or tapers too much."""
    if len(ring) < 4:
        return None
    got = corner_sides(ring, puv, nodes, pair_chain, orientation)
    if got is None or len(got[0]) != 4:
        return None
    at, sides = got
    if max(taper_ratios(nodes, sides)) > TAPER:
        return None
    return at, sides


def taper_ratios(nodes: BoundaryNodes, sides: list[list[int]]) -> tuple[float, float]:
    """Longest over shortest of sides 0 and 2, and of sides 1 and 3, of a four-sided loop whose sides are boundary lines ``sides``."""
    length = [float(nodes.chain_lengths[s].sum()) for s in sides]
    return tuple(max(length[k], length[k + 2]) / max(min(length[k], length[k + 2]), 1e-300) for k in (0, 1))


def find_patches(surface: Surface, parts: Partitions, nodes: BoundaryNodes, method: Flattening, flat: dict) -> list[PatchSides]:
    """The four-sided partitions and the boundary lines along each of their sides (``flat`` as in :func:`single_loops`)."""
    pair_chain = chain_of_pairs(nodes)
    found = []
    for p, ring, puv in single_loops(surface, parts, nodes, method, flat):
        got = four_sides(ring, puv, nodes, pair_chain)
        if got is not None:
            at, sides = got
            found.append(PatchSides(p, tuple(int(nodes.ref[ring[i]]) for i in at), sides))
    return found


def mean_spans(sides: list[float], area: float) -> tuple[float, float]:
    """The mean spans of a four-sided patch across its two pairs of sides (lengths ``sides``, 4, in order).

    Their product is the area and their ratio that of the pairs' mean lengths:
    a doubly curved patch is wider in the middle than along its sides.
    """
    a, b = (sides[0] + sides[2]) / 2, (sides[1] + sides[3]) / 2
    r = a / b if b > 0 else 1.0
    return float(np.sqrt(area * r)), float(np.sqrt(area / r))


def interval_counts(
    nodes: BoundaryNodes,
    patches: list[PatchSides],
    cell_size: float,
    fixed: list[tuple[list[int], int]] = (),
    areas: dict[int, float] | None = None,
    extra: tuple[list, np.ndarray] = ((), np.zeros(0)),
    even: list[list[int]] = (),
) -> np.ndarray:
    """(c,) int: segments per boundary line that make every patch's opposite sides agree.

    Parameters
    ----------
    patches : list of PatchSides
        Four-sided partitions and the outlines of plates with holes.
    fixed : list of (list of int, int)
        Boundary lines and the count their sum must have.
    areas : dict or None
        Area of each plain patch's partition: its counts then follow its
        mean spans (:func:`mean_spans`) where the sides leave a choice.
    extra : (list of (list of int, list of int), (s,) float)
        Equalities over the boundary lines and ``s`` further curves numbered
        after them, and those curves' lengths: the spokes of the n-gons
        (:func:`~cqcell.mesh.ngon_patches.ngon_constraints`). They are
        counted too; only the lines' counts are returned.
    even : list of list of int
        Boundary lines whose counts must sum to an even number: the
        tapering patches' two tapering sides
        (:func:`~cqcell.mesh.taper_patches.taper_constraints`).
    """
    equal, spans = [], []
    for ps in patches:
        equal.extend(quad_constraints(ps.chains))
        if areas is not None and ps.partition in areas:
            m = mean_spans([float(nodes.chain_lengths[c].sum()) for c in ps.chains], areas[ps.partition])
            spans.extend([2 * m[0], 2 * m[1]])
        else:
            spans.extend([None, None])
    more, lengths = extra
    equal.extend(more)
    spans.extend([None] * len(more))
    layout = Layout(np.r_[nodes.chain_lengths, lengths], equal, even=[list(e) for e in even], fixed=list(fixed), spans=spans)
    counts = assign_intervals(layout, cell_size, np.r_[nodes.fewest_pieces, np.ones(len(lengths), np.int64)])
    return counts[: len(nodes.chain_lengths)]


@dataclass(frozen=True)
class OutlineGrid:
    """The Coons grid of a four-sided outline, in the flattened partition.

    Attributes
    ----------
    grid : (n + 1, m + 1, 2) float
        Node (i, j) is i steps along side 0 and j along side 3 from corner 0.
    number : (n + 1, m + 1) int
        Boundary node of each outline position; -1 inside.
    side_uv : list of 4 (k, 2) float
        The sides as bottom, right, top and left.
    mirrored : bool
        The flattening mirrors the partition's winding: every quad area changes sign.
    """

    grid: np.ndarray
    number: np.ndarray
    side_uv: list
    mirrored: bool


def outline_grid(
    surface: Surface, nodes: BoundaryNodes, verts: np.ndarray, uv: np.ndarray, ring: np.ndarray, corners: tuple[int, ...]
) -> OutlineGrid | None:
    """The structured grid of a four-sided outline ``ring`` (k,) of boundary nodes; None when opposite sides differ.

    Parameters
    ----------
    verts, uv : arrays
        The flattened partition (:func:`~cqcell.mesh.grid.flat_partition`).
    corners : (4,) int
        Surface vertices at the corners, in the ring's order.
    """
    at = corner_positions(nodes, ring, corners)
    runs = [ring_run(ring, at, k) for k in range(4)]
    if len(runs[0]) != len(runs[2]) or len(runs[1]) != len(runs[3]):
        return None
    # Corner 0 at (0, 0): side 0 is the bottom, side 1 the right, sides 2 and 3 run backwards as top and left.
    ids = [runs[0], runs[1], runs[2][::-1], runs[3][::-1]]
    side_uv = [node_uv(nodes, surface, verts, uv, r) for r in ids]
    grid = coons_grid(*side_uv)
    number = np.full(grid.shape[:2], -1, dtype=np.int64)
    number[:, 0], number[-1, :], number[:, -1], number[0, :] = ids
    return OutlineGrid(grid, number, side_uv, loop_area(node_uv(nodes, surface, verts, uv, ring)) < 0)


def coons_partition(
    surface: Surface, face_ids: np.ndarray, nodes: BoundaryNodes, sides: PatchSides, first_new_node: int, flat: tuple, cell_size: float
) -> Patch | None:
    """Fill one four-sided partition with a structured grid, or None where the grid would fold.

    The grid is built in the flattened partition, where the boundary nodes
    lie on its outline; its inner nodes are moved to square the quads up
    (:func:`~cqcell.mesh.optimise.optimise_quads`) and mapped back to the
    surface through the flattened triangle that holds them.
    """
    verts, _, _, uv, loops = flat
    ring = np.array(loop_nodes(verts[loops[0]], surface, nodes), dtype=np.int64)
    outline = outline_grid(surface, nodes, verts, uv, ring, sides.corners)
    if outline is None:
        return None
    n, m = outline.grid.shape[0] - 1, outline.grid.shape[1] - 1
    local = grid_quads(n, m)
    free = np.zeros((n + 1, m + 1), dtype=bool)
    free[1:-1, 1:-1] = True
    grid = optimise_quads(outline.grid.reshape(-1, 2), local, free.ravel(), cell_size)
    # The boundary nodes first, then the inner ones in grid order, for lift_patch.
    order = np.r_[np.flatnonzero(~free.ravel()), np.flatnonzero(free.ravel())]
    where = np.empty_like(order)
    where[order] = np.arange(len(order))
    fixed = int(np.count_nonzero(~free))
    return lift_patch(
        flat, face_ids, grid[order], where[local], fixed, outline.number.ravel()[order[:fixed]], first_new_node, outline.mirrored
    )
