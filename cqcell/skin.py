"""Skins as arrays: face sheets on either side of the layer, a solid or hollow core, drain holes.

A skin is a slab of the layer between two depths, measured along each
surface node's column (the polyline through its offset layers, so a layer
thinned where it would fold thins its skins alike). The outer skin spans
depths [0, T] from the surface, the inner skin [H - T2, H] at the far side
of a layer of thickness H; a solid core is everything beyond depth H - T2
inside a closed part.

The lattice's cells then span from the outer skin's mid-depth to the inner
skin's, and its nodes on a skin side lie inside that skin
(:func:`skin_frames`). Each slab is a closed triangle mesh built from the
surface mesh, refined where the surface curves so that its outer face
follows the input (:func:`slab_mesh`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from .config import Core
from .errors import InputError
from .surface.distance import closest_points
from .surface.topology import Surface, edge_table

# A column whose tip lies closer to the surface than this share of its length stands at a crease (the
# surface turns by more than 30 degrees there). It runs along the bisector, longer than it is deep (by √2
# at a right-angled convex edge), and its length would carry the points refined beside it past the offset
# plane and fold the slab: its tip's distance from the surface is its depth.
CREASE_COS = float(np.cos(np.radians(15.0)))


@dataclass(frozen=True)
class SkinPlan:
    """Depths of every slab, in model units along the columns.

    Attributes
    ----------
    outer : float
        Thickness of the skin on the surface side (0: none).
    inner : float
        Thickness of the skin on the far side (0: none).
    core : Core or None
        Closed parts only: solid or hollow beyond the inner skin.
    height : float
        Layer thickness H (layers x offset).
    """

    outer: float
    inner: float
    core: Core | None
    height: float

    @property
    def any(self) -> bool:
        return self.outer > 0 or self.inner > 0

    @property
    def lattice_from(self) -> float:
        """Depth of the cells' base: the outer skin's mid-depth."""
        return 0.5 * self.outer

    @property
    def lattice_to(self) -> float:
        """Depth of the cells' top: the inner skin's mid-depth."""
        return self.height - 0.5 * self.inner

    def slabs(self) -> list[tuple[str, float, float | None]]:
        """(name, from depth, to depth or None for a solid core) of every slab."""
        out = []
        if self.outer > 0:
            out.append(("outer skin", 0.0, self.outer))
        if self.inner > 0:
            if self.core is Core.SOLID:
                out.append(("core", self.height - self.inner, None))
            else:
                out.append(("inner skin", self.height - self.inner, self.height))
        return out


def plan(skin: float | None, inner_skin: float | None, core: Core | str | None, closed: bool, offset: float, layers: int) -> SkinPlan:
    """The slabs a run asks for, checked against the layer.

    On a closed part with a skin, the far side is a solid core unless
    ``core`` is ``hollow``, which puts an inner skin there (of ``inner_skin``,
    else ``skin``). On an open surface ``core`` is refused.
    """
    height = offset * layers
    outer = float(skin or 0.0)
    if core is not None:
        core = Core(core)
        if not closed:
            raise InputError(
                "--core applies to closed parts only; leave it out on an open surface, and give --inner-skin for a sandwich panel"
            )
        if not outer > 0:
            raise InputError(
                f"--core {core.value} lightens a part inside its own skin: give --skin too (for example --skin {0.1 * height:.3g})"
            )
    if closed and outer > 0:
        core = core or Core.SOLID
        inner = float(inner_skin) if inner_skin else outer
    else:
        inner = float(inner_skin or 0.0)
    for name, t in (("--skin", outer), ("--inner-skin", inner)):
        if t < 0:
            raise InputError(f"{name} must be positive (got {t:g})")
    if outer + inner >= height:
        room = 0.8 * height
        raise InputError(
            f"the skins ({outer + inner:.4g} in all) leave no room for the lattice in a layer of {height:.4g}; "
            f"keep their sum below {room:.3g}, or use a larger --offset or more --layers"
        )
    return SkinPlan(outer, inner, core, height)


def along_columns(base: np.ndarray, layers: list[np.ndarray], offset: float, depth: float) -> np.ndarray:
    """(n, 3) float: each node's column at ``depth``, linear between its layers.

    Parameters
    ----------
    base : (n, 3) float
        Surface nodes.
    layers : list of (n, 3) float
        Offset layers at offset, 2 offset, ...
    offset : float
        Nominal distance between layers.
    depth : float
        From 0 (the surface) to ``len(layers) * offset``.
    """
    levels = [base, *layers]
    s = float(np.clip(depth / offset, 0.0, len(layers)))
    i = min(int(np.floor(s)), len(layers) - 1)
    f = s - i
    return levels[i] + f * (levels[i + 1] - levels[i])


def cell_levels(base: np.ndarray, layers: list[np.ndarray], offset: float, p: SkinPlan) -> tuple[np.ndarray, list[np.ndarray]]:
    """Base and layer positions of cells that span from the outer skin's mid-depth to the inner skin's.

    Returns
    -------
    base : (n, 3) float
    layers : list of (n, 3) float
        As many as ``layers``, equally spaced between the two mid-depths.
    """
    a, b = p.lattice_from, p.lattice_to
    n = len(layers)
    depths = [a + (b - a) * k / n for k in range(n + 1)]
    pts = [along_columns(base, layers, offset, t) for t in depths]
    return pts[0], pts[1:]


def skin_sides(height: np.ndarray, p: SkinPlan) -> list[tuple[float, np.ndarray]]:
    """(sign, mask (n,) bool) per skin: nodes at height 0 (outer skin, +1) and 1 (inner skin, -1).

    The sign turns the offset side's normal into the direction from the
    skin towards the lattice.
    """
    out = []
    if p.outer > 0:
        out.append((1.0, height <= 1e-9))
    if p.inner > 0:
        out.append((-1.0, height >= 1 - 1e-9))
    return out


def skin_struts(height: np.ndarray, struts: np.ndarray, p: SkinPlan) -> np.ndarray:
    """(m,) bool: struts that lie wholly in a skin (both ends at its mid-depth); the skin replaces them."""
    out = np.zeros(len(struts), dtype=bool)
    for _, at in skin_sides(height, p):
        out |= np.all(at[struts], axis=1)
    return out


def skin_frames(surface: Surface, nodes: np.ndarray, height: np.ndarray, p: SkinPlan) -> tuple[np.ndarray, np.ndarray]:
    """How deep each skin-side node sits in its skin, and which way the lattice lies, from one closest-point query.

    Returns
    -------
    depth : (n,) float
        Distance inside the skin's outer face (the surface, or the layer's
        far side for the inner skin); inf off the skins.
    inward : (n, 3) float
        Unit direction from the skin towards the lattice (the offset side's
        normal at the closest surface point, reversed for the inner skin);
        zero off the skins.
    """
    depth = np.full(len(nodes), np.inf)
    inward = np.zeros((len(nodes), 3))
    on = np.zeros(len(nodes), dtype=bool)
    sign = np.zeros(len(nodes))
    for side, at in skin_sides(height, p):
        on |= at
        sign[at] = side
    idx = np.flatnonzero(on)
    if len(idx):
        d, tri, _ = closest_points(surface, nodes[idx])
        depth[idx] = np.where(sign[idx] > 0, d, p.height - d)
        inward[idx] = sign[idx, None] * surface.offset_normals[tri]
    return depth, inward


def _refine(points: np.ndarray, elements: list[np.ndarray], levels: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangles of the surface mesh, split ``levels`` times; with the weights that give new points from old.

    Returns
    -------
    points : (p, 3) float
    faces : (f, 3) int
    weights : (p, n) sparse
        Every refined point as an average of surface mesh nodes.
    """
    from scipy.sparse import csr_matrix, identity, vstack

    quads = [e for e in elements if e.ndim == 2 and e.shape[1] == 4 and len(e)]
    tris = [e for e in elements if e.ndim == 2 and e.shape[1] == 3 and len(e)]
    faces = (
        np.concatenate([q[:, [0, 1, 2]] for q in quads] + [q[:, [0, 2, 3]] for q in quads] + tris)
        if quads or tris
        else np.zeros((0, 3), np.int64)
    )
    n = len(points)
    W = identity(n, format="csr")
    for _ in range(levels):
        # Edge midpoints, shared by both neighbours (so the refined mesh stays closed).
        edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        inv = inv.ravel()
        k = len(uniq)
        m = W.shape[0]
        rows = np.repeat(np.arange(k), 2)
        mid = csr_matrix((np.full(2 * k, 0.5), (rows, uniq.ravel())), shape=(k, m))
        W = vstack([W, mid @ W], format="csr")
        f = len(faces)
        e01, e12, e20 = inv[:f] + m, inv[f : 2 * f] + m, inv[2 * f :] + m
        a, b, c = faces.T
        faces = np.concatenate([np.stack(x, 1) for x in ((a, e01, e20), (e01, b, e12), (e20, e12, c), (e01, e12, e20))])
    return W @ points, faces, W


