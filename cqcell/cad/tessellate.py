"""B-rep inputs: read STEP, IGES and BREP files and tessellate them face by face.

Each triangle keeps the index of the CAD face it came from and of its solid,
so that CAD faces can be selected (``--faces``) and each solid becomes a body.
The whole shape is meshed once before faces are read, so neighbouring faces
share their edges' discretisation and weld exactly.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import cadquery as cq
import numpy as np

from ..errors import InputError, ReadError
from ..surface.formats import MeshInput


@dataclass(frozen=True)
class PartFaces:
    """Faces chosen on a part: the part is tessellated whole, so that it is known to be closed, and only these are latticed."""

    part: cq.Shape
    faces: list


def read_brep(path: str | os.PathLike) -> cq.Shape:
    """Read a STEP, IGES or BREP file into one CadQuery shape."""
    path = Path(path)
    suffix = path.suffix.lower()
    try:
        if suffix in (".step", ".stp"):
            shape = cq.importers.importStep(str(path)).val()
        elif suffix in (".iges", ".igs"):
            shape = _read_iges(path)
        else:
            shape = cq.Shape.importBrep(str(path))
    except (ValueError, RuntimeError, OSError) as exc:
        raise ReadError(f"{path}: cannot be read as {suffix[1:].upper()} ({exc}); export the part again") from None
    if shape is None or not shape.Faces():
        raise ReadError(f"{path}: the file holds no faces; export the part's solids or surfaces")
    return shape


def _read_iges(path: Path) -> cq.Shape:
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.IGESControl import IGESControl_Reader

    r = IGESControl_Reader()
    if r.ReadFile(str(path)) != IFSelect_RetDone:
        raise ValueError("the IGES reader failed")
    r.TransferRoots()
    return cq.Shape.cast(r.OneShape())


def _bodies(shape: cq.Shape) -> list[cq.Shape]:
    """Solids, then the shells and faces that belong to no solid."""
    solids = shape.Solids()
    if solids:
        return list(solids)
    shells = shape.Shells()
    return list(shells) if shells else [cq.Compound.makeCompound(shape.Faces())]


def _order_key(shape: cq.Shape, quantum: float) -> tuple:
    """A key that orders faces or bodies by their geometry alone: kind, size, then centre of mass."""
    size = shape.Volume() if shape.ShapeType() == "Solid" else shape.Area()
    c = shape.Center()
    kind = shape.geomType() if shape.ShapeType() == "Face" else shape.ShapeType()
    return (kind, *(round(x / quantum) for x in (size, c.x, c.y, c.z)))


def _in_order(shapes: list[cq.Shape], quantum: float) -> list[cq.Shape]:
    """``shapes`` sorted by geometry, so that two exports of one part are read alike.

    A STEP writer may list a shape's entities in any order (CadQuery's differs per process), and what is built
    from the triangles downstream (samples, partitions, grids) follows their order. Shapes whose keys tie keep
    the file's order.
    """
    return sorted(shapes, key=lambda s: _order_key(s, quantum))


def _corner_ids(t: np.ndarray, quantum: float) -> np.ndarray:
    """(f, 3) int: corners of triangles (f, 3, 3) numbered in lexicographic order of their rounded coordinates."""
    return np.unique(np.round(t.reshape(-1, 3) / quantum), axis=0, return_inverse=True)[1].reshape(-1, 3)


def _angle(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k,) angle at points p (k, 3) between the directions to a and b."""
    u, v = a - p, b - p
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), np.einsum("ij,ij->i", u, v))


