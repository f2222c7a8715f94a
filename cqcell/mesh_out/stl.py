"""Watertight triangle mesh of the lattice, verified before it is written.

OCCT's tessellation of fused lattices has open edges, so the printable mesh
is built apart from the B-rep, from the same struts (polygonal prisms scaled
to the cylinder's cross-section area) and node spheres. It is stitched node
by node (:mod:`cqcell.mesh_out.stitch`), with manifold3d unions only where
hubs need a boolean; one manifold3d batch union of everything is the
fallback. The result is checked by the invariants a slicer relies on before
any file is written.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import manifold3d as m3
import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import ExportError
from ..geometry import corner_cosines, cross_rows, faces_touching, flip_flat_corners, gather, row_norms
from ..truss.hubs import HubLayout
from .stitch import StitchError, node_ball, polygon_scale, stitched_lattice, strut_frames, trimmed_manifold
from .three_mf import write_3mf
from .twins import float32_twins, separate_twins

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MeshCheck:
    watertight: bool
    winding_consistent: bool
    bodies: int
    volume: float
    degenerate: int
    open_edges: int
    overused_edges: int
    cavities: int = 0
    expected_bodies: int = 1

    @property
    def ok(self) -> bool:
        return (
            self.watertight and self.winding_consistent and self.bodies == self.expected_bodies and self.volume > 0 and self.degenerate == 0
        )

    def as_dict(self) -> dict:
        return dict(self.__dict__, ok=self.ok)


def lattice_mesh(
    nodes: np.ndarray,
    struts: np.ndarray,
    radii_ends: np.ndarray,
    layout: HubLayout,
    with_nodes: bool,
    segments: int = 24,
    bodies: int = 1,
    engine=None,
    trim=None,
) -> tuple[trimesh.Trimesh, dict]:
    """The checked, float32-safe lattice mesh: stitched, or one batch union if stitching fails its checks.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    layout : HubLayout
    with_nodes : bool
    segments : int
    bodies : int
        Connected pieces the lattice has (one per input body, as a rule): the mesh must have as many shells.
    engine : cqcell.engine.Engine or None
        Where the hub unions run (:func:`stitched_lattice`).
    trim : cqcell.truss.trim.TrimPlan or None
        Cuts at the cells' envelope (``--trim``).

    Returns
    -------
    mesh : trimesh.Trimesh
    info : dict
        ``method`` ("stitched" or "batch union"), ``check`` (MeshCheck) and the stitch counts.
    """
    length = float(np.median(layout.length))
    overlapping = 0
    try:
        v, f, info = stitched_lattice(nodes, struts, radii_ends, layout, with_nodes, segments, engine, trim)
        # Needles and caps come only from the boolean unions; hulls and tubes are built without them.
        v, f = _float32_safe(v, f, length, np.arange(len(f)) >= info.pop("first_union_face"))
        counts = {"method": "stitched"} | info
        mesh, info = _finished(trimesh.Trimesh(v, f, process=False), bodies, length, trim is not None, dict(counts))
        if info["check"].degenerate:
            # Hulls of squeezed cells can hold needles too: search the whole mesh once.
            v, f = _float32_safe(v, f, length)
            mesh, info = _finished(trimesh.Trimesh(v, f, process=False), bodies, length, trim is not None, dict(counts))
        if info["check"].ok:
            return mesh, info
        reason, overlapping = f"its check failed ({info['check'].as_dict()})", info["struts_overlapping_a_neighbour"]
    except StitchError as exc:
        reason, overlapping = str(exc), exc.overlapping
    log.warning("the stitched lattice mesh was not used: %s; uniting all struts in one batch instead", reason)
    man = lattice_manifold(nodes, struts, radii_ends, layout.R if with_nodes else None, segments, trim)
    info = {"method": "batch union", "stitch_failure": reason, "struts_overlapping_a_neighbour": overlapping}
    return _finished(clean_mesh(man, length), bodies, length, trim is not None, info)


#: Shells enclosing less than this many strut lengths cubed, of either sign, are crumbs of the union, not material.
CRUMB = 1e-9
#: A shell beyond the lattice's pieces, enclosing less than this many strut lengths cubed, is a loose piece of a trim.
LOOSE = 1e-3


def without_strays(
    mesh: trimesh.Trimesh, check: MeshCheck, bodies: int, length: float, trimmed: bool
) -> tuple[trimesh.Trimesh, MeshCheck, int, int]:
    """The mesh without crumbs and, when ``trimmed``, without loose pieces (:func:`stray_shells`); checked again; and how many of each went."""
    if check.bodies <= bodies and not check.cavities:
        return mesh, check, 0, 0
    check, stats = shell_check(mesh, bodies)
    drop, check, crumbs, loose = stray_shells(check, stats, bodies, length, trimmed)
    if drop.any():
        mesh = _without_shells(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64), stats.face_shell, drop)
    return mesh, check, crumbs, loose


def stray_shells(check: MeshCheck, stats: ShellStats, bodies: int, length: float, trimmed: bool) -> tuple[np.ndarray, MeshCheck, int, int]:
    """The crumbs and, when ``trimmed``, the loose pieces among a mesh's shells: (s,) bool, the check without them, and how many of each.

    Crumbs are shells of no volume (:data:`CRUMB`, either sign): manifold3d
    leaves them where trimmed pieces meet at a node's centre, on the revolved
    vase two of 0.003 across enclosing 3e-12 and -8e-17, which counted as a
    second body and a void and made the trimmed lattice fail its check.

    Loose pieces are outward shells beyond the ``bodies`` largest, each under
    :data:`LOOSE`. Untrimmed, the mesh has one shell per piece of the
    lattice, but a trim cut can part a sliver of a strut or sphere from both
    its hubs: on fcc cells beside a hole of a filleted block, a piece 0.17
    across enclosing 5.7e-4 (a thirtieth of a strut) made a second body, and
    the run fell back to the untrimmed lattice. Such a piece would print
    loose, so it goes, if the mesh then passes its check.

    ``check`` and ``stats`` are :func:`shell_check`'s; the shells are looked
    at only when it counts more bodies or voids than expected.
    """
    drop = np.zeros(len(stats.faces), dtype=bool)
    if check.bodies <= bodies and not check.cavities:
        return drop, check, 0, 0
    enclosed = stats.volume
    present = stats.faces > 0
    crumb = present & (np.abs(enclosed) < CRUMB * length**3)
    crumbs = int(np.count_nonzero(crumb))
    if crumbs:
        log.info("left out %d shell(s) of the union that enclose no volume", crumbs)
        drop |= crumb
        check = stats.check(bodies, drop)
    if not trimmed or check.bodies <= bodies:
        return drop, check, crumbs, 0
    outward = np.flatnonzero(present & ~crumb & (enclosed > 0))
    extra = outward[np.argsort(-enclosed[outward])][bodies:]
    if not len(extra) or enclosed[extra].max() >= LOOSE * length**3:
        return drop, check, crumbs, 0
    with_loose = drop.copy()
    with_loose[extra] = True
    again = stats.check(bodies, with_loose)
    if not again.ok:
        return drop, check, crumbs, 0
    log.info("left out %d loose piece(s) that the trim cuts parted from the lattice", len(extra))
    return with_loose, again, crumbs, len(extra)


def _finished(mesh: trimesh.Trimesh, bodies: int, length: float, trimmed: bool, info: dict) -> tuple[trimesh.Trimesh, dict]:
    """The mesh without its crumbs, loose pieces (:func:`stray_shells`) and cavity shells (voids the lattice encloses).

    All three are whole shells, so one check of the mesh counts them, and the
    check of what is left follows from it; the mesh is rebuilt once. ``info``
    gains ``check``, the counts and the largest filled void's extent.
    """
    check, stats = shell_check(mesh, bodies)
    drop, check, info["crumbs_removed"], info["loose_removed"] = stray_shells(check, stats, bodies, length, trimmed)
    info |= {"check": check, "cavities_filled": 0}
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if check.ok and check.cavities:
        voids = (stats.faces > 0) & ~drop & (stats.volume <= 0)
        again = stats.check(bodies, drop | voids)
        if again.ok and not again.cavities:
            largest = _largest_extent(v, f, stats.face_shell, voids)
            info |= {"check": again, "cavities_filled": check.cavities, "largest_cavity": largest}
            return _without_shells(v, f, stats.face_shell, drop | voids), info
    return (_without_shells(v, f, stats.face_shell, drop) if drop.any() else mesh), info


def _largest_extent(v: np.ndarray, f: np.ndarray, shell: np.ndarray, which: np.ndarray) -> float:
    """The largest bounding-box side among the shells ``which`` ((s,) bool) of the faces ``f`` (shell per face ``shell``); 0 for none."""
    sel = np.flatnonzero(which[shell])
    if not len(sel):
        return 0.0
    # Each shell's extent from its faces' corner boxes, in one pass (a pass over all faces per shell took seconds).
    corners = v[f[sel]]  # (k, 3, 3)
    order = np.argsort(shell[sel], kind="stable")
    by_shell = shell[sel][order]
    starts = np.flatnonzero(np.r_[True, by_shell[1:] != by_shell[:-1]])
    extent = np.maximum.reduceat(corners.max(axis=1)[order], starts) - np.minimum.reduceat(corners.min(axis=1)[order], starts)
    return float(extent.max())


def _shells(v: np.ndarray, f: np.ndarray, chunk: int = 1 << 20, per_vertex: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The shell (connected piece) of each face (f,) int (``per_vertex``: of each vertex (v,) int), and each face's signed volume term (f,) float.

    Two edges per face connect its corners; the volume terms are summed a
    chunk at a time, so that no array of three corners per face is held.
    """
    a = np.concatenate([f[:, 0], f[:, 1]])
    b = np.concatenate([f[:, 1], f[:, 2]])
    graph = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(len(v), len(v)))
    del a, b
    _, label = connected_components(graph, directed=False)
    del graph
    signed = np.empty(len(f))
    for s in range(0, len(f), chunk):
        p0, p1, p2 = (gather(v, f[s : s + chunk, k]) for k in range(3))
        signed[s : s + chunk] = np.einsum("ij,ij->i", p0, cross_rows(p1, p2)) / 6.0
    return (label if per_vertex else label[f[:, 0]]), signed


