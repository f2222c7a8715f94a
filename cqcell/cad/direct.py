"""The clean part of the lattice as B-rep faces that share their edges, with no boolean.

A strut's axis passes through its nodes' centres, so its cylinder (a cone
when graded) meets each node sphere in one exact circle. Around a *clean*
node (:func:`cqcell.truss.hubs.clean_nodes`: alone in its hub, strut holes
disjoint) the union of the sphere and its struts therefore has a known
boundary: the sphere with one circular hole per strut, and each strut's side
face from circle to circle. Those faces are made on their analytic surfaces,
and each circle is one edge that the sphere and the strut both use, so the
shell closes by construction. Only each circle's curve in the sphere's
(u, v) parameters has to be computed, by projection.

Nodes whose struts cross outside the sphere in pairs
(:func:`cqcell.truss.crossings.crossing_pairs`) are built here too: each
pair shares a half-ellipse and leaves one two-arc hole in the sphere
(:mod:`cqcell.cad.crossing`).

A strut from a clean node to a hub that still needs a boolean ends in a disc
at the strut's cut point; the hub ends in the same disc, and glue joins the
two. Each connected piece of the clean part becomes one solid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from OCP.BRep import BRep_Builder, BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Curve
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakeWire
from OCP.BRepCheck import BRepCheck_Analyzer
from OCP.BRepLib import BRepLib
from OCP.Geom import Geom_ConicalSurface, Geom_CylindricalSurface, Geom_SphericalSurface
from OCP.GeomProjLib import GeomProjLib
from OCP.gp import gp_Ax3, gp_Dir, gp_Pln, gp_Pnt
from OCP.TopAbs import TopAbs_EDGE
from OCP.TopExp import TopExp, TopExp_Explorer
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS, TopoDS_Edge, TopoDS_Face, TopoDS_Shell, TopoDS_Solid
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..truss.hubs import holes_by_node
from .crossing import Crossings, circle_arcs
from .solids import seam_clearance, sphere_frame

_TOL = 1e-7  # OCCT's confusion tolerance: edges start there and SameParameter raises it as needed
_SEAM_MARGIN = 0.02  # radians kept between a hole and the sphere's seam or poles, where OCCT's classifier is fragile
_BUILDER = BRep_Builder()


def _pnt(v) -> gp_Pnt:
    return gp_Pnt(float(v[0]), float(v[1]), float(v[2]))


def _dir(v) -> gp_Dir:
    return gp_Dir(float(v[0]), float(v[1]), float(v[2]))


def hidden_seam_frames(seam: np.ndarray, count: int = 12) -> list[tuple[np.ndarray, np.ndarray]]:
    """Frames whose seam faces ``seam`` (3,) and whose poles lie across it, turned in ``count`` steps about it.

    A node sphere whose far side lies inside solid material (a skin) keeps
    its seam and poles there, so the face left after the boolean has no
    seam, and no seam cut into pieces, to read back wrong from STEP.
    """
    x = np.asarray(seam, float) / np.linalg.norm(seam)
    a = np.cross(x, [1.0, 0.0, 0.0] if abs(x[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(x, a)
    return [(np.cos(k * np.pi / count) * a + np.sin(k * np.pi / count) * b, x) for k in range(count)]


def sphere_frames(
    struts: np.ndarray, u: np.ndarray, t: np.ndarray, rho: np.ndarray, clean: np.ndarray, prefer: dict[int, list] | None = None
) -> dict[int, tuple]:
    """Seam and pole frame of each ``clean`` node whose holes that frame keeps off the seam and poles.

    Parameters
    ----------
    struts : (m, 2) int
    u : (m, 3) float
        Unit strut directions, first node to second.
    t, rho : (m, 2) float
        End circles (:func:`cqcell.truss.hubs.end_rings`).
    clean : (n,) bool
    prefer : dict or None
        Node -> frames to try first (:func:`hidden_seam_frames`).

    Returns
    -------
    dict
        Node -> (axis, seam) (:func:`cqcell.cad.solids.sphere_frame`). A
        clean node missing from it has to be built by boolean.
    """
    frames = {}
    for v, dirs, alpha, _ in holes_by_node(struts, u, t, rho):
        if clean[v]:
            for frame in [*(prefer or {}).get(v, []), sphere_frame(dirs)]:
                if (seam_clearance(dirs, *frame) > alpha + _SEAM_MARGIN).all():
                    frames[v] = frame
                    break
    return frames


def _tube(origin, axis, r0: float, slope: float, t0: float, t1: float) -> tuple[TopoDS_Face, TopoDS_Edge, TopoDS_Edge]:
    """Side face of a strut between axial distances ``t0 < t1`` from ``origin``.

    The radius is ``r0 + slope * t``; a cone when ``slope`` is not zero.
    Returns the face and its two circle edges (at ``t0``, at ``t1``) as the
    face uses them.
    """
    ax = gp_Ax3(_pnt(origin), _dir(axis))
    if abs(slope) < 1e-12:
        surf, scale = Geom_CylindricalSurface(ax, r0), 1.0
    else:
        ang = float(np.arctan(slope))
        surf, scale = Geom_ConicalSurface(ax, ang, r0), 1.0 / np.cos(ang)  # v runs along the slant
    face = BRepBuilderAPI_MakeFace(surf, 0.0, 2 * np.pi, t0 * scale, t1 * scale, _TOL).Face()
    lo = hi = None
    exp = TopExp_Explorer(face, TopAbs_EDGE)
    o = np.asarray(origin, float)
    while exp.More():
        e = TopoDS.Edge_s(exp.Current())
        exp.Next()
        if BRep_Tool.IsClosed_s(e, face):
            continue  # the seam
        p = BRep_Tool.Pnt_s(TopExp.FirstVertex_s(e))
        t = (np.array([p.X(), p.Y(), p.Z()]) - o) @ axis
        if abs(t - t0) < abs(t - t1):
            lo = e
        else:
            hi = e
    return face, lo, hi


def _disc(edge: TopoDS_Edge, centre, normal) -> TopoDS_Face:
    """Planar disc bounded by a tube's circle ``edge`` (as the tube uses it), facing ``normal``."""
    wire = BRepBuilderAPI_MakeWire(TopoDS.Edge_s(edge.Reversed())).Wire()
    return BRepBuilderAPI_MakeFace(gp_Pln(_pnt(centre), _dir(normal)), wire, True).Face()


