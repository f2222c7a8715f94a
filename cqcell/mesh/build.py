"""The surface-mesh stage: partitions -> flattened grids -> one conforming quad/tri mesh."""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..config import BoundaryMatching, Flattening, Mesher
from ..errors import MeshError
from ..surface.sampling import SampleKind, Samples
from ..surface.topology import Surface
from .boundary import BoundaryNodes, _walk_chains, boundary_nodes, find_corners, on_surface_edge, partition_edges
from .disc_patches import DiscSides, disc_constraints, disc_partition, find_discs
from .ell_patches import EllSides, ell_constraints, ell_partition, find_ells
from .frame_patches import FrameSides, find_frames, frame_partition
from .grid import Patch, mesh_partition
from .holes import HoledPlate, find_holed_plates, hole_counts, holed_plate_partition
from .matching import BoundaryLines, match_boundaries, zip_cracks
from .ngon_patches import NgonSides, find_ngons, ngon_constraints, ngon_partition
from .overlay import CORNER, SampleIndex, overlay_partition
from .partition import Partitions, merge_small, partition
from .patches import coons_partition, find_patches, interval_counts
from .principal import principal_partition
from .quality import conformity, newell_normals, quad_skew_aspect, side_lengths
from .relax import relax_on_surface
from .repair import collapse_short_edges, flip_flat_triangles, merge_triangle_pairs, split_flat_quads
from .ring_patches import RingSides, find_rings, ring_constraints, ring_partition
from .taper_patches import TaperSides, find_tapers, taper_constraints, taper_partition

log = logging.getLogger(__name__)

SQUARE_SKEW = 0.2
"""A mesh whose mean skew is below this many degrees is not relaxed: nothing to gain (developable patches are exact)."""


@dataclass(eq=False)
class SurfaceMesh:
    """A conforming mesh of quads and triangles on the input surface.

    Attributes
    ----------
    points : (n, 3) float
    kind : (n,) int8
        :class:`SampleKind` of what each node lies on (vertex, edge or face).
    ref : (n,) int
        The vertex, edge or face of the surface each node lies on.
    quads : (q, 4) int
    tris : (t, 3) int
        Both wound counter-clockwise about the STL normal.
    quad_partition, tri_partition : (q,), (t,) int
    on_surface_edge : (n,) bool
        Node lies on the surface's boundary.
    partitions : Partitions
    patches : list of Patch
        Per-partition flattening and grid (for figures).
    repairs : dict
        Counts of the quality-check operations.
    """

    points: np.ndarray
    kind: np.ndarray
    ref: np.ndarray
    quads: np.ndarray
    tris: np.ndarray
    quad_partition: np.ndarray
    tri_partition: np.ndarray
    on_surface_edge: np.ndarray
    partitions: Partitions
    patches: list[Patch] = field(default_factory=list)
    repairs: dict = field(default_factory=dict)

    @property
    def n_elements(self) -> int:
        return len(self.quads) + len(self.tris)

    def conformity(self) -> dict[str, int]:
        return conformity(self.quads, self.tris, self.on_surface_edge)