@dataclass(eq=False)
class Refined:
    """The surface mesh split into triangles and refined, its new points projected onto the surface.

    Attributes
    ----------
    faces : (f, 3) int
    weights : (p, n) sparse
        Every refined point as an average of the n surface mesh nodes (the first n are those nodes).
    projected : (p, 3) float
        The refined points on the surface.
    normals : (p, 3) float or None
        The offset side's normal under each projected point (None without refinement).
    """

    faces: np.ndarray
    weights: object
    projected: np.ndarray
    normals: np.ndarray | None


def refine(surface: Surface, points: np.ndarray, elements: list[np.ndarray], tolerance: float, most: int = 3) -> Refined:
    """The fewest splits (at most ``most``) after which the projected mesh lies within ``tolerance`` of the surface.

    The chord error is measured at the midpoints of the projected mesh's edges.
    """
    for levels in range(most + 1):
        pts, faces, W = _refine(points, elements, levels)
        tri = None
        if levels:
            _, tri, pts = closest_points(surface, pts)
        if levels == most:
            break
        edges = edge_table(faces)[0]
        d, _, _ = closest_points(surface, 0.5 * (pts[edges[:, 0]] + pts[edges[:, 1]]))
        if not len(d) or float(d.max()) <= tolerance:
            break
    return Refined(faces, W, pts, None if tri is None else surface.offset_normals[tri])


