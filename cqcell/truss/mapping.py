"""Maps from a reference cell to a physical cell: trilinear for hexes, linear for wedges."""

from __future__ import annotations

import numpy as np


def hex_shape(params: np.ndarray) -> np.ndarray:
    """(p, 8) float: trilinear shape functions, VTK corner order, at (p, 3) points of [0, 1]^3."""
    x, y, z = params[:, 0], params[:, 1], params[:, 2]
    X = np.stack([1 - x, x, x, 1 - x, 1 - x, x, x, 1 - x], 1)
    Y = np.stack([1 - y, 1 - y, y, y, 1 - y, 1 - y, y, y], 1)
    Z = np.stack([1 - z, 1 - z, 1 - z, 1 - z, z, z, z, z], 1)
    return X * Y * Z


def wedge_shape(params: np.ndarray) -> np.ndarray:
    """(p, 6) float: linear wedge shape functions at (xi, eta, zeta).

    The template's triangle corners (0, 0), (1, 0), (0, 1) go to wedge nodes
    0, 1, 2 on the surface side and 3, 4, 5 on the offset side.
    """
    xi, eta, zeta = params[:, 0], params[:, 1], params[:, 2]
    tri = np.stack([1 - xi - eta, xi, eta], 1)
    return np.hstack([tri * (1 - zeta)[:, None], tri * zeta[:, None]])


def map_cells(points: np.ndarray, cells: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Map reference points into every cell.

    Parameters
    ----------
    points : (n, 3) float
    cells : (k, 8) or (k, 6) int
    params : (p, 3) float

    Returns
    -------
    (k, p, 3) float
    """
    shape = hex_shape(params) if cells.shape[1] == 8 else wedge_shape(params)
    return np.einsum("pc,kcd->kpd", shape, points[cells])