def build_surface_mesh(
    surface: Surface,
    samples: Samples | None,
    cell_size: float,
    angle_criterion: float,
    flattening: Flattening = Flattening.LSCM,
    snap_to_samples: bool = False,
    merge_pairs: bool = True,
    boundary_matching: BoundaryMatching = BoundaryMatching.SHARED,
    mesher: Mesher = Mesher.AUTO,
    cells: Callable[[SurfaceMesh], CellCheck] | None = None,
) -> SurfaceMesh:
    """Mesh a surface with mostly square quads of side ``cell_size``.

    Parameters
    ----------
    surface : Surface
    samples : Samples or None
        Needed when ``snap_to_samples`` is set (the thesis's matching).
    cell_size : float
        Target side L.
    angle_criterion : float
        Partition angle in radians.
    flattening : Flattening
    snap_to_samples : bool
        Move inner grid nodes to their nearest sample, as thesis §3.5.1 does.
    merge_pairs : bool
        Merge good triangle pairs into quads (thesis §5.3.1).
    boundary_matching : BoundaryMatching
        ``shared``: boundary nodes placed once per line and used by both
        partitions. ``thesis``: each partition's own row/column boundary points,
        matched afterwards (§3.5-3.6); needs ``samples``.
    mesher : Mesher
        ``grid``: every partition by grid squares and band triangles.
        ``patches``: four-sided partitions as structured patches on one
        interval assignment (:mod:`cqcell.mesh.patches`), the others by
        grid, on the normal and on the polycube-like partitions
        (:mod:`cqcell.mesh.principal`), each relaxed on the surface; the
        better of the two. ``auto``: those and the grid meshes, keeping the
        best (:func:`mesh_score`).
    cells : callable or None
        What the layer does to a mesh's cells (:class:`CellCheck`): the
        choice between meshes then weighs the cells left out and the
        thinnest ones kept too (:func:`best_mesh`), as the mesh score alone
        does not see the cells.

    Returns
    -------
    SurfaceMesh
    """
    L = float(cell_size)
    parts = partition(surface, angle_criterion)
    parts = merge_small(surface, parts, min_area=L * L)
    if BoundaryMatching(boundary_matching) is BoundaryMatching.THESIS:
        if samples is None:
            raise MeshError("thesis boundary matching needs the surface samples")
        mesh = _finish(parts, L, merge_pairs, *_thesis_elements(surface, samples, parts, L, flattening))
        bad = {k: v for k, v in mesh.conformity().items() if v}
        if bad:
            log.warning(
                "thesis boundary matching left a non-conforming mesh (%s); --boundary-matching shared conforms by construction",
                ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in bad.items()),
            )
        return mesh
    nodes = boundary_nodes(surface, parts.labels, L)
    mesher = Mesher(mesher)
    candidates = []
    if mesher is not Mesher.GRID:
        # The n-gon and O-grid meshes only where patches are asked for: on fandisk the n-gons scored better but
        # crowded the cells, and the default strut diameter fell by 23 %; the O-grids took the chamfered rod's from
        # 0.28 to 0.20. The mesh score does not see the cells.
        ngons = mesher is Mesher.PATCHES
        structured = _patch_meshes(surface, samples, parts, nodes, L, flattening, snap_to_samples, merge_pairs, ngons)
        if not snap_to_samples:
            structured += _principal_meshes(surface, L, flattening, merge_pairs, parts, ngons)
        candidates.extend(_relaxed(surface, mesh, L) for mesh in structured)
    if mesher is not Mesher.PATCHES or not candidates:
        # Grid spacing matched to the boundary nodes is exact on developable partitions and can
        # stretch cells on doubly curved ones: build both and keep the better mesh.
        matched = _shared_mesh(surface, samples, parts, nodes, L, flattening, snap_to_samples, merge_pairs, True)
        candidates.append(matched)
        if any(p.spacing is not None and np.any(p.spacing != L) for p in matched.patches):
            candidates.append(_shared_mesh(surface, samples, parts, nodes, L, flattening, snap_to_samples, merge_pairs, False))
    return best_mesh(candidates, L, cells)


@dataclass(frozen=True)
class CellCheck:
    """What the layer and its lattice make of one candidate mesh's cells.

    Attributes
    ----------
    left_out : int
        Elements whose cells are left out: offsets that fold even thinned,
        and cells whose struts crowd a neighbouring cell's.
    strut : float
        The default strut diameter the lattice allows, as a fraction of its
        nominal 12 % of the cell size (1 when the diameter is given); 0 when
        no diameter fits.
    """

    left_out: int
    strut: float


LEFT_OUT_WEIGHT = 2.0
"""Score per per cent of elements whose cells are left out, against 1/2 per per cent of triangles: a left-out cell is a hole in the lattice."""
STRUT_WEIGHT = 1.0
"""Score per per cent of the nominal default strut diameter that a mesh's lattice loses.

The mesh score alone does not see it: on the filleted plate with holes
(real-parts settings) the mesh that left out fewest cells kept cells thinned
to 35 % of the layer, whose short struts took the default diameter from
0.411 to 0.196; on spot, a mesh with 50 % triangles took it from 0.0100 to
0.0083.
"""