def without_cavity_shells(mesh: trimesh.Trimesh, max_volume: float = np.inf) -> tuple[trimesh.Trimesh, float, int]:
    """The mesh without the shells wound inwards (negative volume), the largest extent among them, and their count.

    Such a shell bounds a void inside the solid; leaving it out makes the
    void solid. With ``max_volume``, only voids smaller than that go.
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    shell, signed = _shells(v, f)
    enclosed = np.bincount(shell, weights=signed, minlength=len(v))
    inward = (enclosed < 0) & (-enclosed < max_volume)
    return _without_shells(v, f, shell, inward), _largest_extent(v, f, shell, inward), int(np.count_nonzero(inward))


def cavity_floors(mesh: trimesh.Trimesh) -> np.ndarray:
    """(k, 3) float: the lowest vertex (least z) of each shell wound inwards: one per void the mesh encloses."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    shell, signed = _shells(v, f)
    enclosed = np.bincount(shell, weights=signed, minlength=len(v))
    sel = np.flatnonzero(enclosed[shell] < 0)
    if not len(sel):
        return np.zeros((0, 3))
    corner = f[sel, np.argmin(v[f[sel], 2], axis=1)]  # each face's lowest corner
    order = np.lexsort((v[corner, 2], shell[sel]))  # by shell, lowest first
    first = np.r_[True, shell[sel][order][1:] != shell[sel][order][:-1]]
    return v[corner[order][first]]