def slab_mesh(
    surface: Surface,
    refined: Refined,
    base: np.ndarray,
    layers: list[np.ndarray],
    offset: float,
    depth_from: float,
    depth_to: float | None,
) -> trimesh.Trimesh:
    """The closed triangle mesh of the slab between two depths.

    Parameters
    ----------
    surface : Surface
        The input, which refined points are pushed clear of.
    refined : Refined
        The surface mesh's triangles, refined (:func:`refine`).
    base, layers, offset
        Surface nodes and their offset layers (:func:`along_columns`).
    depth_from : float
    depth_to : float or None
        None for a solid core: the region beyond ``depth_from`` (the mesh
        must then be closed, as on a closed part).

    Returns
    -------
    trimesh.Trimesh
        Wound outwards: the face at ``depth_from`` faces the surface side.
    """
    faces, W, nb = refined.faces, refined.weights, len(base)
    # How far projecting onto the surface moved each refined point (the same at every depth).
    moved = None if refined.normals is None else refined.projected - W @ base

    def at(depth: float) -> np.ndarray:
        # Surface nodes keep their columns exactly, so the cells and the skins agree there. A point that
        # refinement adds is offset from the surface point under it by the columns' interpolated length, as
        # the layers' offset is. Beside a crease it starts instead where the columns' tips interpolate to,
        # moved as far as projecting it onto the surface moved it, which keeps it on the offset plane of a
        # flat face. Either is then pushed to its depth, clear of the rest of the surface.
        col = along_columns(base, layers, offset, depth)
        if refined.normals is None:
            return col
        length = np.linalg.norm(col - base, axis=1)
        dist = closest_points(surface, col)[0]
        crease = dist < CREASE_COS * length
        near = (W @ crease.astype(float)) > 0
        target = W @ np.where(crease, dist, length)
        q = refined.projected + target[:, None] * refined.normals
        q[near] = (W @ col + moved)[near]
        q[:nb] = col
        return _pushed(surface, q, target, nb)

    lo = at(depth_from)
    n = len(lo)
    if depth_to is None:
        v, f = lo, faces[:, ::-1]
    else:
        hi = at(depth_to)
        v = np.vstack([lo, hi])
        f = np.concatenate([faces[:, ::-1], faces + n, _walls(faces, n)])
    return trimesh.Trimesh(v, f, process=False)


