"""cqcell for build123d: ``cqcell.build123d.lattice(...)`` returns a ``build123d.Part``.

Install with ``pip install -e ".[build123d]"`` into a fresh environment: the
extra pins build123d to the OCP build cadquery uses (see the README).

>>> import build123d as bd
>>> import cqcell.build123d
>>> plate = bd.Box(60, 40, 4)
>>> lat = cqcell.build123d.lattice(plate.faces().sort_by(bd.Axis.Z)[-1], cell_size=6, offset=5, cell="bcc", strut_diameter=0.8)
>>> part = plate + lat  # one solid: the lattice stands on the plate's top face
"""

from __future__ import annotations

from .docs import LATTICE_DOC


def lattice(surface, cell_size: float, offset: float, cell: str = "thesis", strut_diameter: float | None = None, **options):
    from .api import lattice as _lattice
    from .cad.b3d import as_cadquery, to_part

    lat = _lattice(as_cadquery(surface), cell_size, offset, cell, strut_diameter, **options)
    return to_part(lat)


lattice.__doc__ = (
    LATTICE_DOC.split("    Returns")[0]
    + """    Returns
    -------
    build123d.Part
        The fused lattice (one Solid per body); ``part.lattice`` is the
        :class:`cqcell.cad.editor.LatticeWorkplane` with ``.report``,
        ``.preview``, ``.graph`` and ``.stl_mesh``.

    ``surface`` may also be a build123d Shape or a list of them (faces
    picked from a Part keep their layer inside that part).
    """
)
