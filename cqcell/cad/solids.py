"""B-rep primitives for struts and nodes, and the checks every later step relies on.

Only this package imports OCP and cadquery. Struts are cylinders (cones when
the two end radii differ) and nodes full spheres, built directly with OCCT's
primitive makers: one call per solid, no Workplane overhead.
"""

from __future__ import annotations

import numpy as np
from OCP.BRep import BRep_Builder, BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Curve
from OCP.BRepAlgoAPI import BRepAlgoAPI_Common, BRepAlgoAPI_Cut
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeSolid
from OCP.BRepCheck import BRepCheck_Analyzer
from OCP.BRepClass3d import BRepClass3d
from OCP.BRepGProp import BRepGProp
from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCone, BRepPrimAPI_MakeCylinder, BRepPrimAPI_MakeSphere
from OCP.GeomAbs import GeomAbs_Circle
from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt
from OCP.GProp import GProp_GProps
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SHELL, TopAbs_SOLID, TopAbs_VERTEX
from OCP.TopExp import TopExp, TopExp_Explorer
from OCP.TopoDS import TopoDS, TopoDS_Compound, TopoDS_Shape
from OCP.TopTools import TopTools_IndexedMapOfShape

from ..errors import CadError


def strut_solid(p0: np.ndarray, p1: np.ndarray, r0: float, r1: float | None = None) -> TopoDS_Shape:
    """A cylinder (or cone) from ``p0`` to ``p1``.

    Parameters
    ----------
    p0, p1 : (3,) float
    r0 : float
        Radius at ``p0``.
    r1 : float or None
        Radius at ``p1``; ``r0`` when None.
    """
    d = np.asarray(p1, float) - np.asarray(p0, float)
    h = float(np.linalg.norm(d))
    ax = gp_Ax2(gp_Pnt(*map(float, p0)), gp_Dir(*(d / h)))
    if r1 is None or abs(r1 - r0) <= 1e-9 * max(r0, r1):
        return BRepPrimAPI_MakeCylinder(ax, float(r0), h).Shape()
    return BRepPrimAPI_MakeCone(ax, float(r0), float(r1), h).Shape()


def node_solid(p: np.ndarray, r: float, frame: tuple[np.ndarray, np.ndarray] | None = None) -> TopoDS_Shape:
    """A full sphere (OCCT's maker; cadquery's ``Solid.makeSphere`` defaults to a hemisphere).

    ``frame`` = (axis, seam direction) places the poles and the seam; see
    :func:`sphere_frame`.
    """
    if frame is None:
        return BRepPrimAPI_MakeSphere(gp_Pnt(*map(float, p)), float(r)).Shape()
    a, x = frame
    ax = gp_Ax2(gp_Pnt(*map(float, p)), gp_Dir(*map(float, a)), gp_Dir(*map(float, x)))
    return BRepPrimAPI_MakeSphere(ax, float(r)).Shape()