def _pushed(surface: Surface, q: np.ndarray, length: np.ndarray, keep: int, rounds: int = 8) -> np.ndarray:
    """Points past the first ``keep`` moved until each is at least its ``length`` from the surface, on its offset side."""
    q = q.copy()
    todo = np.arange(keep, len(q))
    for _ in range(rounds):
        if not len(todo):
            break
        d, tri, c = closest_points(surface, q[todo])
        away = q[todo] - c
        n = surface.offset_normals[tri]
        # A point offset along one face's normal at a crease slides along the other face: it is on the surface,
        # or past it. Such a point goes along the offset side's normal where it is closest, never further out.
        wrong = np.einsum("ij,ij->i", away, n) <= 1e-9 * length[todo]
        near = wrong | (d < length[todo] * (1 - 1e-6))
        todo, c, away, n, wrong = todo[near], c[near], away[near], n[near], wrong[near]
        away[wrong] = n[wrong]
        q[todo] = c + length[todo, None] * away / np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-300)
    return q


def _walls(faces: np.ndarray, n: int) -> np.ndarray:
    """(w, 3) int: side walls along the boundary edges, joining node i to node i + n."""
    _, face_edges, counts = edge_table(faces)
    once = counts[face_edges] == 1
    a, b = faces[once], np.roll(faces, -1, axis=1)[once]
    # Each boundary edge a->b of the far face's winding; the near face runs it b->a.
    return np.concatenate([np.stack([a, b, b + n], 1), np.stack([a, b + n, a + n], 1)])


def drain_points(floor: np.ndarray, count: int, band: float) -> np.ndarray:
    """(k, 3) float: up to ``count`` points on the lowest part of a cavity's floor, spread apart.

    Parameters
    ----------
    floor : (p, 3) float
        Points on the surface that bounds the cavity.
    count : int
    band : float
        Points within this height of the lowest one count as lowest.

    The first is the lowest point nearest the middle of that band, the others
    the farthest from those already chosen, among the band's inner half, so
    that holes keep clear of the walls that rise from its edge.
    """
    z = floor[:, 2]
    low = floor[z <= z.min() + band]
    mid = low[:, :2].mean(axis=0)
    reach = np.linalg.norm(low[:, :2] - mid, axis=1)
    inner = low[reach <= 0.5 * reach.max() + 1e-12]
    if not len(inner):
        inner = low  # a ring-shaped floor (a torus lying flat): no point lies near its middle, and any on it will do
    picked = [inner[int(np.argmin(np.linalg.norm(inner[:, :2] - mid, axis=1)))]]
    while len(picked) < count:
        gap = np.min([np.linalg.norm(inner[:, :2] - q[:2], axis=1) for q in picked], axis=0)
        if not gap.max() > 0:
            break
        picked.append(inner[int(np.argmax(gap))])
    return np.array(picked)