def best_mesh(candidates: list[SurfaceMesh], L: float, cells: Callable[[SurfaceMesh], CellCheck] | None = None) -> SurfaceMesh:
    """The candidate with the lowest :func:`mesh_score` plus, with ``cells``, what its layer costs.

    That cost is :data:`LEFT_OUT_WEIGHT` per per cent of its elements left
    out and :data:`STRUT_WEIGHT` per per cent of the nominal strut diameter
    its lattice loses. The checks (an offset and a lattice each) are taken in
    order of the plain score, and only while a candidate could still win.
    """
    scores = [mesh_score(mesh, L) for mesh in candidates]
    if cells is None or len(candidates) == 1:
        return candidates[int(np.argmin(scores))]
    best, best_total = None, np.inf
    for k in np.argsort(scores, kind="stable").tolist():
        if scores[k] >= best_total:
            break
        mesh = candidates[k]
        check = cells(mesh)
        total = scores[k] + 100.0 * (LEFT_OUT_WEIGHT * check.left_out / max(1, mesh.n_elements) + STRUT_WEIGHT * (1.0 - check.strut))
        if total < best_total:
            best, best_total = mesh, total
    return best


def _patch_meshes(
    surface, samples, parts, nodes, L, flattening, snap_to_samples, merge_pairs, with_ngons: bool = False
) -> list[SurfaceMesh]:
    """Four-sided partitions and plates with holes as structured patches on one interval assignment, then with L-shapes; ``with_ngons``, also with 3-, 5- and 6-sided ones and round ones (O-grids).

    Empty when there are no patches, or no assignment satisfies them. The
    n-gons (:mod:`cqcell.mesh.ngon_patches`) give a second mesh, not a
    replacement: they change the counts of their neighbours' sides, which
    made the whole mesh score worse on the spot scan and better on fandisk
    and the rocker arm.
    """
    flat: dict = {}
    found = find_patches(surface, parts, nodes, flattening, flat)
    plates = find_holed_plates(surface, parts, nodes, flattening, flat, L)
    skip = {ps.partition for ps in found} | {pl.outline.partition for pl in plates}
    ngons = find_ngons(surface, parts, nodes, flattening, flat, skip) if with_ngons else []
    ells = find_ells(surface, parts, nodes, flattening, flat, skip)
    discs = find_discs(surface, parts, nodes, flattening, flat, skip | {ell.partition for ell in ells}) if with_ngons else []
    tapers = find_tapers(surface, parts, nodes, flattening, flat, skip)
    rings = find_rings(surface, parts, nodes, flattening, flat, skip)
    # A frame may also be a plate with holes, whose boxes of cells a wide window leaves no room for.
    frames = find_frames(surface, parts, nodes, flattening, flat, {ps.partition for ps in found} | {r.partition for r in rings})
    framed = {fr.partition for fr in frames}
    areas = {ps.partition: float(surface.areas[parts.faces_of(ps.partition)].sum()) for ps in found}

    def counts_for(plates, ngons, ells=(), discs=(), tapers=(), rings=()):
        """Counts with the n-gons' spokes, the L-shapes' equalities, the discs' quarters and the tapers' and rings' rows, or None."""
        equal, lengths = ngon_constraints(ngons, len(nodes.chain_lengths))
        d_equal, d_lengths = disc_constraints(list(discs), len(nodes.chain_lengths) + len(lengths))
        t_equal, t_even = taper_constraints(list(tapers))
        r_equal, r_even = ring_constraints(list(rings))
        extra = (equal + ell_constraints(ells) + d_equal + t_equal + r_equal, np.r_[lengths, d_lengths])
        try:
            return interval_counts(nodes, found + [pl.outline for pl in plates], L, hole_counts(plates), areas, extra, t_even + r_even)
        except MeshError:
            return None

    def mesh_of(plates, ngons, counts, more=()):
        patched = boundary_nodes(surface, parts.labels, L, pieces=counts)
        structured = {ps.partition: ps for ps in found} | {pl.outline.partition: pl for pl in plates}
        structured |= {ng.partition: ng for ng in ngons} | {x.partition: x for x in more}
        return _shared_mesh(surface, samples, parts, patched, L, flattening, snap_to_samples, merge_pairs, True, structured, flat)

    out = []
    counts = counts_for(plates, []) if plates else None
    if counts is None:
        plates = []  # holes whose counts no assignment meets are left to the grid mesher
        counts = counts_for([], []) if found else None
    if counts is not None:
        out.append(mesh_of(plates, [], counts))
    # L-shapes, discs, tapers, rings and frames tie their neighbours' counts as well: a second mesh, and the score chooses.
    unframed = [pl for pl in plates if pl.outline.partition not in framed]
    rows = [*rings, *frames]
    more_counts = counts_for(unframed, [], ells, discs, tapers, rows) if ells or discs or tapers or rows else None
    if more_counts is None:
        ells, discs, tapers, rows = [], [], [], []
    else:
        out.append(mesh_of(unframed, [], more_counts, [*ells, *discs, *tapers, *rows]))
    ngon_counts = counts_for(unframed, ngons, ells, discs, tapers, rows) if ngons else None
    if ngon_counts is not None:
        out.append(mesh_of(unframed, ngons, ngon_counts, [*ells, *discs, *tapers, *rows]))
    return out


