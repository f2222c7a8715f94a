"""Hubs whose sphere seams run through holes, and whether such a hub reads back from STEP.

A boolean hub's sphere is cut by its struts and by the other spheres of a
merged hub. When the sphere's seam runs through two or more of those holes,
the face's outer wire holds several pieces of the seam. OCCT keeps that face
valid in memory, but its STEP reader can rebuild it as one face per wire and
lose the seam pieces: the re-imported solid is then open
(``BRepCheck_UnorientableShape``), or as a face larger than the sphere
(``BRepCheck_BadOrientationOfSubshape``). Such hubs are written and read back
once in memory, and rebuilt with their poles turned into strut holes when that
fails; hubs with whole seams skip the check. In a merged hub the other
spheres cut large caps, which the strut-based frames do not see:
:func:`material_seam_frame` turns each sphere so that its seam runs through
material in one piece.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np
from OCP.BRep import BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Surface
from OCP.GeomAbs import GeomAbs_Sphere
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SOLID
from OCP.TopExp import TopExp_Explorer
from OCP.TopoDS import TopoDS, TopoDS_Shape
from OCP.TopTools import TopTools_IndexedMapOfShape

from .export import read_step, write_step
from .solids import _FRAMES, best_seam, count, is_valid, volume

_MERIDIAN = np.linspace(-np.pi / 2, np.pi / 2, 49)  # samples of the seam, pole to pole


def seam_edges(face) -> int:
    """How many distinct seam edges (closed on the face) ``face`` has: 1 on a whole sphere or cylinder, 2 or more where its seam is cut."""
    face = TopoDS.Face_s(face)
    edges = TopTools_IndexedMapOfShape()
    ex = TopExp_Explorer(face, TopAbs_EDGE)
    while ex.More():
        edges.Add(ex.Current())
        ex.Next()
    return sum(BRep_Tool.IsClosed_s(TopoDS.Edge_s(edges.FindKey(i)), face) for i in range(1, edges.Extent() + 1))


def seam_broken(shape: TopoDS_Shape) -> bool:
    """True when a sphere face of ``shape`` has its seam cut into two or more edges."""
    faces = TopExp_Explorer(shape, TopAbs_FACE)
    while faces.More():
        face = TopoDS.Face_s(faces.Current())
        if BRepAdaptor_Surface(face).GetType() == GeomAbs_Sphere and seam_edges(face) >= 2:
            return True
        faces.Next()
    return False


def reads_back(shape: TopoDS_Shape, rel_tol: float = 2e-5, pcurves: tuple[bool, ...] = (False, True)) -> bool:
    """True when ``shape`` re-imports from STEP as the same number of valid solids of the same volume, without and with parameter curves.

    Files are written without the faces' parameter curves, and with them
    where the whole lattice does not read back otherwise
    (:func:`~cqcell.cad.export.write_checked_step`), so a hub with a cut
    seam must survive both; ``pcurves`` narrows that to the files asked
    for. Rebuilding the curves moves a hub's volume by a few 1e-6; a face
    rebuilt wrongly moves it by 1e-3 or more.
    """
    v = volume(shape)
    solids = count(shape, TopAbs_SOLID)  # a hub that trim cuts can be two pieces (where two layers meet)
    for with_curves in pcurves:
        fd, path = tempfile.mkstemp(suffix=".step")
        os.close(fd)
        try:
            write_step(shape, path, pcurves=with_curves)
            back = read_step(path)
        finally:
            os.unlink(path)
        if not (count(back, TopAbs_SOLID) == solids and is_valid(back) and abs(volume(back) - v) <= rel_tol * abs(v)):
            return False
    return True


def _depth(points: np.ndarray, spheres: list, stubs: list) -> np.ndarray:
    """(..., ) float: how far each point (..., 3) lies outside every other part of a hub (negative inside one).

    ``spheres`` are (centre, radius), ``stubs`` (m, e, r_m, r_e) truncated cones from m to e.
    """
    out = np.full(points.shape[:-1], np.inf)
    for c, r in spheres:
        out = np.minimum(out, np.linalg.norm(points - np.asarray(c), axis=-1) - r)
    for m, e, rm, re in stubs:
        m, e = np.asarray(m, float), np.asarray(e, float)
        d = e - m
        length2 = float(d @ d)
        if length2 <= 0:
            continue
        t = ((points - m) @ d) / length2
        inside_span = (t > 0) & (t < 1)
        tc = np.clip(t, 0, 1)
        radial = np.linalg.norm(points - (m + tc[..., None] * d), axis=-1) - (rm + tc * (re - rm))
        out = np.minimum(out, np.where(inside_span, radial, np.inf))
    return out


def cut_seam_frame(centre: np.ndarray, radius: float, cuts: list, dirs: np.ndarray, others: list = ()) -> tuple[np.ndarray, np.ndarray]:
    """A frame for a sphere that trim cuts: both poles as far as they go from every cut circle and strut hole.

    A cut plane that passes near the sphere's centre removes most of a
    hemisphere. With the frame chosen from the struts alone, a pole lay 8.5
    degrees from such a plane's circle on three spheres of the plate with a
    bolt pattern, where its two layers meet at the middle of its 6 mm wall,
    and the STEP reader rebuilt those faces with a wire turned over. With
    one pole in the middle of the cap cut away, a sphere at a filleted
    corner of the two-body export, cut by three planes through its centre,
    had its other pole where the two other circles cross, and read back
    open. So each pole is scored by its distance from the nearest cut circle
    (whether it lies on the kept side or not) and from the nearest strut
    axis, and the frame whose worse pole scores best wins; the seam then
    turns as far from the strut holes as it goes. In a merged hub, each
    other sphere cuts a cap as a plane does: a sphere of the two-body export
    cut by one plane had a pole on its neighbour sphere's circle, and read
    back as three faces of the wrong volume.

    Parameters
    ----------
    centre : (3,) float
    radius : float
    cuts : list of (k, 4) float
        The sphere's trim cuts (a cut keeps the union of n . x >= c over its rows).
    dirs : (j, 3) float
        Unit directions of the struts leaving the node.
    others : list of (centre, radius)
        The hub's other spheres.
    """
    centre = np.asarray(centre, float)
    cuts = list(cuts) + [row[None, :] for row in kept_sphere_cuts(centre, radius, others, cuts)]
    removed = []  # the middle of each cut's removed cap, and of each pair's
    for cut in cuts:
        d = -(cut[:, :3] / np.linalg.norm(cut[:, :3], axis=1, keepdims=True)).sum(axis=0)
        removed.append(d)
    removed += [a + b for i, a in enumerate(removed) for b in removed[i + 1 :]]
    axes = np.vstack([_FRAMES[0][::12], *[d[None, :] for d in removed if np.linalg.norm(d) > 1e-9]])
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)

    def pole_score(p: np.ndarray) -> np.ndarray:
        # (a,) for unit directions p (a, 3): the distance, in radii, to the nearest cut circle or strut axis.
        score = np.full(len(p), np.inf)
        pts = centre + radius * p
        for cut in cuts:
            norm = np.linalg.norm(cut[:, :3], axis=1)
            side = (pts @ (cut[:, :3] / norm[:, None]).T - cut[:, 3] / norm) / radius  # (a, rows)
            score = np.minimum(score, np.abs(side.max(axis=1)))
        if len(dirs):
            score = np.minimum(score, np.arccos(np.clip(np.abs(p @ dirs.T), 0.0, 1.0)).min(axis=1))
        return score

    best = axes[int(np.argmax(np.minimum(pole_score(axes), pole_score(-axes))))]
    return best, best_seam(best, dirs, 72)[1]


def kept_sphere_cuts(centre: np.ndarray, radius: float, others: list, cuts: list) -> list[np.ndarray]:
    """(4,) float rows n, c: the part of the sphere outside each other sphere whose circle on it ``cuts`` keep, as n . x >= c."""
    rows = []
    for c2, r2 in others:
        n = centre - np.asarray(c2, float)
        dist = float(np.linalg.norm(n))
        if not abs(radius - r2) < dist < radius + r2:
            continue  # apart, or one inside the other: no circle on this sphere
        # On the sphere |x - centre| = radius, |x - c2|^2 - r2^2 = radius^2 + 2 (x - centre) . n + dist^2 - r2^2.
        row = np.append(n, n @ centre - 0.5 * (radius**2 + dist**2 - r2**2))
        if _circle_kept(centre, radius, row, cuts):
            rows.append(row)
    return rows


def _circle_kept(centre: np.ndarray, radius: float, row: np.ndarray, cuts: list, samples: int = 72) -> bool:
    """True when some of the circle n . x = c on the sphere lies on the side every cut keeps (a cut keeps the union of its rows)."""
    n = row[:3] / np.linalg.norm(row[:3])
    h = (row[3] / np.linalg.norm(row[:3])) - n @ centre  # the circle's plane, this far from the centre along n
    rho = np.sqrt(max(radius**2 - h**2, 0.0))
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    t = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    pts = centre + h * n + rho * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * np.cross(n, u))
    kept = np.ones(samples, bool)
    for cut in cuts:
        kept &= (pts @ cut[:, :3].T >= cut[:, 3]).any(axis=1)
    return bool(kept.any())


def material_seam_frame(centre: np.ndarray, radius: float, others: list, stubs: list) -> tuple[np.ndarray, np.ndarray] | None:
    """A sphere frame whose seam meridian runs through material in one piece, or None.

    Parameters
    ----------
    centre : (3,) float
    radius : float
    others : list of (centre, radius)
        The hub's other spheres.
    stubs : list of (m, e, r_m, r_e)
        The hub's half-struts.

    Returns
    -------
    (axis, seam) or None
        Of the candidate frames whose seam leaves and enters holes at most
        once, the one whose poles lie deepest inside material or a hole.
    """
    axes, xs = _FRAMES
    v = _MERIDIAN
    pts = np.asarray(centre, float) + radius * (np.cos(v)[None, :, None] * xs[:, None, :] + np.sin(v)[None, :, None] * axes[:, None, :])
    depth = _depth(pts, others, stubs)  # (frames, samples)
    solid = depth > 0
    runs = solid[:, 0].astype(int) + np.count_nonzero(solid[:, 1:] & ~solid[:, :-1], axis=1)
    ok = runs == 1
    if not ok.any():
        return None
    # A pole near a hole's rim puts a tiny seam piece or a near-degenerate corner there.
    pole_depth = np.minimum(np.abs(depth[:, 0]), np.abs(depth[:, -1]))
    best = int(np.argmax(np.where(ok, pole_depth, -np.inf)))
    return axes[best], xs[best]
