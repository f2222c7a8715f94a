"""cqcell: conformal truss lattices on surfaces, fused to one B-rep solid (STEP) and a watertight STL.

The pipeline follows Kilian's thesis method: STL -> partitions -> flattened
grids -> quad/tri surface mesh -> offset -> hex/prism cells -> unit-cell
trusses -> CadQuery/OCP solid.
"""

from __future__ import annotations

import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

from .config import Config, Flattening, NodeMode, OffsetMethod, Units  # noqa: E402
from .diagnostics import CqcellWarning  # noqa: E402
from .docs import LATTICE_DOC  # noqa: E402
from .errors import CadError, CqcellError, ExportError, InputError, MeshError, OffsetError, ReadError, TemplateError  # noqa: E402


def lattice(
    surface,
    cell_size: float,
    offset: float,
    cell: str = "thesis",
    strut_diameter: float | None = None,
    out_dir=None,
    progress=None,
    **options,
):
    from .api import lattice as _lattice

    return _lattice(surface, cell_size, offset, cell, strut_diameter, out_dir, progress, **options)


lattice.__doc__ = LATTICE_DOC


def register_workplane_plugin() -> None:
    """Add ``cq.Workplane.cqcellLattice``; importing :mod:`cqcell.api` does the same."""
    from .api import register_workplane_plugin as _register

    _register()


def sweep(surface, cell_size, offset: float, diameters, **options):
    """Yield ``(point, result)`` per point of cell size(s) x ``cell`` name(s) x diameters; see :func:`cqcell.study.sweep`.

    ``progress=True`` shows a progress bar; cqcell's warnings arrive as
    :class:`CqcellWarning` and its errors name keyword arguments.
    """
    from .study import sweep as _sweep

    return _sweep(surface, cell_size=cell_size, offset=offset, diameters=diameters, **options)


__all__ = [
    "CadError",
    "Config",
    "CqcellError",
    "CqcellWarning",
    "ExportError",
    "Flattening",
    "InputError",
    "MeshError",
    "NodeMode",
    "OffsetError",
    "OffsetMethod",
    "ReadError",
    "TemplateError",
    "Units",
    "lattice",
    "register_workplane_plugin",
    "sweep",
    "__version__",
]