def _relaxed(surface: Surface, mesh: SurfaceMesh, L: float) -> SurfaceMesh:
    """The mesh with all its nodes optimised at once on the surface (:mod:`cqcell.mesh.relax`), when that scores better.

    A mesh already square (developable patches are exact) is returned as it is.
    """
    if len(mesh.quads) == 0:
        return mesh
    skew, _ = quad_skew_aspect(mesh.points[mesh.quads])
    if skew.mean() < SQUARE_SKEW:
        return mesh
    # Patch corners on the surface's boundary stay: there two partitions meet it.
    parts_at = np.zeros((len(mesh.points), mesh.partitions.count), dtype=bool)
    for k in range(4):
        parts_at[mesh.quads[:, k], mesh.quad_partition] = True
    fixed = mesh.on_surface_edge & (parts_at.sum(axis=1) >= 2)
    points, kind, ref = relax_on_surface(surface, mesh.points, mesh.kind, mesh.ref, mesh.quads, mesh.tris, mesh.on_surface_edge, fixed, L)
    relaxed = dataclasses.replace(mesh, points=points, kind=kind.astype(mesh.kind.dtype), ref=ref)
    return relaxed if mesh_score(relaxed, L) < mesh_score(mesh, L) else mesh


def _principal_meshes(surface, L, flattening, merge_pairs, base: Partitions | None = None, with_ngons: bool = False) -> list[SurfaceMesh]:
    """Structured patches on the polycube-like partitions (:mod:`cqcell.mesh.principal`), lifted to ``surface`` (:func:`_patch_meshes`).

    Empty when it gives the partitions ``base`` already has, or no patch
    layout exists on it.
    """
    cut, parts = principal_partition(surface, L)
    if base is not None and not cut.changed and np.array_equal(parts.labels, base.labels):
        return []
    nodes = boundary_nodes(cut.surface, parts.labels, L)
    out = []
    for mesh in _patch_meshes(cut.surface, None, parts, nodes, L, flattening, False, merge_pairs, with_ngons):
        kind, ref = cut.lift(mesh.kind, mesh.ref)
        lifted = dataclasses.replace(
            mesh, kind=kind.astype(mesh.kind.dtype), ref=ref, partitions=cut.partitions_on_input(parts, len(surface.faces))
        )
        out.append(lifted)
    return out


def without_elements(mesh: SurfaceMesh, drop: np.ndarray) -> SurfaceMesh:
    """The mesh without elements ``drop`` (k,) int, numbered quads first, then triangles; nodes are kept."""
    nq = len(mesh.quads)
    keep_q = np.setdiff1d(np.arange(nq), drop)
    keep_t = np.setdiff1d(np.arange(len(mesh.tris)), np.asarray(drop)[np.asarray(drop) >= nq] - nq)
    return dataclasses.replace(
        mesh,
        quads=mesh.quads[keep_q],
        tris=mesh.tris[keep_t],
        quad_partition=mesh.quad_partition[keep_q],
        tri_partition=mesh.tri_partition[keep_t],
    )


