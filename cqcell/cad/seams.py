"""Hubs whose sphere seams run through holes, and whether such a hub reads back from STEP.

A boolean hub's sphere is cut by its struts and by the other spheres of a
merged hub. When the sphere's seam runs through two or more of those holes,
the face's outer wire holds several pieces of the seam. OCCT keeps that face
valid in memory, but its STEP reader can rebuild it as one face per wire and
lose the seam pieces: the re-imported solid is then open
(``BRepCheck_UnorientableShape``). Such hubs are written and read back once
in memory, and rebuilt with their poles turned into strut holes when that
fails; hubs with whole seams skip the check.
"""

from __future__ import annotations

import os
import tempfile

from OCP.BRep import BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Surface
from OCP.GeomAbs import GeomAbs_Sphere
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SOLID
from OCP.TopExp import TopExp_Explorer
from OCP.TopoDS import TopoDS, TopoDS_Shape
from OCP.TopTools import TopTools_IndexedMapOfShape

from .export import read_step, write_step
from .solids import count, is_valid, volume


def seam_broken(shape: TopoDS_Shape) -> bool:
    """True when a sphere face of ``shape`` has its seam cut into two or more edges."""
    faces = TopExp_Explorer(shape, TopAbs_FACE)
    while faces.More():
        face = TopoDS.Face_s(faces.Current())
        if BRepAdaptor_Surface(face).GetType() == GeomAbs_Sphere:
            edges = TopTools_IndexedMapOfShape()
            ex = TopExp_Explorer(face, TopAbs_EDGE)
            while ex.More():
                edges.Add(ex.Current())
                ex.Next()
            seams = sum(BRep_Tool.IsClosed_s(TopoDS.Edge_s(edges.FindKey(i)), face) for i in range(1, edges.Extent() + 1))
            if seams >= 2:
                return True
        faces.Next()
    return False


def reads_back(shape: TopoDS_Shape, rel_tol: float = 1e-6) -> bool:
    """True when ``shape``, one solid, re-imports from STEP as one valid solid of the same volume."""
    fd, path = tempfile.mkstemp(suffix=".step")
    os.close(fd)
    try:
        write_step(shape, path)
        back = read_step(path)
    finally:
        os.unlink(path)
    v = volume(shape)
    return count(back, TopAbs_SOLID) == 1 and is_valid(back) and abs(volume(back) - v) <= rel_tol * abs(v)