def _sphere(centre, R: float, frame, holes: list[list[TopoDS_Edge]]) -> TopoDS_Face | None:
    """Sphere face with one hole per loop of edges (as the struts' faces use them); None if OCCT finds it invalid.

    A loop is one circle, or the two ring arcs of a crossing pair (:mod:`cqcell.cad.crossing`).
    """
    axis, seam = frame
    surf = Geom_SphericalSurface(gp_Ax3(_pnt(centre), _dir(axis), _dir(seam)), float(R))
    face = BRepBuilderAPI_MakeFace(surf, _TOL).Face()
    loc = TopLoc_Location()
    for loop in holes:
        wire = BRepBuilderAPI_MakeWire()
        for e in loop:
            ad = BRepAdaptor_Curve(e)
            c2 = GeomProjLib.Curve2d_s(BRep_Tool.Curve_s(e, 0.0, 0.0), ad.FirstParameter(), ad.LastParameter(), surf)
            if c2 is None:
                return None
            _BUILDER.UpdateEdge(e, c2, surf, loc, _TOL)
            # The projection is an approximation: measure its deviation into the edge tolerance.
            _BUILDER.SameParameter(e, False)
            BRepLib.SameParameter_s(e, _TOL, False)
            if BRep_Tool.Tolerance_s(e) > 1e-4 * R:  # a gross misfit only: tolerances are absolute
                return None
        for e in reversed(loop):
            wire.Add(TopoDS.Edge_s(e.Reversed()))
        if not wire.IsDone():
            return None
        _BUILDER.Add(face, wire.Wire())
    if not BRepCheck_Analyzer(face, True).IsValid():
        return None
    return face


def _crossed_strut(
    cross: Crossings, s: int, crossed: list[int], ca: bool, cb: bool, cut: float, length: float, M, t, out, holes
) -> list[int]:
    """Faces of strut ``s``, which crosses its partner at the ends in ``crossed``; the nodes to build by boolean if one fails.

    A strut crossed at both ends is split where its two crossings leave the
    most room, in two faces whose seams each run through their own tip.
    """
    r = float(cross.radii[s, 0])
    if len(crossed) == 2:
        ka, kb = cross.tip_distance(s, 0), cross.tip_distance(s, 1)
        mid = 0.5 * (ka + length - kb)
        f0 = cross.frame(s, 0)
        arcs = circle_arcs(f0.origin + mid * f0.axis, f0.axis, f0.x, r, [cross.seam_point(s, 0, mid), cross.seam_point(s, 1, length - mid)])
        bad = []
        for e in (0, 1):
            face = cross.face(s, e, arcs)
            if face is None:
                bad.append(int(cross.struts[s, e]))
            else:
                out.append(face[0])
        return bad
    e = crossed[0]
    f = cross.frame(s, e)
    plain = cb if e == 0 else ca  # the other end is a ring on a sphere built here, else a disc at the cut
    reach = length - t[s, 1 - e] if plain else (cut if e == 0 else length - cut)
    centre = f.origin + reach * f.axis
    arcs = circle_arcs(centre, f.axis, f.x, r, [cross.seam_point(s, e, reach)])
    face = cross.face(s, e, arcs)
    if face is None:
        return [int(cross.struts[s, e])]
    out.append(face[0])
    (edge,) = face[1]
    if plain:
        holes.setdefault(int(cross.struts[s, 1 - e]), []).append([edge])
    else:
        out.append(_disc(edge, M, f.axis))
    return []


