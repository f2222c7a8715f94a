"""build123d shapes in, a ``build123d.Part`` out: both wrap the same OCP ``TopoDS_Shape``, so nothing is copied."""

from __future__ import annotations

import cadquery as cq


def as_cadquery(surface):
    """A build123d Shape (or a list of them) as the CadQuery shapes cqcell reads; anything else as given."""
    items = surface if isinstance(surface, (list, tuple)) else [surface]
    if not items or not all(hasattr(s, "wrapped") and not isinstance(s, (cq.Shape, cq.Workplane)) for s in items):
        return surface
    shapes = [cq.Shape.cast(s.wrapped) for s in items]
    return shapes[0] if len(shapes) == 1 else shapes


def to_part(lat):
    """The lattice's solid(s) as a ``build123d.Part``, with the LatticeWorkplane at ``part.lattice``."""
    import build123d as bd

    solids = [bd.Solid(s.wrapped) for v in lat.vals() for s in cq.Shape.cast(v.wrapped).Solids()]
    part = bd.Part(solids)
    part.lattice = lat
    return part