def _without_shells(v: np.ndarray, f: np.ndarray, shell: np.ndarray, drop: np.ndarray) -> trimesh.Trimesh:
    """The mesh of the faces (f, 3) whose shell (``shell``, (f,) int, from :func:`_shells`) is not in ``drop`` (bool, by shell), without unused vertices."""
    keep = f[~drop[shell]]
    mark = np.zeros(len(v), dtype=bool)
    mark[keep.ravel()] = True
    used = np.flatnonzero(mark)  # as np.unique(keep) gives them, without sorting every corner
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return trimesh.Trimesh(v[used], remap[keep], process=False)


def lattice_manifold(
    nodes: np.ndarray,
    struts: np.ndarray,
    radii_ends: np.ndarray,
    node_radius: np.ndarray | None,
    segments: int = 24,
    trim=None,
) -> m3.Manifold:
    """Union of strut prisms and node spheres, each cut by its trim cuts first (``trim``: a TrimPlan or None).

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    node_radius : (n,) float or None
        Sphere radius per node; no spheres when None.
    segments : int
        Sides of each strut's polygon.
    """
    k = polygon_scale(segments)
    p, q = nodes[struts[:, 0]], nodes[struts[:, 1]]
    d = q - p
    h = np.linalg.norm(d, axis=1)
    R = strut_frames(d / h[:, None])
    parts = []
    unit = {}
    for i in range(len(struts)):
        r0, r1 = radii_ends[i] * k
        key = (round(float(r0 / r1), 12), segments)
        base = unit.get(key)
        if base is None:
            base = m3.Manifold.cylinder(1.0, 1.0, float(r1 / r0), segments)
            unit[key] = base
        M = np.column_stack([R[i] @ np.diag([r0, r0, h[i]]), p[i]])
        piece = base.transform(M)
        if trim is not None and trim.strut_cuts[i]:
            piece = trimmed_manifold(piece, trim.strut_cuts[i], 0.5 * (p[i] + q[i]), float(h[i] + 2 * max(r0, r1)))
        parts.append(piece)
    if node_radius is not None:
        for v in np.unique(struts).tolist():
            parts.append(node_ball(nodes[v], float(node_radius[v]), trim.node_cuts[v] if trim is not None else [], segments))
    return m3.Manifold.batch_boolean(parts, m3.OpType.Add)


