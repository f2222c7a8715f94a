"""A triangle mesh as an OCP shape that viewers draw without meshing it again.

CAD viewers (CQ-editor, OCP CAD Viewer) draw a shape by meshing each B-rep
face, which for a fused lattice takes longer than building it. A face that
carries only a ``Poly_Triangulation`` (no surface) is drawn from that
triangulation as it is: OCCT's mesher skips a face whose triangulation already
meets the requested deflection, and the viewers' normals come from the
triangles themselves when the face has no surface.
"""

from __future__ import annotations

import cadquery as cq
import numpy as np
from OCP.BRep import BRep_Builder
from OCP.gp import gp_Pnt
from OCP.Poly import Poly_Triangle, Poly_Triangulation
from OCP.TopoDS import TopoDS_Compound, TopoDS_Face


def mesh_face(vertices: np.ndarray, faces: np.ndarray) -> TopoDS_Face:
    """One surfaceless face holding the triangulation ``vertices`` (n, 3), ``faces`` (m, 3) (0-based)."""
    tri = Poly_Triangulation(len(vertices), len(faces), False)
    # OCCT numbers nodes and triangles from 1.
    for i, (x, y, z) in enumerate(np.asarray(vertices, float).tolist(), 1):
        tri.SetNode(i, gp_Pnt(x, y, z))
    for j, (a, b, c) in enumerate((np.asarray(faces, np.int64) + 1).tolist(), 1):
        tri.SetTriangle(j, Poly_Triangle(a, b, c))
    tri.Deflection(0.0)  # exact: no viewer's deflection asks for a finer mesh
    face = TopoDS_Face()
    BRep_Builder().MakeFace(face, tri)
    return face


def mesh_compound(parts: list[tuple[np.ndarray, np.ndarray]]) -> cq.Compound:
    """A ``cq.Compound`` of one :func:`mesh_face` per (vertices, faces) part."""
    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    for v, f in parts:
        if len(f):
            builder.Add(comp, mesh_face(v, f))
    return cq.Compound(comp)
