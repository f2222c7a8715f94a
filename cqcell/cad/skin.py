"""Skins as B-rep: faceted slabs with coplanar facets merged, fused to the lattice, drilled.

A closed CAD part keeps its own faces: :func:`exact_part` gives its solids
to :func:`lightened` in place of the faceted part, so its planes, cylinders
and fillets stay analytic in the STEP file; and :func:`inner_offset` gives
the skin's inner face as OCCT's offset of those faces, so that the skin is
exactly as thick everywhere.

A slab mesh becomes a solid of planar faces, one per coplanar region, so a
flat panel's skin has six faces and not one per triangle. The lattice already is one valid solid, and only its
skin-side nodes and strut ends overlap a skin, so one boolean of the
lattice with the slabs touches only those: every other face is copied.
"""

from __future__ import annotations

import numpy as np
from OCP.BRep import BRep_Builder
from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
from OCP.BRepBuilderAPI import (
    BRepBuilderAPI_MakeEdge,
    BRepBuilderAPI_MakeFace,
    BRepBuilderAPI_MakeSolid,
    BRepBuilderAPI_MakeVertex,
    BRepBuilderAPI_MakeWire,
)
from OCP.BRepCheck import BRepCheck_Analyzer
from OCP.BRepLib import BRepLib
from OCP.BRepOffset import BRepOffset_Skin
from OCP.BRepOffsetAPI import BRepOffsetAPI_MakeOffsetShape
from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder
from OCP.GeomAbs import GeomAbs_Arc
from OCP.gp import gp_Ax2, gp_Dir, gp_Pln, gp_Pnt
from OCP.ShapeFix import ShapeFix_Shape, ShapeFix_Solid
from OCP.ShapeUpgrade import ShapeUpgrade_ShapeDivideClosed
from OCP.TopAbs import TopAbs_FACE, TopAbs_SHELL, TopAbs_SOLID
from OCP.TopoDS import TopoDS, TopoDS_Shape, TopoDS_Shell, TopoDS_Solid
from OCP.TopTools import TopTools_ListOfShape

from ..errors import CadError
from ..skin import planar_regions
from .fuse import fuse_shapes
from .seams import seam_edges
from .solids import compound, count, is_valid, subshapes, volume


def faceted_solid(vertices: np.ndarray, faces: np.ndarray) -> TopoDS_Shape:
    """A valid solid bounded by the triangles, each coplanar region one planar face.

    The topology is built once and shared: one vertex per mesh vertex, one
    edge per mesh edge on a region's boundary, one face per region
    (:func:`cqcell.skin.planar_regions`), so no sewing is needed.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
        A closed, outward-wound triangle mesh.
    """
    extent = float(np.ptp(vertices, axis=0).max())
    regions = planar_regions(vertices, faces, 1e-9 * extent)
    verts: dict[int, object] = {}
    edges: dict[tuple[int, int], object] = {}

    def vertex(i: int):
        v = verts.get(i)
        if v is None:
            v = verts[i] = BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, vertices[i]))).Vertex()
        return v

    def edge(a: int, b: int):
        key = (a, b) if a < b else (b, a)
        e = edges.get(key)
        if e is None:
            e = edges[key] = BRepBuilderAPI_MakeEdge(vertex(key[0]), vertex(key[1])).Edge()
        return e if a < b else e.Reversed()

    builder = BRep_Builder()
    shells: dict[int, TopoDS_Shell] = {}
    for normal, point, loops, piece, tris in regions:
        shell = shells.get(piece)
        if shell is None:
            shell = shells[piece] = TopoDS_Shell()
            builder.MakeShell(shell)
        face = _planar_face(normal, point, loops, edge)
        if len(tris) > 1 and not BRepCheck_Analyzer(face).IsValid():
            # A merged outline OCCT cannot orient (a thinned slab folds over itself there): keep its triangles.
            for t in tris:
                builder.Add(shell, _planar_face(_normal(vertices[t]), vertices[t[0]], [t], edge))
            continue
        builder.Add(shell, face)
    solid = TopoDS_Solid()
    builder.MakeSolid(solid)
    for shell in shells.values():
        # A slab of a closed part has two: its outer face, and the inner face bounding the space within.
        builder.Add(solid, shell)
    if volume(solid) <= 0:
        fix = ShapeFix_Solid(solid)
        fix.Perform()
        solid = fix.Solid()
    if volume(solid) <= 0 or not is_valid(solid, parallel=True):
        raise CadError("the skin did not make a valid solid")
    return solid