def collapse_short_edges(
    vertices: np.ndarray,
    faces: np.ndarray,
    tol: float,
    region: np.ndarray | None = None,
    spread: bool = True,
    fixed: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    """Collapse edges shorter than ``tol`` where the link condition keeps the mesh manifold.

    STL stores float32 coordinates: two vertices 1e-7 apart become one and
    their triangle degenerates. Unions of nearly tangent primitives leave such
    edges; collapsing them to their midpoint removes the two triangles on the
    edge and keeps every other edge used twice.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (f, 3) int
    tol : float
    region : (f,) bool or None
        The only faces that can hold a short edge to begin with (None: all).
    spread : bool
        Look again at the faces around moved vertices; False: one round, in ``region`` only.
    fixed : (n,) bool or None
        Vertices that keep their place: an edge from one of them collapses
        onto it, an edge between two of them stays. None: every edge
        collapses to its midpoint.

    Returns
    -------
    vertices : (n, 3) float
    faces : (g, 3) int
    collapsed : int
    region : (g,) bool
        ``region`` for the faces that are left.
    """
    v = vertices.copy()
    f = faces.copy()
    region = np.ones(len(f), dtype=bool) if region is None else np.asarray(region, dtype=bool).copy()
    total = 0
    cand = np.flatnonzero(region)  # faces that may hold a short edge: the region, then those around moved vertices
    for _ in range(10):
        fc = f[cand]
        corner = [gather(v, fc[:, j]) for j in range(3)]
        side = np.sqrt(np.stack([np.einsum("ij,ij->i", d, d) for d in (corner[(j + 1) % 3] - corner[j] for j in range(3))], axis=1))
        local, k = np.nonzero(side < tol)
        if len(local) == 0:
            break
        fi = cand[local]
        e, first = np.unique(np.sort(np.stack([f[fi, k], f[fi, (k + 1) % 3]], 1), axis=1), axis=0, return_index=True)
        length = side[local, k][first]  # read where it was computed: no side array over every face
        short = e
        vf: dict[int, set[int]] = {}
        touched = set(short.ravel().tolist())
        near = np.flatnonzero(faces_touching(f, np.fromiter(touched, dtype=np.int64), len(v)))
        ring = np.unique(f[near])
        for g in np.flatnonzero(faces_touching(f, ring, len(v))).tolist():
            for x in f[g].tolist():
                vf.setdefault(x, set()).add(g)
        alive = np.ones(len(f), dtype=bool)
        locked: set[int] = set()
        moved: list[int] = []
        done = 0
        deferred: list[int] = []  # ends of short edges beside a collapse of this round: looked at again in the next
        for a, b in short[np.argsort(length)].tolist():
            if a in locked or b in locked:
                deferred.extend((a, b))
                continue
            if fixed is not None:
                if fixed[a] and fixed[b]:
                    continue
                if fixed[b]:
                    a, b = b, a  # b goes into a, which stays where it is
            shared = vf[a] & vf[b]
            if len(shared) != 2:
                continue
            na = {x for fi in vf[a] for x in f[fi].tolist()} - {a}
            nb = {x for fi in vf[b] for x in f[fi].tolist()} - {b}
            opposite = {x for fi in shared for x in f[fi].tolist()} - {a, b}
            if na & nb != opposite:
                continue  # collapsing would pinch the surface
            for fi in shared:
                alive[fi] = False
            for fi in vf[b] - shared:
                f[fi][f[fi] == b] = a
            if fixed is None or not fixed[a]:
                v[a] = 0.5 * (v[a] + v[b])
            locked.update(na | nb | {a, b})
            moved.append(a)
            done += 1
        f = f[alive]
        region = region[alive]
        total += done
        if done == 0:
            break
        if not spread:
            break
        cand = np.flatnonzero(faces_touching(f, np.asarray(moved + deferred, dtype=np.int64), len(v)))
    used = np.flatnonzero(np.bincount(f.ravel(), minlength=len(v)))
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return v[used], remap[f], total, region


def flip_caps(
    vertices: np.ndarray, faces: np.ndarray, max_angle: float = 179.0, region: np.ndarray | None = None
) -> tuple[np.ndarray, int]:
    """Flip the long edge of *cap* triangles (one corner near 180 degrees) with their neighbour.

    A cap has no short edge, so edge collapse leaves it; its normal is
    ill-conditioned in float32 and STL checkers "fix" it.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (f, 3) int
        Consistently wound.
    max_angle : float
        Corners above this many degrees make a cap.
    region : (f,) bool or None
        The only faces that can be caps to begin with (None: all).

    Returns
    -------
    faces : (f, 3) int
    flipped : int
    """
    return flip_flat_corners(vertices, faces, max_angle, passes=8, candidates=None if region is None else np.flatnonzero(region))


#: Longest edge of a triangle flat in float32 that :func:`without_flat_faces` collapses, as a fraction of the strut length.
FLAT_EDGE = 0.15


def flat_faces(vertices: np.ndarray, faces: np.ndarray, chunk: int = 1 << 20) -> np.ndarray:
    """(f,) bool: the faces whose float32 corners have no area, as an STL stores them."""
    v32 = np.asarray(vertices, dtype=np.float32).astype(np.float64)
    out = np.zeros(len(faces), dtype=bool)
    for s in range(0, len(faces), chunk):
        q0, q1, q2 = (gather(v32, faces[s : s + chunk, k]) for k in range(3))
        out[s : s + chunk] = row_norms(cross_rows(q1 - q0, q2 - q0)) <= 0.0
    return out


def without_flat_faces(
    vertices: np.ndarray, faces: np.ndarray, max_edge: float, region: np.ndarray | None = None, rounds: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """Collapse the shortest edge of each triangle that is flat in float32, up to ``max_edge`` long.

    Such a triangle is left where a chain of caps lies along a crease of
    trimmed pieces (two cut planes meeting): each cap's neighbour across its
    long edge is a cap too, so no flip helps. Its corners lie on one line,
    so moving one onto its neighbour along that line keeps the surface's
    shape, as long as the ends of the line stay where they are; the link
    condition keeps it manifold. Flips follow each round.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (f, 3) int
    max_edge : float
    region : (f,) bool or None
        The only faces that can be flat to begin with (None: all). Later
        rounds, which only run when the first found some, search them all.
    rounds : int

    Returns
    -------
    vertices : (n', 3) float
    faces : (f', 3) int
    """
    v, f = vertices, faces
    for _ in range(rounds):
        if region is None:
            flat = flat_faces(v, f)
        else:
            flat = np.zeros(len(f), dtype=bool)
            flat[region] = flat_faces(v, f[region])
            region = None
        if not flat.any():
            break
        # Only the corner between the other two moves, onto its nearer neighbour: the ends of the line stay.
        middle = f[flat][np.arange(np.count_nonzero(flat)), np.argmin(corner_cosines(v, f[flat]), axis=1)]
        fixed = np.ones(len(v), dtype=bool)
        fixed[middle] = False
        v, f, done, flat = collapse_short_edges(v, f, max_edge, flat, spread=False, fixed=fixed)
        f, flipped = flip_caps(v, f, region=flat)
        if done == 0 and flipped == 0:
            break
    return v, f


def clean_mesh(man: m3.Manifold, length: float) -> trimesh.Trimesh:
    """The union as a float64 trimesh whose vertices all survive float32 (STL) rounding."""
    mesh = to_trimesh(man)
    v, f = _float32_safe(np.asarray(mesh.vertices), np.asarray(mesh.faces), length)
    return trimesh.Trimesh(v, f, process=False)


def _float32_safe(v: np.ndarray, f: np.ndarray, length: float, region: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Collapse needles (edges under 1e-4 of the strut length), flip caps, part float32 twins (:mod:`.twins`).

    Afterwards no facet's float32 normal is ill-conditioned, and no two vertices share a float32 position.

    ``region`` (f,) bool limits the search to the faces that can have them.
    """
    v, f, _, region = collapse_short_edges(v, f, 1e-4 * length, region)
    f, _ = flip_caps(v, f, region=region)
    v, f = without_flat_faces(v, f, FLAT_EDGE * length, region)
    v, moved = separate_twins(v, f, length)
    if moved:
        log.info("moved %d vertex copies apart that float32 would have joined (sheets of the union that touch)", moved)
    return v, f


def to_trimesh(man: m3.Manifold) -> trimesh.Trimesh:
    mesh = man.to_mesh64()
    return trimesh.Trimesh(
        np.asarray(mesh.vert_properties)[:, :3].astype(np.float64), np.asarray(mesh.tri_verts, dtype=np.int64), process=False
    )


def _runs(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each run of equal values starts in ``keys`` (k,) int, sorted in place, and its length (sort-based; hashing is slower here)."""
    keys.sort()
    starts = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1], True])
    return starts[:-1], np.diff(starts)


