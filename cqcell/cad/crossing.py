"""Two struts that cross outside their node sphere, built face by face (see :mod:`cqcell.truss.crossings`).

For struts of radius r leaving a node centre c along unit directions d1 and
d2 at an angle theta, the two cylinders meet in the bisector plane in an
ellipse centred at c, with semi-axes ``a = r / sin(theta / 2)`` along the
mean direction m and r along the plane's other direction. Its forward tip
``T = c + a m`` lies outside the sphere; the arc of it that does, from P to
Q on the sphere, is the edge the two strut faces share. On the sphere the
pair leaves one hole bounded by two ring arcs, each the part of a strut's
ring that the other strut does not cover.

Each strut face with a crossing at its near end is built on a cylinder
whose u = 0 generator runs through T: its wire goes from T along the
ellipse to the ring, along the ring arc, back to T along the ellipse, up
the seam to the far circle, round it and down the seam again. Every
pcurve on the cylinder is a line except the ellipse's, which is projected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from OCP.BRep import BRep_Builder, BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Curve
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge
from OCP.BRepCheck import BRepCheck_Analyzer
from OCP.BRepLib import BRepLib
from OCP.Geom import Geom_Circle, Geom_CylindricalSurface, Geom_Ellipse
from OCP.Geom2d import Geom2d_Line
from OCP.GeomProjLib import GeomProjLib
from OCP.gp import gp_Ax2, gp_Ax3, gp_Dir, gp_Dir2d, gp_Pnt, gp_Pnt2d, gp_Vec2d
from OCP.TopAbs import TopAbs_FORWARD, TopAbs_REVERSED
from OCP.TopExp import TopExp
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS, TopoDS_Edge, TopoDS_Face, TopoDS_Vertex, TopoDS_Wire

_TOL = 1e-7
_B = BRep_Builder()
_LOC = TopLoc_Location()
_TWO_PI = 2.0 * np.pi


def _pnt(v) -> gp_Pnt:
    return gp_Pnt(float(v[0]), float(v[1]), float(v[2]))


def _dir(v) -> gp_Dir:
    return gp_Dir(float(v[0]), float(v[1]), float(v[2]))


def _vertex(p) -> TopoDS_Vertex:
    v = TopoDS_Vertex()
    _B.MakeVertex(v, _pnt(p), _TOL)
    return v


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


@dataclass
class Frame:
    """A strut face's cylinder: origin at the node, ``axis`` leaving it, u = 0 towards ``x``."""

    origin: np.ndarray
    axis: np.ndarray
    x: np.ndarray
    r: float

    def __post_init__(self) -> None:
        self.y = np.cross(self.axis, self.x)
        self.surface = Geom_CylindricalSurface(gp_Ax3(_pnt(self.origin), _dir(self.axis), _dir(self.x)), self.r)

    def u(self, p: np.ndarray) -> float:
        """Angle of point ``p`` (3,) about the axis, in [0, 2 pi)."""
        q = np.asarray(p, float) - self.origin
        return float(np.arctan2(q @ self.y, q @ self.x)) % _TWO_PI

    def v(self, p: np.ndarray) -> float:
        return float((np.asarray(p, float) - self.origin) @ self.axis)


@dataclass
class Arc:
    """A circle edge, or an arc of one, about a strut's axis: parameter s from ``x`` towards ``axis x x``."""

    edge: TopoDS_Edge
    centre: np.ndarray
    axis: np.ndarray
    x: np.ndarray
    s0: float
    s1: float


