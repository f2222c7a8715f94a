"""Four-sided partitions that taper, as rows of quads whose count grows in steps of two.

A four-sided partition whose opposite sides differ in length by more than
:data:`~cqcell.mesh.patches.TAPER` stretches its cells when both get the
same count (the conic's strips taper 2.3 to 1). Here the two tapering sides,
bottom (side 0) and top (side 2), keep counts of their own, a and c, and the
two others, right (side 1) and left (side 3), share one count m: the patch
is m rows, and row j has n_j segments, from n_0 = a to n_m = c.

Where a row has two segments more than the one below, the strip between
them holds one wedge: a quad that touches the lower row at one node and
the upper one along two segments. Its lower node has valence five and the
upper middle node valence three, the least irregular way to add columns in
a quad mesh. A row may grow by several wedges. The interval assignment
(:func:`~cqcell.mesh.patches.interval_counts`) asks for m on both sides and
an even a + c; the rows' counts follow the patch's width at each row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Flattening
from ..surface.topology import Surface
from .boundary import BoundaryNodes, loop_nodes
from .coons import arc_parameter
from .grid import Patch, locate
from .optimise import optimise_quads
from .partition import Partitions
from .patches import TAPER, chain_of_pairs, corner_positions, corner_sides, lift_patch, node_uv, ring_run, single_loops, taper_ratios
from .quality import loop_area, polygon_areas


@dataclass(frozen=True)
class TaperSides:
    """One four-sided partition whose sides 0 and 2 taper.

    Attributes
    ----------
    partition : int
    corners : (4,) int
        Surface vertices at the corners, in the partition's winding order, corner 0 starting a tapering side.
    chains : list of 4 lists of int
        Boundary lines along each side, from corner k to corner k + 1.
    """

    partition: int
    corners: tuple[int, int, int, int]
    chains: list[list[int]]


def find_tapers(
    surface: Surface, parts: Partitions, nodes: BoundaryNodes, method: Flattening, flat: dict, skip: set[int]
) -> list[TaperSides]:
    """The four-sided partitions (none in ``skip``) with one pair of opposite sides tapering past ``TAPER`` and the other not.

    ``flat`` is the cache of :func:`~cqcell.mesh.patches.single_loops`.
    """
    pair_chain = chain_of_pairs(nodes)
    found = []
    for p, ring, puv in single_loops(surface, parts, nodes, method, flat, skip):
        got = corner_sides(ring, puv, nodes, pair_chain)
        if got is None or len(got[0]) != 4:
            continue
        at, sides = got
        tapering = [r > TAPER for r in taper_ratios(nodes, sides)]
        if tapering[0] == tapering[1]:
            continue  # a plain patch, or one that tapers both ways
        first = 0 if tapering[0] else 1
        order = [(first + k) % 4 for k in range(4)]
        found.append(TaperSides(p, tuple(int(nodes.ref[ring[at[i]]]) for i in order), [sides[i] for i in order]))
    return found


def taper_constraints(tapers: list[TaperSides]) -> tuple[list[tuple[list[int], list[int]]], list[list[int]]]:
    """The interval equalities (sides 1 and 3 alike) and even sums (sides 0 and 2 together) of ``tapers``."""
    equal = [(list(t.chains[1]), list(t.chains[3])) for t in tapers]
    even = [list(t.chains[0]) + list(t.chains[2]) for t in tapers]
    return equal, even


WEDGE_COST = 1.0
"""Cost of the k-th wedge in one strip, times k - 1, against one segment of a row off its width: wedges spread over the strips."""


def row_counts(widths: np.ndarray, first: int, last: int, cell_size: float) -> np.ndarray:
    """(m + 1,) int: segments per row, from ``first`` to ``last``, each row's near its width ``widths`` (m + 1,) over ``cell_size``.

    Every row keeps the parity of ``first`` (a strip changes by whole
    wedges), so a row may grow and shrink again: the middle of a doubly
    curved patch is wider than its sides (a torus's outer band). The counts
    minimise the rows' distances from their widths plus :data:`WEDGE_COST`
    for each wedge a strip holds beyond its first (a dynamic programme over
    the rows). The first and last strips do not change when there are
    others: a wedge there would put its irregular node on the patch's side,
    where the neighbouring partition cannot relax it.
    """
    x = np.asarray(widths, float) / float(cell_size)
    m = len(x) - 1
    least = 1 if first % 2 else 2
    values = np.arange(least, max(int(np.ceil(x.max())), first, last) + 3, 2)  # every count a row may take
    fixed = {0: first, m: last}
    if m >= 3:
        fixed |= {1: first, m - 1: last}
    dv = np.abs(values[:, None] - values[None, :]) // 2  # wedges in a strip from count u to count v
    step = WEDGE_COST * np.maximum(dv - 1, 0) ** 2
    cost = np.abs(values - x[0]) + np.where(values == first, 0.0, np.inf)
    back = np.zeros((m + 1, len(values)), dtype=np.int64)
    for j in range(1, m + 1):
        total = cost[:, None] + step
        back[j] = np.argmin(total, axis=0)
        cost = total[back[j], np.arange(len(values))] + np.abs(values - x[j])
        if j in fixed:
            cost = np.where(values == fixed[j], cost, np.inf)
    k = int(np.argmin(cost))
    out = np.empty(m + 1, dtype=np.int64)
    for j in range(m, -1, -1):
        out[j] = values[k]
        k = int(back[j, k]) if j else k
    return out


def wedge_places(
    lower: np.ndarray,
    upper: np.ndarray,
    w: int,
    avoid: frozenset = frozenset(),
    narrow: np.ndarray | None = None,
    taken: list | None = None,
) -> list[int]:
    """Where along the narrower row ``lower`` (a + 1,) int the ``w`` wedges of a strip stand, as positions in it.

    Without positions the wedges spread evenly (one in the middle). With the
    row's positions ``narrow`` (a + 1, d) each wedge goes where it lies
    farthest from the wedges placed so far (``taken``, a list of (d,) points,
    extended here) and from the patch's sides, which count twice their
    distance as if mirrored: on a strongly tapering patch wedges in one
    column pile up into a fan of sheared cells, and next to a side they put
    their irregular nodes where the neighbouring partition cannot relax them.
    A wedge never stands on a node of ``avoid`` (the strip before's wedges),
    nor puts its valence-3 node on one: that node would be valence 4 with a
    straight angle in the wedge below it.
    """
    a = len(lower) - 1
    inner = np.arange(1, a) if a > 1 else np.arange(a + 1)
    chosen: list[int] = []
    along = None if narrow is None else np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(narrow, axis=0), axis=1))]
    for q in range(w):
        mid = np.array([int(upper[k + 2 * sum(1 for c in chosen if c < k) + 1]) for k in inner.tolist()])
        banned = np.array([int(lower[k]) in avoid for k in inner.tolist()]) | np.isin(mid, list(avoid))
        if narrow is None:
            score = -np.abs(inner - a * (q + 0.5) / w)
        else:
            score = 2.0 * np.minimum(along[inner], along[-1] - along[inner])
            if taken:
                gap = np.linalg.norm(narrow[inner][:, None, :] - np.array(taken)[None], axis=2).min(axis=1)
                score = np.minimum(score, gap)
            score = score - 1e-9 * np.abs(inner - a / 2)  # ties to the middle
        k = int(inner[np.argmax(np.where(banned, -np.inf, score))]) if not banned.all() else int(inner[len(inner) // 2])
        chosen.append(k)
        if narrow is not None and taken is not None:
            taken.append(narrow[k])
    return chosen


def strip_quads(lower: np.ndarray, upper: np.ndarray, at: list[int]) -> tuple[np.ndarray, set]:
    """Quads between two rows of nodes, the upper with as many segments or an even number more.

    Parameters
    ----------
    lower, upper : (a + 1,), (a + 2 w + 1,) int
        Node numbers along each row, in the same direction.
    at : list of w int
        Positions in ``lower`` of the wedges' lower nodes (:func:`wedge_places`).

    Returns
    -------
    quads : (a + w, 4) int
        Wound counter-clockwise when the rows run left to right and the upper lies above.
    irregular : set of int
        The wedges' lower and upper middle nodes.
    """
    a, c = len(lower) - 1, len(upper) - 1
    if c - a != 2 * len(at):
        raise ValueError(f"{len(at)} wedges cannot join a row of {a} segments to one of {c}")
    wedges = np.bincount(np.asarray(at, dtype=np.int64), minlength=a + 1)
    quads, t, irregular = [], 0, set()
    for i in range(a + 1):
        for _ in range(wedges[i]):
            quads.append((lower[i], upper[t + 2], upper[t + 1], upper[t]))
            irregular |= {int(lower[i]), int(upper[t + 1])}
            t += 2
        if i < a:
            quads.append((lower[i], lower[i + 1], upper[t + 1], upper[t]))
            t += 1
    return np.array(quads, dtype=np.int64).reshape(-1, 4), irregular


def _along(side: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(k, d) float: points at normalised arc lengths ``s`` (k,) along a polyline (r, d)."""
    d = arc_parameter(side)
    return np.stack([np.interp(s, d, side[:, k]) for k in range(side.shape[1])], axis=1)


def row_curve(bottom: np.ndarray, right: np.ndarray, top: np.ndarray, left: np.ndarray, j: int, s: np.ndarray) -> np.ndarray:
    """(k, d) float: the patch's Coons map along row ``j`` at parameters ``s`` (k,) in [0, 1] (sides as in :func:`taper_nodes`).

    The row runs from ``left[j]`` to ``right[j]``; its height parameter blends
    the two sides' own arc lengths, as in :func:`~cqcell.mesh.coons.coons_grid`.
    """
    t = (arc_parameter(left)[j] * (1 - s) + arc_parameter(right)[j] * s)[:, None]
    s2 = s[:, None]
    ruled = (1 - t) * _along(bottom, s) + t * _along(top, s) + (1 - s2) * left[j] + s2 * right[j]
    bilinear = (1 - s2) * (1 - t) * bottom[0] + s2 * (1 - t) * bottom[-1] + (1 - s2) * t * top[0] + s2 * t * top[-1]
    return ruled - bilinear


def taper_nodes(bottom: np.ndarray, right: np.ndarray, top: np.ndarray, left: np.ndarray, counts: np.ndarray) -> list[np.ndarray]:
    """The rows of a tapering patch, their nodes evenly spaced in the patch's Coons map.

    Parameters
    ----------
    bottom : (a + 1, d) float
        From corner 0 to corner 1.
    right : (m + 1, d) float
        From corner 1 to corner 2.
    top : (c + 1, d) float
        From corner 3 to corner 2 (left to right).
    left : (m + 1, d) float
        From corner 0 to corner 3.
    counts : (m + 1,) int
        Segments per row (:func:`row_counts`), ``a`` first and ``c`` last.

    Returns
    -------
    list of m + 1 (n_j + 1, d) float
        Row 0 is ``bottom``, row m is ``top``; the others run from ``left[j]`` to ``right[j]``.
    """
    m = len(left) - 1
    rows = [bottom]
    for j in range(1, m):
        inner = row_curve(bottom, right, top, left, j, np.linspace(0.0, 1.0, counts[j] + 1)[1:-1])
        rows.append(np.vstack([left[j], inner, right[j]]))
    rows.append(top)
    return rows


def taper_quads(numbers: list[np.ndarray], rows: list[np.ndarray] | None = None) -> np.ndarray:
    """(q, 4) int: the quads of a tapering patch whose rows are node numbers ``numbers`` (m + 1 lists), counter-clockwise as in :func:`strip_quads`.

    ``rows`` gives the rows' positions (as from :func:`taper_nodes`), which spread the wedges (:func:`wedge_places`).
    """
    out, irregular, taken = [], frozenset(), []
    for j, (lower, upper) in enumerate(zip(numbers[:-1], numbers[1:])):
        grows = len(upper) >= len(lower)
        # A shrinking strip is a growing one turned half round: the rows swap and run backwards, the winding stays.
        low, up = (lower, upper) if grows else (upper[::-1], lower[::-1])
        narrow = None if rows is None else (rows[j] if grows else rows[j + 1][::-1])
        at = wedge_places(low, up, (len(up) - len(low)) // 2, irregular, narrow, taken)
        q, made = strip_quads(low, up, at)
        out.append(q)
        irregular = frozenset(made)
    return np.vstack(out)


def row_widths(flat: tuple, side_uv: list[np.ndarray], samples: int = 48) -> np.ndarray:
    """(m + 1,) float: the length on the surface of each row of a patch whose sides ``side_uv`` lie in the flattened partition ``flat``.

    Measured in 3-D, as the flattening scales lengths unevenly on a doubly
    curved partition; a row that leaves the flattened partition is measured
    in the plane, scaled by the partition's mean ratio of lengths.
    """
    _, faces_l, V, uv, _ = flat
    s = np.linspace(0.0, 1.0, samples + 1)
    m = len(side_uv[1]) - 1
    curves = np.stack([row_curve(*side_uv, j, s) for j in range(m + 1)])  # (m + 1, samples + 1, 2)
    tri, bary = locate(curves.reshape(-1, 2), uv, faces_l)
    e3 = np.linalg.norm(V[faces_l] - V[np.roll(faces_l, 1, axis=1)], axis=2).sum()
    e2 = np.linalg.norm(uv[faces_l] - uv[np.roll(faces_l, 1, axis=1)], axis=2).sum()
    flat_w = np.linalg.norm(np.diff(curves, axis=1), axis=2).sum(axis=1) * (e3 / e2 if e2 > 0 else 1.0)
    inside = (tri >= 0).reshape(m + 1, samples + 1).all(axis=1)
    p3 = np.einsum("ij,ijk->ik", bary, V[faces_l[np.maximum(tri, 0)]]).reshape(m + 1, samples + 1, 3)
    w3 = np.linalg.norm(np.diff(p3, axis=1), axis=2).sum(axis=1)
    return np.where(inside, w3, flat_w)


def taper_partition(
    surface: Surface, face_ids: np.ndarray, nodes: BoundaryNodes, taper: TaperSides, first_new_node: int, flat: tuple, cell_size: float
) -> Patch | None:
    """Fill one tapering partition with rows of quads, or None where the counts do not fit or a quad folds.

    Built in the flattened partition like the other patches: the inner nodes
    are squared up (:func:`~cqcell.mesh.optimise.optimise_quads`) and mapped
    back to the surface.
    """
    verts, _, _, uv, loops = flat
    ring = np.array(loop_nodes(verts[loops[0]], surface, nodes), dtype=np.int64)
    at = corner_positions(nodes, ring, taper.corners)
    runs = [ring_run(np.arange(len(ring)), at, k) for k in range(4)]
    n = [len(r) - 1 for r in runs]
    if n[1] != n[3] or (n[0] + n[2]) % 2 or n[1] < 1:
        return None
    ring_uv = node_uv(nodes, surface, verts, uv, ring)
    sides = [runs[0], runs[1], runs[2][::-1], runs[3][::-1]]  # bottom, right, top and left, as in the Coons fill
    side_uv = [ring_uv[s] for s in sides]
    counts = row_counts(row_widths(flat, side_uv), n[0], n[2], cell_size)
    rows = taper_nodes(*side_uv, counts)
    numbers, placed, nxt = [sides[0]], [ring_uv], len(ring)
    for j in range(1, len(rows) - 1):
        inner = rows[j][1:-1]
        numbers.append(np.r_[sides[3][j], nxt + np.arange(len(inner)), sides[1][j]])
        placed.append(inner)
        nxt += len(inner)
    numbers.append(sides[2])
    all_uv = np.vstack(placed)
    quads = taper_quads(numbers, rows)
    orientation = np.sign(loop_area(ring_uv))
    if np.sign(polygon_areas(all_uv, quads).sum()) != orientation:
        quads = quads[:, ::-1]
    free = np.zeros(len(all_uv), dtype=bool)
    free[len(ring) :] = True
    all_uv = optimise_quads(all_uv, quads, free, cell_size)
    return lift_patch(flat, face_ids, all_uv, quads, len(ring), ring, first_new_node, orientation < 0)