def check_mesh(mesh: trimesh.Trimesh, expected_bodies: int = 1) -> MeshCheck:
    """Edge use, winding, bodies, volume and degenerate faces of a triangle mesh (:func:`shell_check`)."""
    return shell_check(mesh, expected_bodies)[0]


@dataclass
class ShellStats:
    """What :func:`check_mesh` counts, per shell, so that the check of the mesh less some shells needs no second pass.

    A shell is a connected piece of the mesh as a reader of the file sees it
    (vertices of equal float32 coordinates joined): every edge, and so every
    open, overused or twice-directed edge, lies in one shell.

    Attributes
    ----------
    face_shell : (f,) int
        The shell of each face.
    volume : (s,) float
        Signed volume each shell encloses (negative: wound inwards, a void).
    faces, open_edges, overused_edges, twice_directed, degenerate : (s,) int
    """

    face_shell: np.ndarray
    volume: np.ndarray
    faces: np.ndarray
    open_edges: np.ndarray
    overused_edges: np.ndarray
    twice_directed: np.ndarray
    degenerate: np.ndarray

    def check(self, expected_bodies: int, drop: np.ndarray | None = None) -> MeshCheck:
        """The check of the mesh without the shells ``drop`` ((s,) bool, None: none)."""
        keep = (self.faces > 0) if drop is None else (self.faces > 0) & ~drop
        open_edges, overused = int(self.open_edges[keep].sum()), int(self.overused_edges[keep].sum())
        bodies = int(np.count_nonzero(self.volume[keep] > 0))
        return MeshCheck(
            watertight=open_edges == 0 and overused == 0 and bool(keep.any()),
            winding_consistent=not self.twice_directed[keep].any(),
            bodies=bodies,
            volume=float(self.volume[keep].sum()),
            degenerate=int(self.degenerate[keep].sum()),
            cavities=int(np.count_nonzero(keep)) - bodies,
            open_edges=open_edges,
            overused_edges=overused,
            expected_bodies=expected_bodies,
        )