def _half_space(n: np.ndarray, c: float, centre: np.ndarray, size: float) -> TopoDS_Shape:
    """A box standing for {x : n·x ≥ c} within ``size`` of ``centre``."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    x = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    above = float(n @ centre - c)
    foot = np.asarray(centre, float) - above * n
    corner = foot - size * x - size * y
    # Deep enough to hold the shape wherever its centre lies on the kept side: a box 2 size deep from the
    # plane missed the far end of a strut whose centre stood 0.75 into it (size 0.4), leaving a loose sliver.
    depth = max(above, 0.0) + size
    return BRepPrimAPI_MakeBox(gp_Ax2(gp_Pnt(*corner), gp_Dir(*n), gp_Dir(*x)), 2 * size, 2 * size, depth).Shape()


def trimmed(shape: TopoDS_Shape, cuts: list[np.ndarray], centre: np.ndarray, size: float) -> TopoDS_Shape:
    """``shape`` less what its cuts remove; a cut (k, 4) keeps the union of {x : n·x ≥ c} over its rows.

    ``size`` bounds the shape's extent from ``centre``: each half-space is a box that large.
    """
    for cut in cuts:
        if len(cut) == 1:
            op = BRepAlgoAPI_Common(shape, _half_space(cut[0, :3], cut[0, 3], centre, size))
        else:
            removed = _half_space(-cut[0, :3], -cut[0, 3], centre, size)
            for row in cut[1:]:
                removed = BRepAlgoAPI_Common(removed, _half_space(-row[:3], -row[3], centre, size)).Shape()
            op = BRepAlgoAPI_Cut(shape, removed)
        if not op.IsDone():
            raise CadError("a trim cut did not finish")
        shape = op.Shape()
    return shape


def _candidate_frames() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(48, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    helper = np.where(np.abs(axes[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(axes, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axes, u)
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    xs = np.cos(ang)[None, :, None] * u[:, None, :] + np.sin(ang)[None, :, None] * v[:, None, :]
    return np.repeat(axes, 12, axis=0), xs.reshape(-1, 3)


_FRAMES = _candidate_frames()


def sphere_frame(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pole axis and seam direction that keep a sphere's poles and seam away from its struts.

    Struts that meet a sphere where its seam or a pole runs make OCCT's
    intersector return split or empty results (seen on nodes whose struts all
    lie in the default seam plane).

    Parameters
    ----------
    directions : (k, 3) float
        Unit directions of the struts leaving the node.
    """
    axes, xs = _FRAMES
    d = np.asarray(directions, float)
    pole = np.arccos(np.clip(np.abs(d @ axes.T), 0, 1))  # (k, c) angle to the nearer pole
    y = np.cross(axes, xs)
    az = np.abs(np.arctan2(d @ y.T, d @ xs.T))  # (k, c) azimuth from the seam
    score = np.minimum(pole, az * np.sin(np.minimum(pole, np.pi / 2))).min(axis=0)
    best = int(np.argmax(score))
    return axes[best], xs[best]


def seam_clearance(dirs: np.ndarray, axis: np.ndarray, seam: np.ndarray) -> np.ndarray:
    """(k,) float: angle from each hole centre to the sphere's nearest pole or seam.

    Parameters
    ----------
    dirs : (k, 3) float
        Unit directions of the struts leaving the node.
    axis, seam : (3,) float
        Pole axis and the direction in which the seam meridian runs.
    """
    pole = np.arccos(np.clip(np.abs(dirs @ axis), 0.0, 1.0))
    side = np.cross(axis, seam)
    to_seam = np.where(dirs @ seam > 0, np.arcsin(np.clip(np.abs(dirs @ side), 0.0, 1.0)), np.inf)
    return np.minimum(pole, to_seam)


def best_seam(axis: np.ndarray, dirs: np.ndarray, turns: int) -> tuple[float, np.ndarray]:
    """Of ``turns`` seam directions about ``axis`` (3,), the one farthest from the holes of ``dirs`` (k, 3), and that clearance (pi with no holes)."""
    helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    x0 = np.cross(axis, helper)
    x0 /= np.linalg.norm(x0)
    if not len(dirs):
        return float(np.pi), x0
    y0 = np.cross(axis, x0)
    ang = np.linspace(0, 2 * np.pi, turns, endpoint=False)
    seams = np.cos(ang)[:, None] * x0 + np.sin(ang)[:, None] * y0
    scores = [float(seam_clearance(dirs, axis, x).min()) for x in seams]
    k = int(np.argmax(scores))
    return scores[k], seams[k]


