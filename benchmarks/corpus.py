"""Parts that several benchmarks measure, built with CadQuery as a user's CAD export would be.

Scripts in this folder import it as ``corpus``: Python puts a script's own
folder first on its path, so they run from any folder.
"""

from __future__ import annotations


def bolt_plate(holes: float = 6.5):
    """The pure-quad issue's plate: 80 x 60 x 6 mm, a 64 x 44 mm pattern of four holes and two more on its axis, 30 mm apart.

    Returns a CadQuery Workplane; ``holes`` is their diameter in mm.
    """
    import cadquery as cq

    plate = cq.Workplane().box(80, 60, 6).faces(">Z").workplane().rect(64, 44, forConstruction=True).vertices().hole(holes)
    return plate.faces(">Z").workplane().pushPoints([(-15, 0), (15, 0)]).hole(holes)
