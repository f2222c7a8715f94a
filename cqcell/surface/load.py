"""From an STL path to a repaired :class:`Surface`, with every fix counted."""

from __future__ import annotations

import logging
import os

import numpy as np

from ..errors import InputError
from .read import read_stl, weld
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
    faces, report = repair(vertices, faces)
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    surface = Surface(vertices[used], remap[faces], side=side)
    report = RepairReport(
        welded_vertices=max(0, exact - len(vertices)),
        duplicate_triangles=report.duplicate_triangles,
        degenerate_triangles=report.degenerate_triangles,
        flipped_triangles=report.flipped_triangles,
    )
    return surface, report


def load_surface(path: str | os.PathLike, weld_tolerance: float = 1e-7, side: int = 1) -> tuple[Surface, RepairReport]:
    """Read an STL file into a repaired surface; warn with the count of each fix."""
    tris = read_stl(path)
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
