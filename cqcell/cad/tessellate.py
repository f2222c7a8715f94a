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
    tris, face_ids, body_ids, faces = [], [], [], []
    for b, body in enumerate(bodies):
        body.mesh(tolerance, angular_tolerance)
        for face in body.Faces():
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
            tris.append(t)
            face_ids.append(np.full(len(t), len(faces)))
            body_ids.append(np.full(len(t), b))
            faces.append(face)
    if not tris:
        raise InputError("the part's faces gave no triangles; check the file's units and that it holds surfaces")
    selected = np.array([any(f.isSame(c) for c in chosen) for f in faces]) if selector else None
    return MeshInput(np.concatenate(tris), np.concatenate(face_ids), np.concatenate(body_ids), "brep", faces, selected, bodies, tolerance)