def mesh_score(mesh: SurfaceMesh, L: float) -> float:
    """Badness of a surface mesh: % triangles / 2 + mean skew + 20 (mean AR - 1).

    With these weights 2 % triangles, 1 degree of mean skew and a mean aspect
    ratio 0.05 above 1 count alike. A mean side more than 2.5 % off L is
    penalised steeply, since the cells must keep their size.
    """
    if len(mesh.quads) == 0:
        return np.inf
    skew, ar = quad_skew_aspect(mesh.points[mesh.quads])
    side = float(side_lengths(mesh.points, mesh.quads).mean()) / L
    pct = 100.0 * len(mesh.tris) / mesh.n_elements
    return pct / 2 + float(skew.mean()) + 20.0 * (float(ar.mean()) - 1.0) + 200.0 * max(0.0, abs(side - 1.0) - 0.025)


def _shared_mesh(
    surface, samples, parts, nodes, L, flattening, snap_to_samples, merge_pairs, match_spacing, structured=None, flat=None
) -> SurfaceMesh:
    """The mesh on shared boundary nodes, with or without grid spacing matched to them.

    ``structured`` maps partitions to their :class:`PatchSides`: those are
    filled as structured patches where that does not fold (the rest by grid),
    from the flattened partitions in ``flat``.
    """
    pts = [nodes.points]
    kind = [nodes.kind]
    ref = [nodes.ref]
    quads, tris, qpart, tpart, patches = [], [], [], [], []
    n_total = len(nodes.points)
    structured = structured or {}
    for p in range(parts.count):
        fids = parts.faces_of(p)
        patch = None
        if isinstance(structured.get(p), HoledPlate):
            patch = holed_plate_partition(surface, fids, nodes, structured[p], n_total, flat[p], L)
        elif isinstance(structured.get(p), NgonSides):
            patch = ngon_partition(surface, fids, nodes, structured[p], n_total, flat[p], L)
        elif isinstance(structured.get(p), EllSides):
            patch = ell_partition(surface, fids, nodes, structured[p], n_total, flat[p], L)
        elif isinstance(structured.get(p), DiscSides):
            patch = disc_partition(surface, fids, nodes, structured[p], n_total, flat[p], L)
        elif isinstance(structured.get(p), TaperSides):
            patch = taper_partition(surface, fids, nodes, structured[p], n_total, flat[p], L)
        elif isinstance(structured.get(p), RingSides):
            patch = ring_partition(surface, fids, nodes, structured[p], n_total, flat[p], L)
        elif isinstance(structured.get(p), FrameSides):
            patch = frame_partition(surface, fids, nodes, structured[p], n_total, flat[p], L)
        elif p in structured:
            patch = coons_partition(surface, fids, nodes, structured[p], n_total, flat[p], L)
        if patch is None:
            patch = mesh_partition(surface, fids, nodes, L, n_total, flattening, match_spacing=match_spacing)
        patches.append(patch)
        pts.append(patch.new_points)
        kind.append(np.full(len(patch.new_points), SampleKind.FACE, dtype=np.int8))
        ref.append(patch.new_faces)
        quads.append(patch.quads)
        tris.append(patch.tris)
        qpart.append(np.full(len(patch.quads), p))
        tpart.append(np.full(len(patch.tris), p))
        n_total += len(patch.new_points)
    points = np.vstack(pts)
    kind_a = np.concatenate(kind)
    ref_a = np.concatenate(ref)
    Q = np.vstack(quads).astype(np.int64).reshape(-1, 4)
    T = np.vstack(tris).astype(np.int64).reshape(-1, 3)
    QP = np.concatenate(qpart).astype(np.int64)
    TP = np.concatenate(tpart).astype(np.int64)

    if snap_to_samples and samples is not None:
        inner = np.flatnonzero(kind_a == SampleKind.FACE)
        _, nearest = cKDTree(samples.points).query(points[inner])
        points[inner] = samples.points[nearest]
        kind_a[inner] = samples.kind[nearest]
        ref_a[inner] = samples.ref[nearest]

    on_edge = np.zeros(len(points), dtype=bool)
    on_edge[: len(nodes.points)] = nodes.on_surface_edge
    rank = np.zeros(len(points), dtype=np.int64)
    rank[: len(nodes.points)] = np.where(nodes.is_corner, 2, 1)
    chains_of = _chain_membership(nodes, len(points))

    return _finish(parts, L, merge_pairs, points, kind_a, ref_a, Q, T, QP, TP, rank, chains_of, on_edge, patches, {})