def circle_arcs(centre: np.ndarray, axis: np.ndarray, x: np.ndarray, r: float, cuts: list[np.ndarray]) -> list[Arc]:
    """The circle about ``axis`` at ``centre``, split at the points in ``cuts`` (each (3,), on the circle).

    One cut gives one closed edge whose vertex is that point.
    """
    y = np.cross(axis, x)
    angles: list[float] = []
    for a in sorted(float(np.arctan2((p - centre) @ y, (p - centre) @ x)) % _TWO_PI for p in cuts):
        if not angles or a - angles[-1] > 1e-9:
            angles.append(a)
    if len(angles) > 1 and angles[0] + _TWO_PI - angles[-1] <= 1e-9:
        angles.pop()  # the same point either side of 0
    circle = Geom_Circle(gp_Ax2(_pnt(centre), _dir(axis), _dir(x)), r)
    verts = [_vertex(centre + r * (np.cos(a) * x + np.sin(a) * y)) for a in angles]
    arcs = []
    for i, a in enumerate(angles):
        b = angles[i + 1] if i + 1 < len(angles) else angles[0] + _TWO_PI
        v0, v1 = verts[i], verts[(i + 1) % len(verts)]
        edge = BRepBuilderAPI_MakeEdge(circle, v0, v1, a, b).Edge()
        a, b = BRep_Tool.Range_s(edge)  # the builder may move the range by a period
        arcs.append(Arc(edge, centre, axis, x, a, b))
    return arcs


def _arc_pcurve(arc: Arc, f: Frame) -> tuple[Geom2d_Line, float, float]:
    """Line pcurve of ``arc`` on face frame ``f``, placed in [0, 2 pi], and its u at s0 and s1."""
    sign = 1.0 if arc.axis @ f.axis > 0 else -1.0
    off = float(np.arctan2(arc.x @ f.y, arc.x @ f.x))
    mid = off + sign * 0.5 * (arc.s0 + arc.s1)
    off -= _TWO_PI * np.floor(mid / _TWO_PI)
    v = f.v(arc.centre)
    line = Geom2d_Line(gp_Pnt2d(off, v), gp_Dir2d(sign, 0.0))
    return line, off + sign * arc.s0, off + sign * arc.s1


@dataclass
class Junction:
    """The shared edges of one crossing pair at a node."""

    tip: TopoDS_Vertex
    ends: dict  # (strut, end) -> (first ellipse piece, its orientation, last piece, its orientation, ring arc)