def _normal(tri: np.ndarray) -> np.ndarray:
    n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    return n / np.linalg.norm(n)


def _planar_face(normal, point, loops, edge):
    """One planar face bounded by ``loops`` of vertex indices, the first the outer one; ``edge(a, b)`` gives shared edges."""
    plane = gp_Pln(gp_Pnt(*map(float, point)), gp_Dir(*map(float, normal)))
    wires = []
    for loop in loops:
        w = BRepBuilderAPI_MakeWire()
        for a, b in zip(loop, np.roll(loop, -1)):
            w.Add(TopoDS.Edge_s(edge(int(a), int(b))))
        if not w.IsDone():
            raise CadError("a skin face's outline did not close")
        wires.append(w.Wire())
    mf = BRepBuilderAPI_MakeFace(plane, wires[0], True)
    for w in wires[1:]:
        mf.Add(w)
    if not mf.IsDone():
        raise CadError("a skin face could not be built")
    return mf.Face()


def exact_part(solids: list) -> TopoDS_Shape:
    """The part's CAD solids (``cq.Solid`` or ``TopoDS_Solid``) as one compound, for :func:`lightened`."""
    shapes = [getattr(s, "wrapped", s) for s in solids]
    bad = [s for s in shapes if not is_valid(s)]
    if bad:
        raise CadError(f"{len(bad)} of the part's CAD solids are not valid B-rep")
    return compound(shapes)


def inner_offset(part: TopoDS_Shape, depth: float) -> TopoDS_Shape | None:
    """Each solid of ``part`` (:func:`exact_part`) offset ``depth`` inwards, as solids; None where OCCT cannot.

    OCCT offsets the faces (arcs at convex edges, so a fillet of radius r
    becomes one of r - depth) and gives a shell; the solid it bounds must be
    valid and keep the part's count of shells. A fillet or a wall thinner
    than ``depth`` fails that, and the caller keeps a faceted inner face.
    """
    out = []
    for solid in subshapes(part, TopAbs_SOLID):
        m = BRepOffsetAPI_MakeOffsetShape()
        try:
            m.PerformByJoin(solid, -float(depth), 1e-7, BRepOffset_Skin, False, False, GeomAbs_Arc)
        except Exception:  # noqa: BLE001 - OCCT raises Standard_Failure subclasses on a failed offset
            return None
        if not m.IsDone():
            return None
        shells = subshapes(m.Shape(), TopAbs_SHELL)
        if len(shells) != len(subshapes(solid, TopAbs_SHELL)):
            return None
        make = BRepBuilderAPI_MakeSolid()
        for sh in shells:
            make.Add(TopoDS.Shell_s(sh))
        inner = make.Solid()
        BRepLib.OrientClosedSolid_s(inner)
        if not is_valid(inner, parallel=True) or not 0 < volume(inner) < volume(solid):
            return None
        out.append(inner)
    return compound(out)


def boundary_mesh(shape: TopoDS_Shape, deflection: float) -> tuple[np.ndarray, np.ndarray]:
    """The closed triangle mesh of a solid's faces, welded where faces share edges, wound outwards.

    Returns
    -------
    vertices : (v, 3) float
    faces : (t, 3) int
    """
    import cadquery as cq
    import trimesh

    points, triangles = cq.Shape.cast(shape).tessellate(float(deflection), 0.2)
    mesh = trimesh.Trimesh(np.array([p.toTuple() for p in points]), np.asarray(triangles, dtype=np.int64), process=True)
    mesh.update_faces(mesh.nondegenerate_faces())  # a sphere's pole row collapses once its copies are welded
    mesh.remove_unreferenced_vertices()
    if not mesh.is_watertight:
        raise CadError("the part's inner offset did not tessellate into a closed mesh")
    if mesh.volume < 0:
        mesh.invert()
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def face_count(shape: TopoDS_Shape) -> int:
    return count(shape, TopAbs_FACE)


def drill(start: np.ndarray, diameter: float, length: float) -> TopoDS_Shape:
    """A vertical cylinder from half a diameter above ``start`` (3,) down ``length``."""
    top = np.asarray(start, dtype=float) + [0.0, 0.0, 0.5 * diameter]
    ax = gp_Ax2(gp_Pnt(float(top[0]), float(top[1]), float(top[2]) - length), gp_Dir(0, 0, 1))
    return BRepPrimAPI_MakeCylinder(ax, 0.5 * diameter, length).Shape()


