"""One interval assignment for a whole patch layout: how many cell sides each curve gets.

Structured patches conform only if every curve is divided once, for all the
patches that use it, and each four-sided patch has as many segments on a side
as on the side opposite. That is a small integer program: choose counts
``n_c >= 1`` closest to ``length_c / L`` (the sum of ``|n_c - length_c / L|``
is minimised), subject to the patches' equalities and, where a pattern asks
for it, even sums. ``scipy.optimize.milp`` (HiGHS) solves it exactly.

A second term, weighted :data:`SPAN_WEIGHT`, pulls each pair of opposite
sides towards the patch's mean span across them (:attr:`Layout.spans`). A
doubly curved patch is wider in its middle than along its sides (a
capsule's side strip, a sphere's cap), and where opposite sides differ,
every count between their targets costs the same in the first term.
A third, lighter still (:data:`SPREAD_WEIGHT`), breaks the ties that remain
where a sum is fixed, towards segments alike in length.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp

from ..errors import MeshError

SPAN_WEIGHT = 0.5
"""Weight of the mean-span term against the sides' own targets."""
SPREAD_STEPS, SPREAD_WEIGHT = 4, 1e-3
"""A curve in a fixed sum whose deviation passes 1/2, 1, 3/2 and 2 of its target costs this much more per segment at each step.

Where a sum is fixed (the curves around a hole), every split that keeps
each curve at or above its target costs the same in the first term: a
6.5 mm hole of two arcs at L = 6.5, with 8 segments to share, took 6 and 2
as readily as 4 and 4. The steps make the cost convex there, about the
deviation squared over the target, so that the split closest to the
curves' lengths wins; they are too light to outweigh the first term. Only
the curves of fixed sums take them: on every curve they made the program
of the real-parts brick (168 curves) take 3.1 s instead of 0.1 s.
"""


@dataclass(frozen=True)
class Layout:
    """Curves and the constraints the patches put on their segment counts.

    Attributes
    ----------
    lengths : (c,) float
        Length of each curve.
    equal : list of (list of int, list of int)
        Pairs of curve lists whose counts must sum alike: the opposite sides
        of a four-sided patch (a side may be several curves).
    even : list of list of int
        Curve lists whose counts must sum to an even number.
    fixed : list of (list of int, int)
        Curve lists and the count their sum must have.
    spans : list of float or None
        Per equal pair, the length its two sides' counts together should
        cover (twice the patch's mean span across them); None takes the
        sides' own lengths.
    """

    lengths: np.ndarray
    equal: list[tuple[list[int], list[int]]] = field(default_factory=list)
    even: list[list[int]] = field(default_factory=list)
    fixed: list[tuple[list[int], int]] = field(default_factory=list)
    spans: list[float | None] | None = None


def quad_constraints(sides: Sequence[Sequence[int]]) -> list[tuple[list[int], list[int]]]:
    """The two equalities of a four-sided patch whose sides ``sides`` (4 curve lists, in order) bound it."""
    if len(sides) != 4:
        raise ValueError(f"a structured patch has 4 sides, not {len(sides)}")
    return [(list(sides[0]), list(sides[2])), (list(sides[1]), list(sides[3]))]


def assign_intervals(layout: Layout, cell_size: float, minimum: int | np.ndarray = 1) -> np.ndarray:
    """Segment counts per curve, closest to ``length / cell_size``, that every patch accepts.

    Parameters
    ----------
    layout : Layout
    cell_size : float
        Target segment length L.
    minimum : int or (c,) int
        Fewest segments on each curve.

    Returns
    -------
    counts : (c,) int

    Raises
    ------
    MeshError
        When no assignment satisfies the constraints (a layout error).
    """
    target = np.asarray(layout.lengths, float) / float(cell_size)
    c = len(target)
    n_even = len(layout.even)
    n_pairs = len(layout.equal)
    # Variables: counts n (c), deviations t >= |n - target| (c), k with sum = 2 k per even constraint,
    # per equal pair a deviation s >= |sum left + sum right - their targets|, and per curve of a fixed sum
    # and step j the excess e_j >= |n - target| - j w / 2, with w = max(target, 1 / 2).
    spread = sorted({int(i) for curves, _ in layout.fixed for i in curves})
    n_spread = SPREAD_STEPS * len(spread)
    nv = 2 * c + n_even + n_pairs + n_spread
    cost = np.r_[np.zeros(c), np.ones(c), np.zeros(n_even), np.full(n_pairs, SPAN_WEIGHT), np.full(n_spread, SPREAD_WEIGHT)]
    rows, lo, hi = [], [], []

    def row() -> np.ndarray:
        return np.zeros(nv)

    for i in range(c):
        a = row()
        a[i], a[c + i] = 1.0, -1.0  # n - t <= target
        rows.append(a), lo.append(-np.inf), hi.append(target[i])
        b = row()
        b[i], b[c + i] = 1.0, 1.0  # n + t >= target
        rows.append(b), lo.append(target[i]), hi.append(np.inf)
    for k, i in enumerate(spread):
        w = max(float(target[i]), 0.5)
        for j in range(SPREAD_STEPS):
            e = 2 * c + n_even + n_pairs + j * len(spread) + k
            for sign in (1.0, -1.0):
                a = row()
                a[i], a[e] = sign, -1.0  # sign * (n - target) - e <= (j + 1) w / 2
                rows.append(a), lo.append(-np.inf), hi.append(sign * target[i] + 0.5 * (j + 1) * w)
    for j, (left, right) in enumerate(layout.equal):
        a = row()
        np.add.at(a, np.asarray(left, int), 1.0)
        np.add.at(a, np.asarray(right, int), -1.0)
        rows.append(a), lo.append(0.0), hi.append(0.0)
        both = np.r_[np.asarray(left, int), np.asarray(right, int)]
        span = layout.spans[j] if layout.spans is not None else None
        want = float(target[both].sum()) if span is None else float(span) / float(cell_size)
        for sign in (1.0, -1.0):
            b = row()
            np.add.at(b, both, sign)
            b[2 * c + n_even + j] = -1.0  # sign * (sum - want) <= s
            rows.append(b), lo.append(-np.inf), hi.append(sign * want)
    for curves, value in layout.fixed:
        a = row()
        np.add.at(a, np.asarray(curves, int), 1.0)
        rows.append(a), lo.append(float(value)), hi.append(float(value))
    for j, curves in enumerate(layout.even):
        a = row()
        np.add.at(a, np.asarray(curves, int), 1.0)
        a[2 * c + j] = -2.0
        rows.append(a), lo.append(0.0), hi.append(0.0)
    integrality = np.r_[np.ones(c), np.zeros(c), np.ones(n_even), np.zeros(n_pairs), np.zeros(n_spread)]
    bounds = Bounds(
        np.r_[np.broadcast_to(np.asarray(minimum, float), (c,)), np.zeros(c), np.zeros(n_even), np.zeros(n_pairs), np.zeros(n_spread)],
        np.full(nv, np.inf),
    )
    # Solved to optimality: HiGHS's default gap (1e-4 of the objective) is wider than the ties the steps break.
    res = milp(
        cost, constraints=LinearConstraint(np.array(rows), lo, hi), integrality=integrality, bounds=bounds, options={"mip_rel_gap": 1e-9}
    )
    if res.status != 0 or res.x is None:
        raise MeshError(f"no segment counts satisfy the patch layout ({res.message})")
    return np.round(res.x[:c]).astype(np.int64)
