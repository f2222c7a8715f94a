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


def _energy(x: np.ndarray, quads: np.ndarray, free: np.ndarray, fixed_uv: np.ndarray, L: float, weight: float, sign: float = 1.0):
    uv = fixed_uv.copy()
    uv[free] = x.reshape(-1, 2)
    grad = np.zeros_like(uv)
    total = 0.0
    for k in range(4):
        p, q, r = quads[:, k], quads[:, (k + 1) % 4], quads[:, (k - 1) % 4]
        u, v = uv[q] - uv[p], uv[r] - uv[p]
        nu, nv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
        inv = 1.0 / np.maximum(nu * nv, 1e-300)
        c = np.einsum("ij,ij->i", u, v) * inv
        total += float(np.sum(c * c))
        du = 2 * c[:, None] * (v * inv[:, None] - c[:, None] * u / np.maximum(nu * nu, 1e-300)[:, None])
        dv = 2 * c[:, None] * (u * inv[:, None] - c[:, None] * v / np.maximum(nv * nv, 1e-300)[:, None])
        # Barrier on the corner's signed sine, cross(u, v) / (|u| |v|).
        sn = sign * (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]) * inv
        short = np.maximum(SINE_FLOOR - sn, 0.0)
        total += BARRIER * float(np.sum(short * short))
        ds = -2 * BARRIER * short * sign  # dE / d(cross * inv), per corner
        perp_v = np.stack([v[:, 1], -v[:, 0]], axis=1)
        perp_u = np.stack([-u[:, 1], u[:, 0]], axis=1)
        su = sign * sn
        du += ds[:, None] * (perp_v * inv[:, None] - su[:, None] * u / np.maximum(nu * nu, 1e-300)[:, None])
        dv += ds[:, None] * (perp_u * inv[:, None] - su[:, None] * v / np.maximum(nv * nv, 1e-300)[:, None])
        np.add.at(grad, q, du)
        np.add.at(grad, r, dv)
        np.add.at(grad, p, -du - dv)
        # Each side once: the side from corner k to corner k + 1.
        length = np.maximum(nu, 1e-300)
        e = length / L - 1.0
        total += weight * float(np.sum(e * e))
        dl = (2 * weight * e / L / length)[:, None] * u
        np.add.at(grad, q, dl)
        np.add.at(grad, p, -dl)
    return total, grad[free].ravel()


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
    res = minimize(
        _energy,
        uv[free].ravel(),
        args=(quads, free, uv, float(cell_size), float(weight), float(sign)),
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": iterations},
    )
    out = uv.copy()
    out[free] = res.x.reshape(-1, 2)

    def folded(x: np.ndarray) -> int:
        return int(np.count_nonzero(sign * polygon_areas(x, quads) <= 0))

    # A start with folds (shifted grid lines) may keep some; never take a result with more.
    return out if folded(out) <= folded(uv) else uv
