"""Offset layers of a surface mesh, with the fold check and offset statistics (Table 5-3)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..config import OffsetMethod
from ..errors import OffsetError
from ..mesh.quality import corner_turns, newell_normals
from ..surface.distance import closest_points
from ..surface.sampling import Samples
from ..surface.topology import Surface
from .fast import fast_offset, node_directions
from .pointcloud import pointcloud_offset
from .thinning import bad_elements, thin


@dataclass(eq=False)
class OffsetLayers:
    """Node positions of every offset layer.

    Attributes
    ----------
    layers : list of (n, 3) float
        ``layers[k]`` is the mesh offset by (k + 1) D; node i matches surface node i.
    method : OffsetMethod
    seconds : float
    scale : (n,) float
        Fraction of the exact offset kept at each node: 1 everywhere unless
        the layer was thinned where the exact offset folds.
    bad_elements : (k,) int
        Surface elements (quads first, then triangles) whose cells fold even
        at the thinnest layer; the caller leaves them out.
    """

    layers: list[np.ndarray]
    method: OffsetMethod
    seconds: float
    scale: np.ndarray | None = None
    bad_elements: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def thinned(self) -> bool:
        return self.scale is not None and bool(np.any(self.scale < 1))


def flipped(base: np.ndarray, off: np.ndarray, elements: np.ndarray) -> np.ndarray:
    """(k,) bool: offset elements whose corners turn against the base element's normal."""
    if len(elements) == 0:
        return np.zeros(0, dtype=bool)
    return np.any(corner_turns(off, elements, newell_normals(base, elements)) <= 0, axis=1)


def _offset_once(surface, samples, points, kind, ref, distance, method):
    if method is OffsetMethod.POINTCLOUD:
        return pointcloud_offset(surface, samples, points, kind, ref, distance)
    return fast_offset(surface, samples, points, kind, ref, distance)


def offset_layers(
    surface: Surface,
    samples: Samples,
    points: np.ndarray,
    kind: np.ndarray,
    ref: np.ndarray,
    elements: list[np.ndarray],
    distance: float,
    layers: int = 1,
    method: OffsetMethod = OffsetMethod.FAST,
    strict: bool = False,
) -> OffsetLayers:
    """Offset the mesh nodes by D, 2 D, ..., thinning the layer locally where it would fold.

    Layer k is the offset of the input surface by (k + 1) D, which is the
    offset of layer k - 1 by D for an exact offset; consecutive layers share
    their nodes in the cells. Where an exact offset element turns over or a
    cell's Jacobian is not positive, nodes are pulled back
    (:func:`cqcell.offset.thinning.thin`).

    Raises
    ------
    OffsetError
        With ``strict``, when the exact offset folds: the region and the
        largest safe offset (found by bisection with the fast method).
    """
    method = OffsetMethod(method)
    t0 = time.perf_counter()
    exact = [_offset_once(surface, samples, points, kind, ref, (k + 1) * distance, method) for k in range(layers)]
    els = [el for el in elements if len(el)]
    folded = np.concatenate([flipped(prev, off, el) for prev, off in zip([points, *exact[:-1]], exact) for el in els])
    cells_bad = bad_elements(points, exact, _quads_tris(elements))
    if not folded.any() and not cells_bad.any():
        return OffsetLayers(exact, method, time.perf_counter() - t0, np.ones(len(points)))
    if strict:
        bad = cells_bad | folded.reshape(layers, -1).any(axis=0)
        first = np.concatenate([e.reshape(len(e), -1)[:, :3] for e in els])[np.flatnonzero(bad)[0]]
        where = points[first].mean(axis=0)
        safe = largest_safe_offset(surface, samples, points, kind, ref, elements, layers * distance)
        advice = (
            f"use --offset {safe / layers:.4g} or less"
            + (" per layer" if layers > 1 else "")
            + ", or leave out --strict-offset to thin the layer there"
            if safe > 0
            else "leave out --strict-offset to thin the layer there, or use a smaller --cell-size"
        )
        raise OffsetError(
            f"an offset of {layers * distance:g} folds {int(np.count_nonzero(bad))} element(s) near "
            f"({where[0]:.4g}, {where[1]:.4g}, {where[2]:.4g}), where the surface curves "
            f"concavely tighter than the offset or the part is thinner than the layer; {advice}"
        )
    # Where no point is D clear of the surface (a wall thinner than the layer), the push ends anywhere:
    # pull back along the node's own direction instead.
    direction = node_directions(surface, kind, ref)
    for k, q in enumerate(exact):
        d, _, _ = closest_points(surface, q)
        lost = d < 0.98 * (k + 1) * distance
        q[lost] = points[lost] + (k + 1) * distance * direction[lost]
    th = thin(surface, points, exact, _quads_tris(elements), layers * distance)
    out = [points + th.scale[:, None] * (q - points) for q in exact]
    return OffsetLayers(out, method, time.perf_counter() - t0, th.scale, th.bad_cells)


def _quads_tris(elements: list[np.ndarray]) -> list[np.ndarray]:
    """[quads (q, 4), tris (t, 3)] from the element list, empty where absent."""
    quads = next((e for e in elements if e.ndim == 2 and e.shape[1] == 4), np.zeros((0, 4), np.int64))
    tris = next((e for e in elements if e.ndim == 2 and e.shape[1] == 3), np.zeros((0, 3), np.int64))
    return [quads, tris]


def largest_safe_offset(surface, samples, points, kind, ref, elements, distance, steps: int = 12) -> float:
    """Largest offset (to bisection precision) at which no element of the fast offset folds."""
    lo, hi = 0.0, distance
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        off = fast_offset(surface, samples, points, kind, ref, mid)
        if any(np.any(flipped(points, off, el)) for el in elements if len(el)):
            hi = mid
        else:
            lo = mid
    return lo
