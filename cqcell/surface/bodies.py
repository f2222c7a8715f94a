"""From a triangle soup to repaired bodies, each wound towards the side its layer grows.

A body is a connected piece of the welded, repaired surface (or, for B-rep
input, one solid). A closed body is a part: its layer goes into the material
unless ``side="out"``. An open body is a surface: its layer follows the file's
normals, or goes against them with ``flip``. Each body's faces are wound so
that their right-hand-rule normals point to the layer's side; every stage
downstream then offsets along the normals.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..config import Side
from ..errors import InputError
from .formats import MeshInput
from .read import weld
from .repair import RepairReport, repair
from .topology import Surface, edge_table, face_normals


@dataclass(eq=False)
class Body:
    """One body of the input, ready for the mesh stage.

    Attributes
    ----------
    index : int
        Position among the bodies of the input, largest area first.
    surface : Surface
        Wound so that the layer grows along its normals (``side`` is +1).
    closed : bool
        Whether the body (before any face selection) is a closed part.
    rule : str
        The side rule that applied, in words, for the report and the console.
    face_ids : (f,) int or None
        CAD face of each triangle (B-rep input).
    volume : float
        Enclosed volume of a closed body (0 for an open one).
    brep : object or None
        The CAD solid (``cq.Solid``) the body was tessellated from, when the
        body is all of that closed solid: a lightened part keeps its faces.
    """

    index: int
    surface: Surface
    closed: bool
    rule: str
    face_ids: np.ndarray | None = None
    volume: float = 0.0
    brep: object | None = None


def _components(faces: np.ndarray) -> np.ndarray:
    """(f,) int: connected piece of each face, joined across shared edges."""
    _, face_edges, _ = edge_table(faces)
    f = len(faces)
    fid = np.repeat(np.arange(f), 3)
    flat = face_edges.ravel()
    order = np.argsort(flat, kind="stable")
    fl, fi = flat[order], fid[order]
    same = np.flatnonzero(fl[1:] == fl[:-1])
    g = coo_matrix((np.ones(len(same)), (fi[same], fi[same + 1])), shape=(f, f))
    return connected_components(g, directed=False)[1]


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Volume enclosed by a closed triangle surface; negative when it is wound inwards."""
    p = vertices[faces]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def split_bodies(
    inp: MeshInput,
    weld_tolerance: float = 1e-7,
    side: Side | str = Side.AUTO,
    flip: bool = False,
    min_area: float = 0.0,
    select: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> tuple[list[Body], RepairReport]:
    """Weld, repair and split an input into bodies wound to their layer's side.

    Parameters
    ----------
    inp : MeshInput
    weld_tolerance : float
        Relative to the bounding-box diagonal.
    side : Side
        ``auto`` (closed parts: in), ``in`` or ``out``; open bodies follow their normals.
    flip : bool
        Offset open bodies against their normals.
    min_area : float
        Pieces of smaller area (loose fragments, specks of a scan) are dropped and counted.
    select : callable or None
        ``select(normals (f, 3), face_ids (f,) or None) -> (f,) bool``: the faces to keep,
        judged on outward normals for closed bodies.

    Returns
    -------
    bodies : list of Body
        Largest area first.
    report : RepairReport
        Every fix, counted.
    """
    side = Side(side)
    tris = np.asarray(inp.triangles, dtype=np.float64)
    groups = np.zeros(len(tris), np.int64) if inp.body_ids is None else np.asarray(inp.body_ids)
    report = RepairReport()
    pieces = []  # (vertices, faces, face_ids or None, CAD solid or None)
    for g in np.unique(groups):
        sel = np.flatnonzero(groups == g)
        vertices, faces, _ = weld(tris[sel], weld_tolerance)
        exact = len(np.unique(tris[sel].reshape(-1, 3), axis=0))
        vertices, faces, rep, kept = repair(vertices, faces)
        report = report.plus(**(rep.__dict__ | {"welded_vertices": max(0, exact - len(np.unique(vertices, axis=0)))}))
        fids = None if inp.face_ids is None else np.asarray(inp.face_ids)[sel][kept]
        if _no_shared_edges(faces) and len(faces) > 1:
            raise InputError(
                f"no two of the {len(faces):,} triangles share an edge: the file is a triangle soup with nothing to weld; "
                "export the surface with shared vertices (or raise --weld-tolerance if its corners nearly meet)"
            )
        label = _components(faces)
        solid = _solid(inp, int(g)) if label.max() == 0 else None
        for c in range(label.max() + 1):
            keep = label == c
            pieces.append((vertices, faces[keep], None if fids is None else fids[keep], solid))
    bodies, dropped, dropped_tris, largest = [], 0, 0, 0.0
    for vertices, faces, fids, solid in pieces:
        _, areas = face_normals(vertices, faces)
        largest = max(largest, float(areas.sum()))
        if areas.sum() < min_area:
            dropped += 1
            dropped_tris += len(faces)
            continue
        found = _oriented(vertices, faces, fids, side, flip, select)
        if solid is not None and select is None and len(found) == 1 and found[0].closed:
            found[0].brep = solid
        bodies.extend(found)
    report = report.plus(dropped_fragments=dropped, dropped_triangles=dropped_tris)
    if not bodies:
        if select is not None and largest >= min_area:
            raise InputError("no face of the input lies in the --faces selection, or the selected region is smaller than one cell")
        raise InputError(
            f"the surface (largest piece of area {largest:.4g}) is smaller than one cell of side {np.sqrt(min_area):g}; "
            f"use a --cell-size below {np.sqrt(largest):.3g}"
        )
    bodies.sort(key=lambda b: -b.surface.area)
    for k, b in enumerate(bodies):
        b.index = k
    return bodies, report


def _solid(inp: MeshInput, g: int):
    """The CAD solid of body id ``g`` of a B-rep input, or None (a shell, a mesh input)."""
    if inp.solids is None:
        return None
    shape = inp.solids[g]
    return shape if shape.ShapeType() == "Solid" else None


def _no_shared_edges(faces: np.ndarray) -> bool:
    _, _, counts = edge_table(faces)
    return not np.any(counts >= 2)


def _oriented(vertices, faces, fids, side: Side, flip: bool, select) -> list[Body]:
    """The body wound to its layer's side, cut to the selected faces (which may split it)."""
    _, _, counts = edge_table(faces)
    closed = not np.any(counts == 1)
    volume = 0.0
    if closed:
        volume = signed_volume(vertices, faces)
        if volume < 0:  # wound inwards: make the normals point out of the material
            faces, volume = faces[:, ::-1], -volume
        inward = side is not Side.OUT
        rule = "closed part: layer inside the material" + (" (default)" if side is Side.AUTO else " (--side in)")
        if not inward:
            rule = "closed part: layer outside the material (--side out)"
    else:
        inward = flip
        rule = "open surface: layer against the file's normals (--flip)" if flip else "open surface: layer along the file's normals"
    if select is not None:
        normals, _ = face_normals(vertices, faces)
        keep = np.asarray(select(normals, fids), dtype=bool)
        faces, fids = faces[keep], None if fids is None else fids[keep]
        if len(faces) == 0:
            return []
    if inward:
        faces = faces[:, ::-1]
    out = []
    label = _components(faces) if select is not None else np.zeros(len(faces), np.int64)
    for c in range(label.max() + 1):
        part = np.flatnonzero(label == c)
        used, local = np.unique(faces[part], return_inverse=True)
        surf = Surface(vertices[used], local.reshape(-1, 3))
        out.append(Body(0, surf, closed, rule, None if fids is None else fids[part], volume))
    return out


def normal_cone(spec: str) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Parse ``normal:X,Y,Z:DEG``: faces whose outward normal is within DEG degrees of (X, Y, Z).

    Parameters
    ----------
    spec : str

    Returns
    -------
    callable
        ``select(normals (f, 3), face_ids) -> (f,) bool``.
    """
    try:
        kind, axis, angle = spec.split(":")
        direction = np.array([float(x) for x in axis.split(",")], dtype=np.float64)
        deg = float(angle)
        if kind.strip().lower() != "normal" or direction.shape != (3,):
            raise ValueError
    except ValueError:
        raise InputError(
            f"--faces {spec!r}: on a mesh, write normal:X,Y,Z:DEG (e.g. normal:0,0,1:30 for the faces within 30 degrees of +Z)"
        ) from None
    norm = float(np.linalg.norm(direction))
    if not norm > 0 or not 0 < deg <= 180:
        raise InputError(f"--faces {spec!r}: the direction must be non-zero and the angle in (0, 180] degrees")
    direction /= norm
    cos = np.cos(np.radians(deg))
    return lambda normals, _ids: normals @ direction >= cos - 1e-12
