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

    All four corners are evaluated at once, one coordinate row at a time
    ((3, 4, q) arrays): at a few hundred quads, as the optimiser calls it, that
    is 2.5 times faster than a corner at a time on (q, 3) rows. Sums run in
    the order the row-wise version's ``einsum`` used, so results are the same
    to the last bit.
    """
    q = quads.T  # (4, q): corner k of every quad
    p, a, b = q, q[[1, 2, 3, 0]], q[[3, 0, 1, 2]]  # each corner, the next and the one before
    X, N = x.T, normals.T  # (3, n): one coordinate at a time, so that every product below runs on contiguous rows
    xp = X[:, p]
    u, v, n = X[:, a] - xp, X[:, b] - xp, N[:, p]  # (3, 4, q)
    nu = np.maximum(np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]), 1e-12 * L)
    nv = np.maximum(np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]), 1e-12 * L)
    inv = 1.0 / (nu * nv)
    c = (u[0] * v[0] + u[2] * v[2] + u[1] * v[1]) * inv
    w = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
    s = (w[0] * n[0] + w[2] * n[2] + w[1] * n[1]) * inv
    short = np.maximum(SINE_FLOOR - s, 0.0)
    e = nu / L - 1.0
    # Summed corner by corner (each row as np.sum sums it), as the sums always ran.
    cc, ss, ee = ((t * t).sum(axis=1).tolist() for t in (c, short, e))
    total = 0.0
    for k in range(4):
        total += cc[k]
        total += BARRIER * ss[k]
        total += weight * ee[k]
    ds = (-2 * BARRIER) * short
    c2 = 2 * c
    cu, cv, su, sv = c / nu**2, c / nv**2, s / nu**2, s / nv**2
    le = 2 * weight * e / (L * nu)
    vxn = (v[1] * n[2] - v[2] * n[1], v[2] * n[0] - v[0] * n[2], v[0] * n[1] - v[1] * n[0])
    nxu = (n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2], n[0] * u[1] - n[1] * u[0])
    idx = np.stack([a, b, p], axis=1).ravel()
    grad = np.empty((len(x), 3))
    for j in range(3):  # the gradient's x, y and z: angle term, barrier, side term
        du = c2 * (v[j] * inv - cu * u[j])
        dv = c2 * (u[j] * inv - cv * v[j])
        du += ds * (vxn[j] * inv - su * u[j])
        dv += ds * (nxu[j] * inv - sv * v[j])
        du += le * u[j]
        grad[:, j] = np.bincount(idx, weights=np.stack([du, dv, -du - dv], axis=1).ravel(), minlength=len(x))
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