@dataclass
class DirectPart:
    """Solids of the clean part, and the nodes that turned out not to be buildable this way."""

    solids: list[TopoDS_Solid]
    failed: list[int]


def direct_solids(
    nodes: np.ndarray,
    struts: np.ndarray,
    radii_ends: np.ndarray,
    R: np.ndarray,
    M: np.ndarray,
    t: np.ndarray,
    frames: dict[int, tuple],
    tick=None,
    partner: dict | None = None,
) -> DirectPart:
    """Build the clean part of the lattice face by face.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    R : (n,) float
        Sphere radius per node.
    M : (m, 3) float
        Cut point of each strut, where it meets a hub built by boolean (on
        its axis, so the strut's own radius there matches the hub's disc).
    t : (m, 2) float
        Axial distance of each end circle from its node
        (:func:`cqcell.truss.hubs.end_rings`).
    frames : dict
        The nodes to build here, each with its sphere's frame
        (:func:`sphere_frames`).
    tick : callable or None
        Called as ``tick(nodes_done)`` now and then.
    partner : dict or None
        Strut ends that cross their partner outside the sphere,
        ``(strut, end) -> (strut, end)``
        (:func:`cqcell.truss.crossings.crossing_pairs`).

    Returns
    -------
    DirectPart
        ``failed`` lists clean nodes whose sphere face OCCT rejected; the
        caller builds them by boolean instead and calls again.
    """
    p, q = nodes[struts[:, 0]], nodes[struts[:, 1]]
    length = np.linalg.norm(q - p, axis=1)
    u = (q - p) / length[:, None]
    slope = (radii_ends[:, 1] - radii_ends[:, 0]) / length
    clean = np.zeros(len(nodes), dtype=bool)
    clean[list(frames)] = True
    ca, cb = clean[struts[:, 0]], clean[struts[:, 1]]
    touched = np.flatnonzero(ca | cb)
    holes: dict[int, list[list[TopoDS_Edge]]] = {}
    faces_of: dict[int, list[TopoDS_Face]] = {}
    # Struts between clean nodes join their pieces; the others end in a disc.
    both = np.flatnonzero(ca & cb)
    n = len(nodes)
    graph = coo_matrix((np.ones(len(both)), (struts[both, 0], struts[both, 1])), shape=(n, n))
    _, piece = connected_components(graph, directed=False)
    cross = Crossings(nodes, struts, u, radii_ends, R, t, partner or {})
    failed: set[int] = set()
    for s in touched.tolist():
        a, b = int(struts[s, 0]), int(struts[s, 1])
        cut = float((M[s] - p[s]) @ u[s])
        out = faces_of.setdefault(int(piece[a if ca[s] else b]), [])
        crossed = [e for e, ok in ((0, ca[s]), (1, cb[s])) if ok and (s, e) in cross.partner]
        if crossed:
            failed.update(_crossed_strut(cross, s, crossed, ca[s], cb[s], cut, float(length[s]), M[s], t, out, holes))
            continue
        t0 = t[s, 0] if ca[s] else cut
        t1 = length[s] - t[s, 1] if cb[s] else cut
        face, lo, hi = _tube(p[s], u[s], float(radii_ends[s, 0]), float(slope[s]), float(t0), float(t1))
        out.append(face)
        if ca[s]:
            holes.setdefault(a, []).append([lo])
        else:
            out.append(_disc(lo, M[s], -u[s]))
        if cb[s]:
            holes.setdefault(b, []).append([hi])
        else:
            out.append(_disc(hi, M[s], u[s]))
    for (s, e), other in cross.partner.items():
        if (s, e) < other and clean[struts[s, e]]:
            holes.setdefault(int(struts[s, e]), []).append(cross.hole(s, e))
    for i, (v, hv) in enumerate(holes.items()):
        if tick and i % 50 == 49:
            tick(i + 1)
        face = None if v in failed else _sphere(nodes[v], float(R[v]), frames[v], hv)
        if face is None:
            failed.add(v)
            continue
        faces_of[int(piece[v])].append(face)
    if tick:
        tick(len(holes))
    solids = []
    for fs in faces_of.values():
        shell = TopoDS_Shell()
        _BUILDER.MakeShell(shell)
        for f in fs:
            _BUILDER.Add(shell, f)
        shell.Closed(True)
        solid = TopoDS_Solid()
        _BUILDER.MakeSolid(solid)
        _BUILDER.Add(solid, shell)
        solids.append(solid)
    return DirectPart(solids, sorted(failed))