class Crossings:
    """Junctions of paired strut ends, built once per pair and shared by both struts' faces.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    u : (m, 3) float
    radii_ends : (m, 2) float
    R : (n,) float
    t : (m, 2) float
        Axial distance of each end ring from its node.
    partner : dict
        ``(strut, end) -> (strut, end)`` (:func:`cqcell.truss.crossings.crossing_pairs`).
    """

    def __init__(self, nodes, struts, u, radii_ends, R, t, partner) -> None:
        self.nodes, self.struts, self.u, self.radii, self.R, self.t = nodes, struts, u, radii_ends, R, t
        self.partner = partner
        self._junctions: dict[tuple[int, int], Junction] = {}
        self._frames: dict[tuple[int, int], Frame] = {}

    def direction(self, s: int, e: int) -> np.ndarray:
        """(3,) unit direction of strut ``s`` leaving its node at end ``e``."""
        return self.u[s] if e == 0 else -self.u[s]

    def frame(self, s: int, e: int) -> Frame:
        """The cylinder frame of strut ``s``'s face at end ``e``: u = 0 towards its partner.

        One per end: pcurves are stored against its surface object.
        """
        if (s, e) not in self._frames:
            d = self.direction(s, e)
            d2 = self.direction(*self.partner[(s, e)])
            self._frames[(s, e)] = Frame(self.nodes[self.struts[s, e]], d, _unit(d2 - (d2 @ d) * d), float(self.radii[s, e]))
        return self._frames[(s, e)]

    def tip_distance(self, s: int, e: int) -> float:
        """Axial distance of the crossing's tip from the node."""
        d, d2 = self.direction(s, e), self.direction(*self.partner[(s, e)])
        theta = float(np.arccos(np.clip(d @ d2, -1, 1)))
        return float(self.radii[s, e]) / np.tan(0.5 * theta)

    def junction(self, s: int, e: int) -> Junction:
        """The pair's half-ellipse (in two pieces, T -> P and Q -> T) and both ring arcs, built on first use.

        Each end's entry gives the ellipse pieces in the order and
        orientation in which that strut's face runs with u increasing, and
        its ring arc, which runs the long way round from P to Q or Q to P.
        """
        key = (s, e)
        if key in self._junctions:
            return self._junctions[key]
        other = self.partner[key]
        c = self.nodes[self.struts[s, e]]
        d1, d2 = self.direction(s, e), self.direction(*other)
        r, R = float(self.radii[s, e]), float(self.R[self.struts[s, e]])
        theta = float(np.arccos(np.clip(d1 @ d2, -1, 1)))
        a = r / np.sin(0.5 * theta)
        m, w = _unit(d1 + d2), _unit(d1 - d2)
        n = np.cross(w, m)
        phi0 = float(np.arccos(np.sqrt((R * R - r * r) / (a * a - r * r))))
        ellipse = Geom_Ellipse(gp_Ax2(_pnt(c), _dir(w), _dir(m)), a, r)
        P = c + a * np.cos(phi0) * m + r * np.sin(phi0) * n
        Q = c + a * np.cos(phi0) * m - r * np.sin(phi0) * n
        vt, vp, vq = _vertex(c + a * m), _vertex(P), _vertex(Q)
        e_tp = BRepBuilderAPI_MakeEdge(ellipse, vt, vp, 0.0, phi0).Edge()  # T -> P
        e_qt = BRepBuilderAPI_MakeEdge(ellipse, vq, vt, -phi0, 0.0).Edge()  # Q -> T
        ends = {}
        for end in (key, other):
            f = self.frame(*end)
            ring = f.origin + float(self.t[end]) * f.axis
            beta = f.u(P) if f.u(P) < np.pi else f.u(Q)
            circle = Geom_Circle(gp_Ax2(_pnt(ring), _dir(f.axis), _dir(f.x)), f.r)
            if f.u(P) < np.pi:  # T -> P, ring P -> Q, Q -> T
                arc = BRepBuilderAPI_MakeEdge(circle, vp, vq, beta, _TWO_PI - beta).Edge()
                ends[end] = (e_tp, TopAbs_FORWARD, e_qt, TopAbs_FORWARD, arc)
            else:  # T -> Q, ring Q -> P, P -> T
                arc = BRepBuilderAPI_MakeEdge(circle, vq, vp, beta, _TWO_PI - beta).Edge()
                ends[end] = (e_qt, TopAbs_REVERSED, e_tp, TopAbs_REVERSED, arc)
            _B.UpdateEdge(arc, Geom2d_Line(gp_Pnt2d(0.0, float(self.t[end])), gp_Dir2d(1.0, 0.0)), f.surface, _LOC, _TOL)
        junction = Junction(vt, ends)
        self._junctions[key] = self._junctions[other] = junction
        return junction

    def hole(self, s: int, e: int) -> list[TopoDS_Edge]:
        """The pair's hole on its sphere: both ring arcs as the strut faces use them, in loop order."""
        j = self.junction(s, e)
        return [j.ends[(s, e)][4], j.ends[self.partner[(s, e)]][4]]

    def face(self, s: int, e: int, far: list[Arc]) -> tuple[TopoDS_Face, list[TopoDS_Edge]] | None:
        """Side face of strut ``s`` from its crossing at end ``e`` to the circle made of ``far``; None if invalid.

        ``far`` must have a vertex on this face's u = 0 generator (:meth:`seam_point`).
        Returns the face and the edges of ``far`` as it uses them, in order.
        """
        f = self.frame(s, e)
        j = self.junction(s, e)
        first, o_first, last, o_last, arc = j.ends[(s, e)]
        for edge, lo, hi in ((first, 0.0, np.pi), (last, np.pi, _TWO_PI)):
            if not _project(edge, f, lo, hi):
                return None
        k = self.tip_distance(s, e)
        tops = []
        for a in far:
            line, u0, u1 = _arc_pcurve(a, f)
            _B.UpdateEdge(a.edge, line, f.surface, _LOC, _TOL)
            tops.append((max(u0, u1), a.edge, TopAbs_FORWARD if u1 < u0 else TopAbs_REVERSED))
        tops.sort(key=lambda x: -x[0])
        seam = _seam(j.tip, f, k, f.v(far[0].centre), far)
        if seam is None:
            return None
        face = TopoDS_Face()
        _B.MakeFace(face, f.surface, _LOC, _TOL)
        wire = TopoDS_Wire()
        _B.MakeWire(wire)
        for edge, orient in ((first, o_first), (arc, TopAbs_FORWARD), (last, o_last), (seam, TopAbs_FORWARD)):
            _B.Add(wire, edge.Oriented(orient))
        for _, edge, orient in tops:
            _B.Add(wire, edge.Oriented(orient))
        _B.Add(wire, seam.Oriented(TopAbs_REVERSED))
        wire.Closed(True)
        _B.Add(face, wire)
        if not BRepCheck_Analyzer(face, True).IsValid():
            return None
        return face, [TopoDS.Edge_s(edge.Oriented(orient)) for _, edge, orient in tops]

    def seam_point(self, s: int, e: int, v: float) -> np.ndarray:
        """(3,) point of the face's seam at axial distance ``v`` from the node at end ``e``."""
        f = self.frame(s, e)
        return f.origin + v * f.axis + f.r * f.x


