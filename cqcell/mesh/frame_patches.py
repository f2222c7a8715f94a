"""Frames (a pocket's rim, a window in a plate, a bezel) as four tapering patches round the hole.

A partition with two boundary loops, one inside the other, each turning one
way and with four sides (its edge directions fall into four quarters, one
after the other), is cut along four lines, each from a corner of the inner
loop to the matching corner of the outer one. Each of the four pieces is
filled like a tapering patch (:mod:`cqcell.mesh.taper_patches`): rows from
the hole's side out to the outline's, joined by wedges where the outline's
side is longer. The corners sit where a loop's direction passes from one
quarter to the next: at a sharp corner itself, at the middle of a rounded
one. As for an annulus (:mod:`cqcell.mesh.ring_patches`), the two loops'
counts sum to an even number, or are equal where their lengths are within
:data:`~cqcell.mesh.ring_patches.EQUAL_TAPER`, and the corners are moved
by a node where a piece needs it. The grid mesher triangulates such
frames: a flat 60 x 40 mm plate with R8 corners round a 34 x 22 mm R2
window had 75 % triangles at L = 6 and 46 % at L = 4; a plate with holes
(:mod:`cqcell.mesh.holes`) needs a box of whole cells round each hole,
which a window this wide leaves no room for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Flattening
from ..surface.topology import Surface
from .boundary import BoundaryNodes
from .grid import Patch
from .optimise import optimise_quads
from .partition import Partitions
from .patches import STRAIGHT, lift_patch, turns
from .quality import loop_area, polygon_areas
from .ring_patches import LoopPair, clockwise_loops, loop_pairs
from .taper_patches import row_counts, row_widths, strip_quads, taper_nodes

CORNER_SLACK = 2
"""Nodes a corner may move from where its loop turns to the next quarter, so that the pieces' counts fit."""


@dataclass(frozen=True)
class FrameSides(LoopPair):
    """A frame: both loops turn one way and are four-sided (:func:`find_frames`)."""


def frame_axes(loops: list[np.ndarray]) -> np.ndarray:
    """(2, 2) float: the two directions that the closed loops' (k, 2) edges follow best, by length-weighted four-fold mean.

    A rectangle's sides give its own axes; a square's too, where principal axes are not defined.
    """
    d = np.vstack([np.roll(p, -1, axis=0) - p for p in loops])
    w = np.linalg.norm(d, axis=1)
    phi = np.angle(np.sum(w * np.exp(4j * np.arctan2(d[:, 1], d[:, 0])))) / 4.0
    return np.array([[np.cos(phi), np.sin(phi)], [-np.sin(phi), np.cos(phi)]])