def _finish(parts, L, merge_pairs, points, kind_a, ref_a, Q, T, QP, TP, rank, chains_of, on_edge, patches, extra):
    """Quality checks, then drop unused nodes (keeping their order) into a SurfaceMesh."""
    if len(Q) + len(T) == 0:
        raise MeshError("the surface mesh is empty; choose a --cell-size smaller than the surface")
    Q, T, QP, TP, repairs = _quality_checks(points, Q, T, QP, TP, rank, chains_of, L, merge_pairs)
    repairs.update(extra)

    # Drop unused nodes, keeping the order of first use by the boundary then partitions.
    used = np.zeros(len(points), dtype=bool)
    used[Q.ravel()] = True
    used[T.ravel()] = True
    remap = np.cumsum(used) - 1
    mesh = SurfaceMesh(
        points=points[used],
        kind=kind_a[used],
        ref=ref_a[used],
        quads=remap[Q],
        tris=remap[T],
        quad_partition=QP,
        tri_partition=TP,
        on_surface_edge=on_edge[used],
        partitions=parts,
        patches=patches,
        repairs=repairs,
    )
    return mesh


def _thesis_elements(surface: Surface, samples: Samples, parts: Partitions, L: float, flattening: Flattening):
    """Per-partition grid matching (§3.5) joined by boundary matching (§3.6), as mesh arrays."""
    on_pb = partition_edges(surface, parts.labels)
    corner = find_corners(surface, parts.labels, on_pb, np.radians(35.0), window=L)
    chains = _walk_chains(surface, on_pb, corner)  # marks a corner on every corner-less loop
    index = SampleIndex.of(samples, len(surface.vertices), len(surface.edges))
    lines = BoundaryLines.of(surface, parts.labels, chains, samples, index)
    grids = [overlay_partition(surface, parts.faces_of(p), samples, index, corner, L, flattening) for p in range(parts.count)]
    mapping, counts = match_boundaries(lines, samples, [(p, g.quads, g.tris) for p, g in enumerate(grids)])
    elements = [(p, [mapping.get((p, x), x) for x in r]) for p, g in enumerate(grids) for el in (g.quads, g.tris) for r in el.tolist()]
    quads, tris, qpart, tpart = _split_elements(elements)
    # Points snapped onto one boundary line can leave a flat element; it goes, and the crack it leaves is zipped.
    flat = 1e-3 * L * L
    keep = []
    for els, parts_of in ((quads, qpart), (tris, tpart)):
        if els:
            area2 = np.linalg.norm(newell_normals(samples.points, np.array(els)), axis=1)
            keep += [(p, el) for el, p, a in zip(els, parts_of, area2) if a > flat]
    quads, tris, qpart, tpart = _split_elements(keep)
    cracks = 0
    for _ in range(3):
        zipped, n = zip_cracks(quads, tris, qpart, tpart, lines.on_surface_boundary)
        if not n:
            break
        cracks += n
        elements = [(p, [zipped.get(x, x) for x in el]) for el, p in list(zip(quads, qpart)) + list(zip(tris, tpart))]
        quads, tris, qpart, tpart = _split_elements(elements)
    counts["cracks_zipped"] = cracks
    ids = np.unique(np.concatenate([np.ravel(quads), np.ravel(tris)]).astype(np.int64))
    local = {int(x): k for k, x in enumerate(ids.tolist())}
    Q = np.array([[local[x] for x in q] for q in quads], dtype=np.int64).reshape(-1, 4)
    T = np.array([[local[x] for x in t] for t in tris], dtype=np.int64).reshape(-1, 3)
    rank = np.zeros(len(ids), dtype=np.int64)
    chains_of: list[frozenset[int]] = []
    for k, x in enumerate(ids.tolist()):
        if x in lines.lines_of:
            rank[k] = CORNER
            chains_of.append(frozenset(lines.lines_of[x]))
        elif x in lines.param:
            rank[k] = 1
            chains_of.append(frozenset([lines.param[x][0]]))
        else:
            chains_of.append(frozenset())
    patches = [
        Patch(np.zeros((0, 3)), np.zeros(0, np.int64), g.quads, g.tris, g.uv_vertices, g.uv_faces, g.grid_uv, g.boundary_uv) for g in grids
    ]
    return (
        samples.points[ids].copy(),
        samples.kind[ids].copy(),
        samples.ref[ids].copy(),
        Q,
        T,
        np.array(qpart, dtype=np.int64),
        np.array(tpart, dtype=np.int64),
        rank,
        chains_of,
        on_surface_edge(surface, samples.kind[ids], samples.ref[ids]),
        patches,
        counts,
    )


