"""One repaired :class:`Surface` from triangles or a mesh file, with every fix counted.

Inputs with several bodies go through :func:`cqcell.surface.bodies.split_bodies`.
"""

from __future__ import annotations

import logging
import os

import numpy as np

from ..errors import InputError
from .formats import read_mesh_file
from .read import weld
from .repair import RepairReport, repair
from .topology import Surface

log = logging.getLogger(__name__)


def surface_from_triangles(triangles: np.ndarray, weld_tolerance: float = 1e-7, side: int = 1) -> tuple[Surface, RepairReport]:
    """Weld, repair and wrap triangles as a :class:`Surface`.

    Parameters
    ----------
    triangles : (f, 3, 3) float
    weld_tolerance : float
        Relative to the bounding-box diagonal.
    side : {1, -1}
        Offset side relative to the STL normals.

    Returns
    -------
    surface : Surface
    report : RepairReport
        ``welded_vertices`` counts corners merged beyond exact duplicates.
    """
    vertices, faces, _ = weld(triangles, weld_tolerance)
    exact = len(np.unique(triangles.reshape(-1, 3), axis=0))
    vertices, faces, report, _ = repair(vertices, faces)
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    surface = Surface(vertices[used], remap[faces], side=side)
    return surface, report.plus(welded_vertices=max(0, exact - len(np.unique(vertices, axis=0))))


def load_surface(path: str | os.PathLike, weld_tolerance: float = 1e-7, side: int = 1) -> tuple[Surface, RepairReport]:
    """Read a mesh file into one repaired surface; warn with the count of each fix."""
    tris = read_mesh_file(path).triangles
    try:
        surface, report = surface_from_triangles(tris, weld_tolerance, side)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    if report.welded_vertices:
        log.warning(
            "welded %d nearly coincident corner(s) within %.3g of the bounding-box diagonal",
            report.welded_vertices,
            weld_tolerance,
        )
    if report.total:
        log.warning("repaired %s: %s", path, report.message())
    return surface, report