def _seam(tip: TopoDS_Vertex, f: Frame, k: float, v_top: float, far: list[Arc]) -> TopoDS_Edge | None:
    """The u = 0 line from the tip to the far circle, with its two pcurves; it ends at the far circle's own vertex."""
    target = f.origin + v_top * f.axis + f.r * f.x
    end = None
    for a in far:
        for vx in (TopExp.FirstVertex_s(a.edge), TopExp.LastVertex_s(a.edge)):
            p = BRep_Tool.Pnt_s(vx)
            if np.linalg.norm(np.array([p.X(), p.Y(), p.Z()]) - target) < 1e-6 * f.r:
                end = vx
    if end is None:
        return None
    edge = BRepBuilderAPI_MakeEdge(tip, end).Edge()
    _B.UpdateEdge(
        edge,
        Geom2d_Line(gp_Pnt2d(_TWO_PI, k), gp_Dir2d(0.0, 1.0)),
        Geom2d_Line(gp_Pnt2d(0.0, k), gp_Dir2d(0.0, 1.0)),
        f.surface,
        _LOC,
        _TOL,
    )
    return edge


def _project(edge: TopoDS_Edge, f: Frame, lo: float, hi: float) -> bool:
    """Give ``edge`` its pcurve on ``f``'s cylinder, placed with its middle in [lo, hi]; False if the fit is gross."""
    ad = BRepAdaptor_Curve(edge)
    a, b = ad.FirstParameter(), ad.LastParameter()
    c2 = GeomProjLib.Curve2d_s(BRep_Tool.Curve_s(edge, 0.0, 0.0), a, b, f.surface)
    if c2 is None:
        return False
    mid = c2.Value(0.5 * (a + b)).X()
    shift = _TWO_PI * np.floor((mid - lo) / _TWO_PI)
    if shift:
        c2.Translate(gp_Vec2d(-shift, 0.0))
    if not lo <= c2.Value(0.5 * (a + b)).X() <= hi:
        return False
    _B.UpdateEdge(edge, c2, f.surface, _LOC, _TOL)
    _B.SameParameter(edge, False)
    BRepLib.SameParameter_s(edge, _TOL, False)
    return BRep_Tool.Tolerance_s(edge) <= 1e-4 * f.r