def _flip_ties(t: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangles (f, 3, 3) whose cocircular quads take the diagonal at their least corner, and their corner ids (f, 3) likewise.

    A mesher's Delaunay test cannot choose between the diagonals of four cocircular points (a cylinder's or a
    torus's grid cell), so it takes whichever comes first; this rule takes the same one for any input order.
    """
    f = len(t)
    e = ids[:, [0, 1, 1, 2, 2, 0]].reshape(f, 3, 2)
    lo, hi = e.min(axis=2).ravel(), e.max(axis=2).ravel()
    order = np.lexsort((hi, lo))
    same = (lo[order][1:] == lo[order][:-1]) & (hi[order][1:] == hi[order][:-1])
    first, second = order[:-1][same], order[1:][same]
    t1, t2 = first // 3, second // 3
    opp1, opp2 = (first % 3 + 2) % 3, (second % 3 + 2) % 3
    c, d = t[t1, opp1], t[t2, opp2]
    a, b = t[t1, first % 3], t[t1, (first % 3 + 1) % 3]
    tie = np.abs(_angle(c, a, b) + _angle(d, a, b) - np.pi) < 1e-7
    # A triangle in two tied quads (a plane's square grid has none) is left alone.
    count = np.bincount(np.r_[t1[tie], t2[tie]], minlength=f)
    tie &= (count[t1] == 1) & (count[t2] == 1)
    ia, ib = ids[t1, first % 3], ids[t1, (first % 3 + 1) % 3]
    ic, idd = ids[t1, opp1], ids[t2, opp2]
    flip = tie & (np.minimum(ic, idd) < np.minimum(ia, ib))
    t, ids = t.copy(), ids.copy()
    t1, t2 = t1[flip], t2[flip]
    # The quad's boundary runs a, d, b, c: its other diagonal gives (c, a, d) and (d, b, c).
    for x, (pa, pb, pc, pd) in ((t, (a, b, c, d)), (ids, (ia, ib, ic, idd))):
        pa, pb, pc, pd = pa[flip], pb[flip], pc[flip], pd[flip]
        x[t1] = np.stack([pc, pa, pd], axis=1)
        x[t2] = np.stack([pd, pb, pc], axis=1)
    return t, ids


def _canonical_triangles(t: np.ndarray, quantum: float) -> np.ndarray:
    """(f, 3, 3) triangles of one face in an order of their own: ties flipped one way, each starting at its least
    corner (winding kept), sorted by their corners.

    The same face read from two exports has the same points, but its triangles may come in another order and
    its cocircular quads split along the other diagonal.
    """
    t, ids = _flip_ties(t, _corner_ids(t, quantum))
    roll = (np.argmin(ids, axis=1)[:, None] + np.arange(3)) % 3
    rows = np.arange(len(t))[:, None]
    ids, t = ids[rows, roll], t[rows, roll]
    return t[np.lexsort(ids.T[::-1])]


def _collapsed(t: np.ndarray, eps: float) -> np.ndarray:
    """(f,) bool: triangles (f, 3, 3) with two corners within ``eps`` of each other."""
    d = [np.linalg.norm(t[:, i] - t[:, j], axis=1) for i, j in ((0, 1), (1, 2), (2, 0))]
    return np.minimum.reduce(d) <= eps


def tessellate(shapes: list, tolerance: float, angular_tolerance: float = 0.2, selector: str | list | None = None) -> MeshInput:
    """Triangles of CadQuery shapes, with the face and body of each.

    Parameters
    ----------
    shapes : list of cq.Shape
        Solids, shells or faces; each solid (or each shape without solids) is a body.
    tolerance : float
        Linear deflection of the tessellation, model units.
    angular_tolerance : float
        Angular deflection, radians.
    selector : str, list of cq.Face, or None
        The faces to lattice: the faces themselves, or a CadQuery string selector (``">Z"``, ``"%CYLINDER"``, ``"not <Z"``):
        every face is tessellated (so that closed parts stay recognisable),
        and ``selected`` marks the ones it chose.

    Returns
    -------
    MeshInput
        ``source="brep"``; triangles wound to each face's outward normal.
    """
    bodies: list[cq.Shape] = []
    for s in shapes:
        shape = s if isinstance(s, cq.Shape) else cq.Shape.cast(s)
        bodies.extend(_bodies(shape))
    chosen: list = list(selector) if isinstance(selector, (list, tuple)) else []
    if isinstance(selector, str) and selector:
        try:
            chosen = cq.Workplane().add(bodies).faces(selector).vals()
        except Exception as exc:  # noqa: BLE001 - pyparsing and selector errors have no common base
            raise InputError(f"faces selector {selector!r} is not a CadQuery selector ({exc}); try '>Z', '%PLANE' or 'not <Z'") from None
        if not chosen:
            raise InputError(f"faces selector {selector!r} selects no face of the part; try '>Z', '%PLANE' or 'not <Z'")
    quantum = 1e-4 * tolerance
    bodies = _in_order(bodies, quantum)
    tris, face_ids, body_ids, faces = [], [], [], []
    for b, body in enumerate(bodies):
        body.mesh(tolerance, angular_tolerance)
        for face in _in_order(body.Faces(), quantum):
            verts, idx = face.tessellate(tolerance, angular_tolerance)
            if not idx:
                continue
            v = np.array([p.toTuple() for p in verts])
            t = v[np.asarray(idx)]
            # A sphere's or a cone's pole is one point sampled many times: the triangles there have two corners
            # at it. They are the kernel's, not the part's, so they go here rather than being reported as repairs.
            t = t[~_collapsed(t, 1e-6 * tolerance)]
            if not len(t):
                continue
            tris.append(_canonical_triangles(t, quantum))
            face_ids.append(np.full(len(t), len(faces)))
            body_ids.append(np.full(len(t), b))
            faces.append(face)
    if not tris:
        raise InputError("the part's faces gave no triangles; check the file's units and that it holds surfaces")
    selected = np.array([any(f.isSame(c) for c in chosen) for f in faces]) if selector else None
    return MeshInput(np.concatenate(tris), np.concatenate(face_ids), np.concatenate(body_ids), "brep", faces, selected, bodies, tolerance)