def planar_regions(vertices: np.ndarray, faces: np.ndarray, tolerance: float) -> list[tuple[np.ndarray, np.ndarray, list[np.ndarray]]]:
    """Connected regions of coplanar triangles and their outlines.

    Parameters
    ----------
    vertices : (v, 3) float
    faces : (f, 3) int
        A closed, consistently wound triangle mesh.
    tolerance : float
        Largest distance of a neighbour's far vertex from a triangle's plane
        for the two to count as coplanar.

    Returns
    -------
    list of (normal (3,), point (3,), loops, piece, triangles (k, 3))
        Per region its plane, its boundary loops of vertex indices (each
        wound like the triangles; the loop of largest area first), the
        connected piece of the mesh it belongs to, and its triangles.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    p0, p1, p2 = (vertices[faces[:, k]] for k in range(3))
    n = np.cross(p1 - p0, p2 - p0)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    owner = np.tile(np.arange(len(faces)), 3)
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    k_sorted = key[order]
    same = np.all(k_sorted[1:] == k_sorted[:-1], axis=1)
    fa, fb = owner[order[:-1][same]], owner[order[1:][same]]
    # Coplanar when the normals agree and each triangle's vertices lie on the other's plane.
    off = np.abs(np.einsum("ij,ij->i", n[fa], vertices[faces[fb]].mean(axis=1) - p0[fa]))
    flat = (np.einsum("ij,ij->i", n[fa], n[fb]) > 1 - 1e-12) & (off <= tolerance)
    f = len(faces)
    adj = coo_matrix((np.ones(int(flat.sum())), (fa[flat], fb[flat])), shape=(f, f))
    _, label = connected_components(adj, directed=False)
    every = coo_matrix((np.ones(len(fa)), (fa, fb)), shape=(f, f))
    _, piece = connected_components(every, directed=False)
    out = []
    order_f = np.argsort(label, kind="stable")
    bounds = np.flatnonzero(np.r_[True, np.diff(label[order_f]) != 0, True])
    for s, t in zip(bounds[:-1], bounds[1:]):
        idx = order_f[s:t]
        tri = faces[idx]
        if len(idx) == 1:  # most regions of a curved skin: the triangle is its own outline
            out.append((n[idx[0]], vertices[tri[0, 0]], [tri[0]], int(piece[idx[0]]), tri))
            continue
        _, face_edges, cnt = edge_table(tri)
        once = cnt[face_edges] == 1
        rim = np.stack([tri[once], np.roll(tri, -1, axis=1)[once]], axis=1)
        if np.bincount(rim[:, 0]).max() > 1:
            # The region touches itself at a vertex: its outline is no simple loop, so keep its triangles apart.
            out += [(n[i], vertices[faces[i, 0]], [faces[i]], int(piece[i]), faces[i : i + 1]) for i in idx.tolist()]
            continue
        loops = _chain(rim)
        area = n[idx].T @ np.linalg.norm(np.cross(p1[idx] - p0[idx], p2[idx] - p0[idx]), axis=1)
        normal = area / np.linalg.norm(area)
        loops.sort(key=lambda lp: -abs(_loop_area(vertices[lp], normal)))
        out.append((normal, vertices[tri[0, 0]], loops, int(piece[idx[0]]), tri))
    return out


def _chain(edges: np.ndarray) -> list[np.ndarray]:
    """Directed edges (k, 2) int joined into closed loops of vertex indices."""
    nxt: dict[int, list[int]] = {}
    for a, b in edges.tolist():
        nxt.setdefault(a, []).append(b)
    loops = []
    while nxt:
        start = next(iter(nxt))
        loop = [start]
        cur = start
        while True:
            b = nxt[cur].pop()
            if not nxt[cur]:
                del nxt[cur]
            if b == start:
                break
            loop.append(b)
            cur = b
        loops.append(np.array(loop))
    return loops


def _loop_area(points: np.ndarray, normal: np.ndarray) -> float:
    """Signed area of a closed polygon (k, 3) about ``normal``."""
    return 0.5 * float(normal @ np.cross(points, np.roll(points, -1, axis=0)).sum(axis=0))


def without_pinches(elements: list[np.ndarray], rounds: int = 20) -> list[np.ndarray]:
    """The elements less those at pinch vertices, where the region touches itself at a single node.

    Left-out cells can leave the mesh's kept region touching itself at a
    vertex; a slab over it would share that vertex's wall edge four ways,
    which no solid allows. Dropping the elements there keeps the material
    solid at that spot instead.

    Parameters
    ----------
    elements : list of (k, 4) or (k, 3) int
        Quads and triangles, consistently wound.
    """
    els = [e.copy() for e in elements]
    for _ in range(rounds):
        sides = [np.stack([e, np.roll(e, -1, axis=1)], 2).reshape(-1, 2) for e in els if len(e)]
        if not sides:
            return els
        d = np.concatenate(sides)
        key = np.sort(d, axis=1)
        _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        rim = d[counts[inv.ravel()] == 1]
        starts = np.bincount(rim[:, 0])
        pinch = np.flatnonzero(starts > 1)
        if not len(pinch):
            return els
        # Drop every element at a pinch: the simplest change that is sure to remove it.
        els = [e[~np.isin(e, pinch).any(axis=1)] if len(e) else e for e in els]
    return els