def quarter_corners(puv: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Where a closed loop (k, 2) passes from one quarter of edge directions to the next; None unless four times.

    Returns
    -------
    at : (4,) int
        Positions of the corner nodes in the loop, ascending.
    quarter : (4,) int
        The quarter (0 to 3, about ``axes``) of the edge leaving each corner.
    """
    d = np.roll(puv, -1, axis=0) - puv
    ang = np.arctan2(d @ axes[1], d @ axes[0])
    q = np.floor((ang + np.pi / 4) / (np.pi / 2)).astype(np.int64) % 4
    at = np.flatnonzero(q != np.roll(q, 1))
    if len(at) != 4 or len(set(q[at].tolist())) != 4:
        return None
    return at, q[at]


def _four_sided(outer_uv: np.ndarray, outer: np.ndarray, inner_uv: np.ndarray, inner: np.ndarray) -> bool:
    """Both loops of four nodes or more, turning one way, with four quarters of edge directions each."""
    if min(len(outer), len(inner)) < 4:
        return False
    if any((turns(x) * np.sign(loop_area(x))).min() <= -STRAIGHT for x in (outer_uv, inner_uv)):
        return False  # a loop that turns back (an L-shaped hole) has more than four sides
    axes = frame_axes([outer_uv, inner_uv])
    return quarter_corners(outer_uv, axes) is not None and quarter_corners(inner_uv, axes) is not None


def find_frames(
    surface: Surface, parts: Partitions, nodes: BoundaryNodes, method: Flattening, flat: dict, skip: set[int]
) -> list[FrameSides]:
    """The partitions round one hole whose two loops both turn one way and have four sides (as :func:`~cqcell.mesh.ring_patches.loop_pairs`)."""
    return loop_pairs(surface, parts, nodes, method, flat, skip, _four_sided, FrameSides)


def _inner_corners(outer_at: np.ndarray, inner_at: np.ndarray, n_outer: int, n_inner: int, equal: bool) -> np.ndarray | None:
    """(4,) int: the inner loop's corner positions, moved by up to :data:`CORNER_SLACK` nodes so that every piece can be filled.

    With ``equal`` each piece's inner side gets as many segments as its
    outer side; otherwise the two sides' counts sum to an even number (the
    piece's rows grow by whole wedges). None where no such corners lie near
    the loop's own.
    """
    sides_o = np.diff(np.r_[outer_at, outer_at[0] + n_outer])
    if equal:
        best = None
        for shift in range(-CORNER_SLACK, CORNER_SLACK + 1):
            at = inner_at[0] + shift + np.r_[0, np.cumsum(sides_o[:3])]
            off = np.abs(((at - inner_at) + n_inner // 2) % n_inner - n_inner // 2)
            if off.max() <= CORNER_SLACK and (best is None or off.sum() < best[0]):
                best = (off.sum(), at)
        return None if best is None else best[1] % n_inner
    if (n_outer + n_inner) % 2:
        return None
    at = inner_at.copy()
    for k in range(3):
        side_i = (at[k + 1] - at[k]) % n_inner
        if (sides_o[k] + side_i) % 2:
            at[k + 1] += 1  # one node on: this piece's parity flips, and the next piece's with it
    sides_i = np.diff(np.r_[at, at[0] + n_inner])
    if (sides_i < 1).any() or ((sides_o + sides_i) % 2).any():
        return None
    return at % n_inner


def piece_quads(numbers: list[np.ndarray]) -> np.ndarray:
    """(q, 4) int: the quads of one piece of a frame, rows ``numbers`` (m + 1 lists of node numbers) from the hole out.

    A strip's wedges stand at its ends, by the cuts, taking turns: that is
    where the outline's side outgrows the hole's, round a corner. At a hole's
    corner the frame turns by three right angles, and a wedge there gives
    the corner node the three quads it wants. (Inside a tapering patch the
    wedges keep away from its sides, where the neighbours cannot relax them.)
    """
    out, placed = [], 0
    for lower, upper in zip(numbers[:-1], numbers[1:]):
        # A shrinking strip is a growing one turned half round: the rows swap and run backwards, the winding stays.
        low, up = (lower, upper) if len(upper) >= len(lower) else (upper[::-1], lower[::-1])
        a, at, ends = len(low) - 1, [], [0, 0]
        for _ in range((len(up) - len(low)) // 2):
            side = placed % 2
            at.append(ends[0] if side == 0 else a - ends[1])
            ends[side] += 1
            placed += 1
        out.append(strip_quads(low, up, at)[0])
    return np.vstack(out)


def _unwrapped(at: np.ndarray, n: int) -> np.ndarray:
    """Positions (4,) round a loop of ``n`` nodes, made ascending by adding ``n`` after the loop's start is passed."""
    return at + n * np.r_[0, np.cumsum(np.diff(at) < 0)]


def _run(loop_uv: np.ndarray, a: int, b: int) -> np.ndarray:
    """(r, 2) float: a closed loop's positions from node ``a`` to node ``b`` going forward, both included."""
    n = len(loop_uv)
    return loop_uv[np.arange(a, a + (b - a) % n + 1) % n]


def _run_ids(n: int, a: int, b: int) -> np.ndarray:
    return np.arange(a, a + (b - a) % n + 1) % n


def frame_partition(
    surface: Surface, face_ids: np.ndarray, nodes: BoundaryNodes, frame: FrameSides, first_new_node: int, flat: tuple, cell_size: float
) -> Patch | None:
    """Fill one frame with four tapering pieces, or None where its loops' counts do not fit or a quad folds."""
    outer, outer_uv, inner, inner_uv, orientation = clockwise_loops(surface, nodes, flat)
    n_o, n_i = len(outer), len(inner)
    if frame.equal and n_o != n_i:
        return None
    axes = frame_axes([outer_uv, inner_uv])
    got_o, got_i = quarter_corners(outer_uv, axes), quarter_corners(inner_uv, axes)
    if got_o is None or got_i is None:
        return None
    # Corners match by the quarter of the edge that leaves them; both loops run the same way round.
    o_at, o_q = got_o
    i_at = got_i[0][np.argsort(got_i[1])][o_q]
    start = int(np.argmin(i_at))
    o_at, i_at = _unwrapped(np.roll(o_at, -start), n_o), np.roll(i_at, -start)
    if not np.all(np.diff(i_at) > 0):
        return None  # the loops list their corners in another order round the hole
    i_at = _inner_corners(o_at, i_at, n_o, n_i, frame.equal)
    if i_at is None:
        return None
    o_at = o_at % n_o
    gaps = np.linalg.norm(outer_uv[o_at] - inner_uv[i_at], axis=1)
    m = max(1, int(round(float(gaps.mean()) / cell_size)))
    # Fixed nodes: the outer loop, then the inner; then each cut's own nodes, then each piece's rows.
    placed, nxt = [outer_uv, inner_uv], n_o + n_i
    cut_uv, cut_ids = [], []
    for k in range(4):
        line = inner_uv[i_at[k]] + np.linspace(0.0, 1.0, m + 1)[:, None] * (outer_uv[o_at[k]] - inner_uv[i_at[k]])
        cut_uv.append(line)
        cut_ids.append(np.r_[n_o + i_at[k], nxt + np.arange(m - 1), o_at[k]])
        placed.append(line[1:-1])
        nxt += m - 1
    quads = []
    for k in range(4):
        k1 = (k + 1) % 4
        bottom, top = _run(inner_uv, i_at[k], i_at[k1]), _run(outer_uv, o_at[k], o_at[k1])
        side_uv = [bottom, cut_uv[k1], top, cut_uv[k]]
        counts = row_counts(row_widths(flat, side_uv), len(bottom) - 1, len(top) - 1, cell_size)
        rows = taper_nodes(*side_uv, counts)
        numbers = [n_o + _run_ids(n_i, i_at[k], i_at[k1])]
        for j in range(1, m):
            own = rows[j][1:-1]
            numbers.append(np.r_[cut_ids[k][j], nxt + np.arange(len(own)), cut_ids[k1][j]])
            placed.append(own)
            nxt += len(own)
        numbers.append(_run_ids(n_o, o_at[k], o_at[k1]))
        quads.append(piece_quads(numbers))
    all_uv, quads = np.vstack(placed), np.vstack(quads)
    if np.sign(polygon_areas(all_uv, quads).sum()) != orientation:
        quads = quads[:, ::-1]
    free = np.zeros(len(all_uv), dtype=bool)
    free[n_o + n_i :] = True
    all_uv = optimise_quads(all_uv, quads, free, cell_size)
    return lift_patch(flat, face_ids, all_uv, quads, n_o + n_i, np.r_[outer, inner], first_new_node, orientation < 0)
