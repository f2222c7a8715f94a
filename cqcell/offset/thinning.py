"""Fold-free local thinning of an offset layer.

Where the exact offset would fold (a concave region tighter than the layer,
the collapse of a part's edges seen from inside, a wall thinner than two
layers, a small hole or boss), each node is pulled back along its own offset
segment, from the exact offset point towards its surface point, by a factor
``scale`` in (0, 1]. Along such a segment the pulled-back points stay apart
even where the exact ones meet, so folds open.

``scale`` is the largest value that

* keeps the node no nearer to the surface than its share of the layer (so
  it never passes the middle of a thin wall, where the far side would be
  nearer than its own),
* gives every cell corner above it a positive scaled Jacobian, in every layer,
* changes by at most ``grade`` per layer thickness of distance between
  neighbouring nodes, so that cell thickness varies gradually.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import scaled_jacobians
from ..surface.distance import closest_points
from ..surface.topology import Surface

#: Smallest scaled Jacobian a thinned cell corner keeps (1 for a cube).
MIN_SCALED_JACOBIAN = 0.05
#: Smallest fraction of the layer a cell keeps; thinner cells are given up (left out).
MIN_SCALE = 0.25


@dataclass(eq=False)
class Thinning:
    """How far each node was pulled back.

    Attributes
    ----------
    scale : (n,) float
        Fraction of the exact offset kept at each node (1: not thinned).
    bad_cells : (k,) int
        Surface elements (quads first, then triangles) whose cells would be
        thinner than ``MIN_SCALE`` of the layer, or still fold: they are left out.
    """

    scale: np.ndarray
    bad_cells: np.ndarray


def _stacked(base: np.ndarray, exact: list[np.ndarray], scale: np.ndarray) -> list[np.ndarray]:
    return [base + scale[:, None] * (q - base) for q in exact]


def _cells(elements: list[np.ndarray], n: int, layers: int) -> list[np.ndarray]:
    """Hex (q, 8) and wedge (t, 6) connectivity of every layer, as :func:`cqcell.cells.build_cells` orders it."""
    quads, tris = elements
    out = []
    for k in range(layers):
        lo, hi = k * n, (k + 1) * n
        out.append((np.hstack([quads + lo, quads + hi]), np.hstack([tris[:, ::-1] + lo, tris[:, ::-1] + hi])))
    return out


def bad_elements(base: np.ndarray, layers: list[np.ndarray], elements: list[np.ndarray], threshold: float = 0.0) -> np.ndarray:
    """(q + t,) bool: surface elements whose cell, in any layer, has a corner at or below ``threshold`` scaled Jacobian."""
    n = len(base)
    pts = np.vstack([base, *layers])
    bad = np.zeros(sum(len(e) for e in elements), dtype=bool)
    for hexes, wedges in _cells(elements, n, len(layers)):
        parts = []
        for conn in (hexes, wedges):
            if len(conn):
                j = scaled_jacobians(pts, conn).min(axis=1)
                parts.append(~(j > threshold))
            else:
                parts.append(np.zeros(0, dtype=bool))
        bad |= np.concatenate(parts)
    return bad


def medial_scale(
    surface: Surface, base: np.ndarray, outer: np.ndarray, distance: float, steps: int = 24, slack: float = 0.02, gap: float = 0.2
) -> np.ndarray:
    """(n,) float: the largest pull-back at which each node's segment keeps clear of the rest of the surface.

    Parameters
    ----------
    surface : Surface
    base : (n, 3) float
        Surface nodes.
    outer : (n, 3) float
        Their exact offsets at the full layer thickness ``distance``.
    distance : float
        Total thickness of the layers.
    steps : int
        Scales tried, evenly from 1 down to 1 / steps.
    slack : float
        Relative shortfall of the distance to the surface that is still accepted (faceting).
    gap : float
        Each scale is tested a fraction ``gap`` further out, so that the layers
        of a wall's two sides stop short of each other and their struts stay apart.

    Returns
    -------
    (n,) float
        1 where the whole segment is clear. Where a point at scale s is nearer
        to the surface than ``(1 - slack) s distance``, the segment has
        crossed the middle of a wall or a concave region's centre; the scale
        returned lies below the first such s.
    """
    n = len(base)
    scale = np.ones(n)
    for s in np.linspace(1.0, 1.0 / steps, steps):
        x = base + s * (1 + gap) * (outer - base)
        d, _, _ = closest_points(surface, x)
        short = d < (1 - slack) * s * (1 + gap) * distance
        # A node is limited by the smallest scale that fails: scan from the top, keep lowering.
        scale[short] = np.minimum(scale[short], s - 1.0 / steps)
    return np.clip(scale, 1.0 / steps, 1.0)


def _grade(scale: np.ndarray, edges: np.ndarray, lengths: np.ndarray, grade: float, distance: float) -> np.ndarray:
    """Lower ``scale`` until no neighbour differs by more than ``grade`` per ``distance`` of separation."""
    step = grade * lengths / distance
    a, b = edges[:, 0], edges[:, 1]
    for _ in range(200):
        new = scale.copy()
        np.minimum.at(new, a, scale[b] + step)
        np.minimum.at(new, b, scale[a] + step)
        if np.array_equal(new, scale):
            break
        scale = new
    return scale


def thin(
    surface: Surface,
    base: np.ndarray,
    exact: list[np.ndarray],
    elements: list[np.ndarray],
    distance: float,
    grade: float = 0.5,
    iterations: int = 80,
) -> Thinning:
    """Pull nodes back along their offset segments until no cell folds.

    Parameters
    ----------
    surface : Surface
    base : (n, 3) float
        Surface mesh nodes.
    exact : list of (n, 3) float
        Exact offsets of every layer, the last at the full thickness ``distance``.
    elements : [quads (q, 4) int, tris (t, 3) int]
    distance : float
        Total thickness of the layers.
    grade : float
        Largest change of ``scale`` per ``distance`` of separation between neighbours.
    iterations : int
        Rounds of pulling back the nodes of failing cells.

    Returns
    -------
    Thinning
    """
    quads, tris = elements
    edge_list = [np.stack([quads[:, k], quads[:, (k + 1) % 4]], 1) for k in range(4)] if len(quads) else []
    edge_list += [np.stack([tris[:, k], tris[:, (k + 1) % 3]], 1) for k in range(3)] if len(tris) else []
    edges = np.unique(np.sort(np.concatenate(edge_list), axis=1), axis=0)
    lengths = np.linalg.norm(base[edges[:, 0]] - base[edges[:, 1]], axis=1)
    scale = _grade(medial_scale(surface, base, exact[-1], distance), edges, lengths, grade, distance)
    conn = [quads, tris]
    nq = len(quads)

    def given_up(scale: np.ndarray) -> np.ndarray:
        """(q + t,) bool: elements with a node thinned below MIN_SCALE: too thin to hold a cell."""
        low = scale < MIN_SCALE
        return np.concatenate([low[c].any(axis=1) if len(c) else np.zeros(0, bool) for c in conn])

    for _ in range(iterations):
        bad = bad_elements(base, _stacked(base, exact, scale), elements, MIN_SCALED_JACOBIAN) & ~given_up(scale)
        if not bad.any():
            break
        nodes = np.unique(np.concatenate([conn[0][bad[:nq]].ravel(), conn[1][bad[nq:]].ravel()]))
        scale[nodes] *= 0.8
        scale = _grade(scale, edges, lengths, grade, distance)
    final = given_up(scale) | bad_elements(base, _stacked(base, exact, scale), elements, 0.0)
    return Thinning(scale, np.flatnonzero(final))