def shell_check(mesh: trimesh.Trimesh, expected_bodies: int = 1) -> tuple[MeshCheck, ShellStats]:
    """Edge use, winding, bodies, volume and degenerate faces of a triangle mesh, and the same per shell.

    Edges are counted as a reader of the file sees them, with vertices of
    equal float32 coordinates joined. Written with sorted integer edge keys
    so that it stays linear-time at millions of triangles. Winding is consistent when no directed edge
    occurs twice (two neighbours traversing their edge the same way). Degenerate faces are counted after
    rounding to float32, as an STL stores them. A shell wound inwards (negative volume) bounds a void
    enclosed by the solid: a cavity, not a body.
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    nv = len(v)
    rep = float32_twins(v)
    if (rep != np.arange(nv)).any():
        f = rep[f]  # the file's topology: a reader joins vertices with equal float32 coordinates
    vertex_shell, signed = _shells(v, f, per_vertex=True)
    face_shell = vertex_shell[f[:, 0]] if len(f) else np.zeros(0, np.int64)
    ns = int(vertex_shell.max()) + 1 if nv else 0
    # Edge keys are built and sorted in place, one at a time: at millions of triangles each is 24 bytes a face.
    # A key's smaller vertex (key // nv) gives its shell.
    a, b = f.ravel(), np.roll(f, -1, axis=1).ravel()
    key = np.minimum(a, b) * nv
    key += np.maximum(a, b)
    first, counts = _runs(key)
    edge_shell = vertex_shell[key[first] // nv]
    open_edges = np.bincount(edge_shell[counts == 1], minlength=ns)
    overused = np.bincount(edge_shell[counts > 2], minlength=ns)
    del first, counts, edge_shell
    np.multiply(a, nv, out=key)
    key += b
    del b
    first, counts = _runs(key)
    twice = np.bincount(vertex_shell[key[first[counts > 1]] // nv], minlength=ns)
    del key, first, counts
    stats = ShellStats(
        face_shell=face_shell,
        volume=np.bincount(face_shell, weights=signed, minlength=ns),
        faces=np.bincount(face_shell, minlength=ns),
        open_edges=open_edges,
        overused_edges=overused,
        twice_directed=twice,
        degenerate=np.bincount(face_shell[flat_faces(v, f)], minlength=ns),
    )
    return stats.check(expected_bodies), stats


def _reader_normals(tri: np.ndarray) -> np.ndarray:
    """(f, 3) float32 unit normals of float32 triangles (f, 3, 3), rounded as admesh computes them.

    For a well-shaped facet every rounding gives the same normal. For a needle
    whose shortest edge the link condition kept from collapsing, float32 and
    float64 arithmetic disagree by more than a reader's 1e-3 tolerance; the
    edge vectors are then differenced in float32 and each component's first
    product rounded to float32, as admesh (0.98) does, so that it finds
    nothing to fix.
    """
    d1 = (tri[:, 1] - tri[:, 0]).astype(np.float64)
    d2 = (tri[:, 2] - tri[:, 0]).astype(np.float64)

    def component(i: int, j: int) -> np.ndarray:
        return (d1[:, i] * d2[:, j]).astype(np.float32).astype(np.float64) - d2[:, i] * d1[:, j]

    n = np.stack([component(1, 2), component(2, 0), component(0, 1)], axis=1).astype(np.float32).astype(np.float64)
    norm = np.sqrt(np.einsum("ij,ij->i", n, n))[:, None]
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 1e-12).astype(np.float32)


_STL_RECORD = np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])


def write_stl(fh, vertices: np.ndarray, faces: np.ndarray, header: bytes = b"cqcell lattice", chunk: int = 1 << 20) -> None:
    """Binary STL into the open file ``fh``, ``chunk`` facets at a time, with normals computed from the float32 vertices it stores.

    Normals from the float64 mesh disagree with the stored float32 corners on
    tiny facets, and slicers and admesh then "fix" them; computing them from
    the rounded corners, in float32 as readers do, leaves nothing to fix.
    Writing in chunks keeps one chunk's records in memory, not a second copy
    of every triangle.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
    """
    v = np.asarray(vertices, dtype=np.float32)
    fh.write(header.ljust(80, b" ")[:80] + np.uint32(len(faces)).tobytes())
    for a in range(0, len(faces), chunk):
        f = faces[a : a + chunk]
        tri = np.stack([gather(v, f[:, k]) for k in range(3)], axis=1)
        rec = np.zeros(len(f), dtype=_STL_RECORD)
        rec["n"] = _reader_normals(tri)
        rec["v"] = tri
        fh.write(rec.tobytes())


def write_mesh(mesh: trimesh.Trimesh, path: str | os.PathLike, units: str = "mm", check: MeshCheck | None = None) -> None:
    """Write STL (binary) or 3MF atomically, after checking the mesh (``check``: its result, when already known)."""
    check = check if check is not None else check_mesh(mesh)
    if not check.ok:
        raise ExportError(f"the lattice mesh failed its checks ({check.as_dict()}); nothing was written")
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    kind = path.suffix.lower().lstrip(".")
    if kind == "stl":
        with open(tmp, "wb") as fh:
            write_stl(fh, np.asarray(mesh.vertices), np.asarray(mesh.faces))
    elif kind == "3mf":
        write_3mf(tmp, np.asarray(mesh.vertices), np.asarray(mesh.faces), units)
    else:
        data = mesh.export(file_type=kind)
        tmp.write_bytes(data if isinstance(data, bytes) else data.encode())
    os.replace(tmp, path)
