"""Exact point-to-surface distance (libigl's AABB tree)."""

from __future__ import annotations

import igl
import numpy as np

from ..surface.topology import Surface


def closest_points(surface: Surface, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact closest points on the surface's triangles.

    Parameters
    ----------
    surface : Surface
    points : (p, 3) float

    Returns
    -------
    distance : (p,) float
    face : (p,) int
    closest : (p, 3) float
    """
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if len(pts) == 0:
        return np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 3))
    d2, face, closest = igl.point_mesh_squared_distance(pts, surface.vertices, surface.faces)
    return np.sqrt(np.maximum(d2, 0.0)), face.astype(np.int64), closest


def depth_inside(surface: Surface, points: np.ndarray) -> np.ndarray:
    """(p,) float: distance from a closed surface, negative for points outside it (generalised winding number below ½).

    Parameters
    ----------
    surface : Surface
        Closed; its winding may face either way.
    points : (p, 3) float
    """
    d, _, _ = closest_points(surface, points)
    if not len(d):
        return d
    pts = np.ascontiguousarray(points, dtype=np.float64)
    w = np.abs(igl.fast_winding_number(np.asarray(surface.vertices, np.float64), np.asarray(surface.faces, np.int64), pts))
    return np.where(w < 0.5, -d, d)
