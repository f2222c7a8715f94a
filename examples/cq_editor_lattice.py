"""A BCC lattice on a curved panel made with CadQuery itself; open in CQ-editor or run through cadquery.cqgi.

The panel is the outer face of a 60 degree cylinder sector (radius 30 mm,
24 mm tall). It is meshed with 6 mm cells, offset 5 mm into the sector (a face
picked from a solid gets its layer under the skin; side="out" puts it outside) and filled
with BCC struts of 0.9 mm.
"""

import cadquery as cq

import cqcell.api  # noqa: F401  registers cq.Workplane.cqcellLattice

surface = cq.Workplane("XY").cylinder(24, 30, angle=60).faces("%CYLINDER")

lattice = surface.cqcellLattice(cell_size=6.0, offset=5.0, cell="bcc", strut_diameter=0.9, angle_criterion=0.6)

# The preview is cqcell's own light mesh, drawn at once; show_object(lattice) would have CQ-editor
# mesh the fused B-rep for display, which takes longer than building it. lattice.val() is the solid.
show_object(lattice.preview, name="lattice", options={"color": "steelblue"})  # noqa: F821
show_object(surface, name="surface", options={"alpha": 0.7})  # noqa: F821
