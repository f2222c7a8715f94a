"""Corner angles and side lengths of a quad mesh, optimised over its free nodes.

The energy is the sum over quad corners of cos^2 of the corner angle (zero
for a right angle) plus ``weight`` times the sum over sides of
(length / L - 1)^2. A barrier keeps every corner's sine above
:data:`SINE_FLOOR` (corners between about 45 and 135 degrees), so that no
quad folds and none is left flat enough for the quality checks to split.
Fixed nodes (partition boundaries, which neighbouring partitions share) stay
where they are. L-BFGS with the analytic gradient needs a few hundred
evaluations for a partition of a few thousand nodes. A result with an
inverted quad is not kept.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from .quality import polygon_areas

SINE_FLOOR = 0.72
"""Corners whose sine falls below this pay the barrier: about 46 to 134 degrees stay free."""
BARRIER = 50.0


def corner_energy(x: np.ndarray, quads: np.ndarray, normals: np.ndarray, L: float, weight: float) -> tuple[float, np.ndarray]:
    """The energy of quads over nodes ``x`` (n, 3) and its gradient (n, 3).

    ``normals`` (n, 3) is the unit normal at each node: the barrier's sine is
    cross(u, v) . n / (|u| |v|), positive at a corner of a counter-clockwise
    quad. A flat mesh has ``x[:, 2] = 0`` and normals (0, 0, +-1).
    """
    total = 0.0
    at, push = [], []  # gradient contributions: node indices and (k, 3) vectors, summed once at the end
    for k in range(4):
        p, a, b = quads[:, k], quads[:, (k + 1) % 4], quads[:, (k - 1) % 4]
        u, v = x[a] - x[p], x[b] - x[p]
        nu, nv = np.maximum(np.linalg.norm(u, axis=1), 1e-12 * L), np.maximum(np.linalg.norm(v, axis=1), 1e-12 * L)
        inv = 1.0 / (nu * nv)
        c = np.einsum("ij,ij->i", u, v) * inv
        total += float(np.sum(c * c))
        du = 2 * c[:, None] * (v * inv[:, None] - (c / nu**2)[:, None] * u)
        dv = 2 * c[:, None] * (u * inv[:, None] - (c / nv**2)[:, None] * v)
        n = normals[p]
        s = np.einsum("ij,ij->i", np.cross(u, v), n) * inv
        short = np.maximum(SINE_FLOOR - s, 0.0)
        total += BARRIER * float(np.sum(short * short))
        ds = -2 * BARRIER * short
        du += ds[:, None] * (np.cross(v, n) * inv[:, None] - (s / nu**2)[:, None] * u)
        dv += ds[:, None] * (np.cross(n, u) * inv[:, None] - (s / nv**2)[:, None] * v)
        # Each side once: the side from corner k to corner k + 1.
        e = nu / L - 1.0
        total += weight * float(np.sum(e * e))
        du += (2 * weight * e / (L * nu))[:, None] * u
        at += [a, b, p]
        push += [du, dv, -du - dv]
    idx, vec = np.concatenate(at), np.vstack(push)
    grad = np.stack([np.bincount(idx, weights=vec[:, j], minlength=len(x)) for j in range(3)], axis=1)
    return total, grad


def optimise_quads(
    uv: np.ndarray, quads: np.ndarray, free: np.ndarray, cell_size: float, weight: float = 0.5, iterations: int = 300
) -> np.ndarray:
    """Free nodes moved to square the quads up, in the plane of ``uv``.

    Parameters
    ----------
    uv : (n, 2) float
    quads : (q, 4) int
        All wound alike.
    free : (n,) bool
        Nodes that may move.
    cell_size : float
        Target side L.
    weight : float
        Of the side-length term against the angle term.

    Returns
    -------
    (n, 2) float
        The optimised nodes, or ``uv`` unchanged when the optimum folds more quads than it had.
    """
    free = np.asarray(free, dtype=bool)
    if not free.any() or len(quads) == 0:
        return uv
    sign = np.sign(np.sum(polygon_areas(uv, quads)))
    x0 = np.c_[uv, np.zeros(len(uv))]
    normals = np.tile([0.0, 0.0, sign], (len(uv), 1))

    def energy(y: np.ndarray) -> tuple[float, np.ndarray]:
        x = x0.copy()
        x[free, :2] = y.reshape(-1, 2)
        total, grad = corner_energy(x, quads, normals, float(cell_size), float(weight))
        return total, grad[free, :2].ravel()

    res = minimize(energy, uv[free].ravel(), jac=True, method="L-BFGS-B", options={"maxiter": iterations})
    out = uv.copy()
    out[free] = res.x.reshape(-1, 2)

    def folded(x: np.ndarray) -> int:
        return int(np.count_nonzero(sign * polygon_areas(x, quads) <= 0))

    # A start with folds (shifted grid lines) may keep some; never take a result with more.
    return out if folded(out) <= folded(uv) else uv