def _cut(shape: TopoDS_Shape, *tools: TopoDS_Shape) -> TopoDS_Shape:
    """``shape`` less the ``tools``, which may overlap each other (each is a separate argument of one boolean)."""
    c = BRepAlgoAPI_Cut()
    objects, others = TopTools_ListOfShape(), TopTools_ListOfShape()
    objects.Append(shape)
    for t in tools:
        others.Append(t)
    c.SetArguments(objects)
    c.SetTools(others)
    c.SetRunParallel(True)
    c.SetUseOBB(True)
    c.Build()
    if not c.IsDone():
        raise CadError("a cut of the lightened part did not finish")
    return c.Shape()


def lightened(
    part: TopoDS_Shape,
    space: TopoDS_Shape,
    cores: list[TopoDS_Shape],
    lattice: TopoDS_Shape,
    drills: list[TopoDS_Shape],
    bodies: int,
    deeper: TopoDS_Shape | None = None,
) -> TopoDS_Shape:
    """A closed part with the lattice's ``space`` (less the lattice) and hollow ``cores`` taken out, then drilled.

    Both lie strictly inside the part, so the part needs no boolean: its
    shell and their shells, turned inside out, bound one solid. The only
    boolean that meets the lattice is the cut of its space, where the
    lattice crosses the skins' inner faces. With ``deeper`` (the part
    beyond the lattice's space), ``space`` is the part's inner offset and
    loses ``deeper`` in the same cut.
    """
    empty = _cut(space, lattice) if deeper is None else _cut(space, deeper, lattice)
    builder = BRep_Builder()
    solid = TopoDS_Solid()
    builder.MakeSolid(solid)
    for s in subshapes(part, TopAbs_SHELL):
        builder.Add(solid, s)
    for hollow in [empty, *cores]:
        for s in subshapes(hollow, TopAbs_SHELL):
            builder.Add(solid, s.Reversed())
    shape = _cut(solid, compound(drills)) if drills else solid
    solids = count(shape, TopAbs_SOLID)
    if solids != bodies or not is_valid(shape, parallel=True):
        raise CadError(f"the lightened part is {solids} solid(s){'' if solids != bodies else ', invalid'}, not {bodies} valid solid(s)")
    return shape


def with_skins(lattice: TopoDS_Shape, skins: list[TopoDS_Shape], bodies: int) -> TopoDS_Shape:
    """The lattice fused with its skins, checked to be ``bodies`` valid solids."""
    shape = fuse_shapes([lattice, *skins])
    solids = count(shape, TopAbs_SOLID)
    if solids != bodies or not is_valid(shape, parallel=True):
        raise CadError(
            f"the lattice with its skins is {solids} solid(s){'' if solids != bodies else ', invalid'}, not {bodies} valid solid(s)"
        )
    return shape


def readable(shape: TopoDS_Shape) -> TopoDS_Shape:
    """The same solid with every closed face (sphere, cylinder) split at its seam, where some face's seam is cut, so that STEP reads it back.

    Skins cut node spheres and drills in ways no sphere frame can foresee;
    a sphere face whose seam is cut into pieces reads back from STEP as
    its complement. Split open (ShapeUpgrade_ShapeDivideClosed), it reads
    back as written. The new edges only need their parameter curves made
    consistent (BRepLib.SameParameter): ShapeFix_Shape over every face did
    the same in 7.7 s against 0.7 s on the demo panel's 7,401 faces, of
    which 3 had a cut seam. ShapeFix_Shape remains the fallback where that
    is not valid; the undivided shape is kept if neither checks valid. A
    shape with no cut seam is returned as it is.
    """
    if not any(seam_edges(f) >= 2 for f in subshapes(shape, TopAbs_FACE)):
        return shape
    d = ShapeUpgrade_ShapeDivideClosed(shape)
    d.SetNbSplitPoints(1)
    d.SetSurfaceSegmentMode(False)  # the pieces keep the sphere or cylinder itself, not a trimmed copy of it
    d.Perform()
    out = d.Result()
    BRepLib.SameParameter_s(out, 1e-7, True)
    solids = count(shape, TopAbs_SOLID)
    if count(out, TopAbs_SOLID) == solids and is_valid(out, parallel=True):
        return out
    fix = ShapeFix_Shape(out)
    fix.Perform()
    out = fix.Shape()
    if count(out, TopAbs_SOLID) == solids and is_valid(out, parallel=True) and abs(volume(out) / volume(shape) - 1) < 1e-6:
        return out
    return shape