def _split_elements(elements: list[tuple[int, list[int]]]):
    """Quads and triangles from node cycles: repeats next to each other collapse, others drop the element."""
    quads, tris, qpart, tpart = [], [], [], []
    for p, row in elements:
        cyc = [x for k, x in enumerate(row) if x != row[k - 1]]
        if len(cyc) >= 3 and len(set(cyc)) == len(cyc):
            (quads if len(cyc) == 4 else tris).append(cyc)
            (qpart if len(cyc) == 4 else tpart).append(p)
    return quads, tris, qpart, tpart


def _chain_membership(nodes: BoundaryNodes, n: int) -> list[frozenset[int]]:
    member: list[set[int]] = [set() for _ in range(n)]
    for c, chain in enumerate(nodes.chains):
        for x in chain.tolist():
            member[x].add(c)
    return [frozenset(m) for m in member]


def _quality_checks(points, Q, T, QP, TP, rank, chains_of, L, merge_pairs):
    """Short edges, flat corners and triangle pairs, in the thesis's order plus §5.3.1."""
    qn, tn = newell_normals(points, Q, unit=True), newell_normals(points, T, unit=True)
    # Carry the partition along as a fourth normal component so that it survives the edits.
    qn4 = np.hstack([qn, QP[:, None]])
    tn4 = np.hstack([tn, TP[:, None]])
    n_q, n_t = len(Q), len(T)
    Q, T, qn4, tn4, _, collapsed = collapse_short_edges(points, Q, T, rank, chains_of, 0.25 * L, (qn4, tn4))
    Q, qn4, T_split, tn_split = split_flat_quads(points, Q, qn4, 135.0)
    T = np.vstack([T, T_split])
    tn4 = np.vstack([tn4, tn_split])
    T, flips = flip_flat_triangles(points, T, tn4)
    merged = 0
    if merge_pairs and len(T) > 1:
        newq, T_rest, src = merge_triangle_pairs(points, T, tn4[:, :3])
        if len(newq):
            merged = len(newq)
            keep = np.ones(len(T), dtype=bool)
            keep[src.ravel()] = False
            Q = np.vstack([Q, newq])
            qn4 = np.vstack([qn4, tn4[src[:, 0]]])
            T, tn4 = T_rest, tn4[keep]
    repairs = {
        "short_edges_collapsed": int(collapsed),
        "flat_quads_split": int(len(T_split) // 2),
        "flat_triangles_flipped": int(flips),
        "triangle_pairs_merged": int(merged),
        "quads_before_checks": int(n_q),
        "tris_before_checks": int(n_t),
    }
    return Q, T, qn4[:, 3].astype(np.int64), tn4[:, 3].astype(np.int64), repairs