def pole_on_strut_frames(directions: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Sphere frames with a pole inside one strut's hole, best first.

    A hole around a pole never meets the seam, so the other holes have more
    room. OCCT's boolean fused hubs this way that it failed with the pole
    and seam between the holes: large holes, such as the diamond cell's four
    struts at about 109 degrees on spheres 1.4 times their radius.

    Parameters
    ----------
    directions : (k, 3) float
        Unit directions of the struts leaving the node.

    Returns
    -------
    list of (axis, seam) pairs, one per strut, ordered by the smallest
    angle from another hole's centre to the seam or a pole (largest first).
    """
    d = np.asarray(directions, float)
    scored = []
    for i, a in enumerate(d):
        score, seam = best_seam(a, np.delete(d, i, axis=0), 36)
        scored.append((score, i, a, seam))
    scored.sort(key=lambda z: (-z[0], z[1]))
    return [(a, x) for _, _, a, x in scored]


def compound(shapes) -> TopoDS_Compound:
    comp = TopoDS_Compound()
    b = BRep_Builder()
    b.MakeCompound(comp)
    for s in shapes:
        b.Add(comp, s)
    return comp


def volume(shape: TopoDS_Shape) -> float:
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props)
    return float(props.Mass())


def area(shape: TopoDS_Shape) -> float:
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, props)
    return float(props.Mass())


def is_valid(shape: TopoDS_Shape, parallel: bool = False) -> bool:
    """BRepCheck_Analyzer with geometry controls; ``parallel`` on every core (not inside hub workers, which are the parallelism)."""
    return bool(BRepCheck_Analyzer(shape, True, parallel).IsValid())


def circle_edges(shape: TopoDS_Shape) -> np.ndarray:
    """(k, 7) float: centre (3), unit axis (3) and radius of every distinct edge of ``shape`` that lies on a circle."""
    edges = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_EDGE, edges)
    out = []
    for i in range(1, edges.Extent() + 1):
        curve = BRepAdaptor_Curve(TopoDS.Edge_s(edges.FindKey(i)))
        if curve.GetType() == GeomAbs_Circle:
            c = curve.Circle()
            p, d = c.Location(), c.Axis().Direction()
            out.append((p.X(), p.Y(), p.Z(), d.X(), d.Y(), d.Z(), c.Radius()))
    return np.array(out, dtype=float).reshape(-1, 7)


def subshapes(shape: TopoDS_Shape, kind) -> list[TopoDS_Shape]:
    """Every sub-shape of ``kind`` (``TopAbs_SOLID``, ``TopAbs_SHELL``, ...), cast to its type."""
    cast = {TopAbs_SOLID: TopoDS.Solid_s, TopAbs_SHELL: TopoDS.Shell_s}.get(kind, lambda x: x)
    out = []
    exp = TopExp_Explorer(shape, kind)
    while exp.More():
        out.append(cast(exp.Current()))
        exp.Next()
    return out


def vertex_points(shape: TopoDS_Shape) -> np.ndarray:
    """(k, 3) float: the points of the shape's vertices (each once per use in a face's edges)."""
    return np.array(
        [(p.X(), p.Y(), p.Z()) for p in (BRep_Tool.Pnt_s(TopoDS.Vertex_s(v)) for v in subshapes(shape, TopAbs_VERTEX))]
    ).reshape(-1, 3)


def count(shape: TopoDS_Shape, kind) -> int:
    exp = TopExp_Explorer(shape, kind)
    n = 0
    while exp.More():
        n += 1
        exp.Next()
    return n


def topology_counts(shape: TopoDS_Shape) -> dict[str, int]:
    return {
        "solids": count(shape, TopAbs_SOLID),
        "shells": count(shape, TopAbs_SHELL),
        "faces": count(shape, TopAbs_FACE),
    }


def without_cavities(shape: TopoDS_Shape) -> tuple[TopoDS_Shape, int]:
    """``shape`` with every solid reduced to its outer shell, and how many inner shells (voids) were filled.

    Where struts and node spheres close around empty space, the union is a
    solid with inner shells: voids that would trap powder or resin.
    """
    solids = []
    filled = 0
    exp = TopExp_Explorer(shape, TopAbs_SOLID)
    while exp.More():
        solid = TopoDS.Solid_s(exp.Current())
        shells = count(solid, TopAbs_SHELL)
        if shells > 1:
            solid = BRepBuilderAPI_MakeSolid(BRepClass3d.OuterShell_s(solid)).Solid()
            filled += shells - 1
        solids.append(solid)
        exp.Next()
    if not filled:
        return shape, 0
    return (solids[0] if len(solids) == 1 else compound(solids)), filled
