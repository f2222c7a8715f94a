"""Trimming the lattice to its layer: half-space cuts at the cells' envelope, piece by piece.

Node spheres on the surface stand out below it by up to their radius, and
those on the layer's edges stand out sideways. ``--trim`` cuts them back to
the *envelope*: the faces of the cells that no other cell shares (the
surface side, the outer offset, the open edges and the edges of left-out
regions).

* Each node whose sphere reaches an envelope face gets that face's plane;
  the planes of parallel faces (within 2°) are merged, and two planes that
  meet at a reflex crease of the envelope (a bracket's inner corner, or a
  surface curving away, seen from the layer) form one cut that keeps the
  union of their half-spaces.
* A strut that lies in the envelope (both ends on it, its axis along it) is
  cut by one plane through its axis, shared by both of its halves, so the
  two hubs at its ends still meet in one (half) disc.
* Every other plane cuts a strut's piece only where it crosses it. A node
  with cuts, and both ends of a strut whose middle disc is cut, are built
  as hubs: every cut is a small boolean on one piece, never one on the
  whole lattice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

#: Faces of a hex (VTK order) and of a wedge: bottom, top, sides.
_HEX_FACES = [(0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
_WEDGE_FACES = [(0, 1, 2, -1), (3, 4, 5, -1), (0, 1, 4, 3), (1, 2, 5, 4), (2, 0, 3, 5)]
# Planes of faces closer than this are one plane; any larger angle keeps both, so that a sphere cut where a
# flat face meets a tilted one stays inside both (an average plane left 0.12 of a 0.9 sphere out of the flat face).
_MERGE_COS = np.cos(np.radians(2.0))


@dataclass
class TrimPlan:
    """The cuts of a lattice; a cut is a (k, 4) array of planes (normal, offset) keeping ∪ {x : n·x ≥ c}.

    Attributes
    ----------
    node_cuts : list of list of (k, 4) float
        Cuts of each node's sphere, per node (n,).
    strut_cuts : list of list of (k, 4) float
        Cuts of each strut's pieces (m,), its axis planes first.
    axis_planes : (m,) int
        How many of a strut's cuts are planes through its axis (one where it
        lies in an envelope face, two along an envelope edge).
    forced : (n,) bool
        Nodes that must be built as hubs.
    """

    node_cuts: list
    strut_cuts: list
    axis_planes: np.ndarray
    forced: np.ndarray
    stats: dict = field(default_factory=dict)

    def sphere_cuts(self, v: int, centre: np.ndarray, R: float, tol: float) -> list:
        """The cuts of node ``v`` that reach into its sphere (``centre`` (3,), radius ``R``)."""
        return [cut for cut in self.node_cuts[v] if sphere_crosses(cut, centre, R, tol)]


def envelope_faces(
    points: np.ndarray,
    hexes: np.ndarray,
    wedges: np.ndarray,
    kinds: tuple[str, ...] = ("surface", "outer", "side"),
    hex_layer=None,
    wedge_layer=None,
    layers: int = 1,
):
    """The cells' faces that no other cell shares.

    Parameters
    ----------
    points : (p, 3) float
    hexes : (h, 8) int
    wedges : (w, 6) int
    kinds : tuple of str
        Which faces to keep: ``surface`` (bottom faces of the first layer),
        ``outer`` (top faces of the last layer), ``side`` (every other).
    hex_layer, wedge_layer : (h,), (w,) int
    layers : int

    Returns
    -------
    corners : (f, 4) int
        Face corners, -1 padded for triangles.
    inward : (f, 3) float
        Unit normal pointing into the face's cell.
    """
    rows, cells_c, kind = [], [], []
    for cells, faces, layer in ((hexes, _HEX_FACES, hex_layer), (wedges, _WEDGE_FACES, wedge_layer)):
        if not len(cells):
            continue
        centre = points[cells].mean(axis=1)
        lay = np.zeros(len(cells), np.int64) if layer is None else np.asarray(layer)
        for j, f in enumerate(faces):
            idx = np.array([cells[:, i] if i >= 0 else np.full(len(cells), -1) for i in f]).T
            rows.append(idx)
            cells_c.append(centre)
            k = np.full(len(cells), "side", dtype=object)
            if j == 0:
                k[lay == 0] = "surface"
            elif j == 1:
                k[lay == layers - 1] = "outer"
            kind.append(k)
    if not rows:
        return np.zeros((0, 4), np.int64), np.zeros((0, 3))
    F = np.vstack(rows)
    C = np.vstack(cells_c)
    K = np.concatenate(kind)
    key = np.sort(F, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    keep = (counts[inv.ravel()] == 1) & np.isin(K, kinds)
    F, C = F[keep], C[keep]
    a, b, c = points[F[:, 0]], points[F[:, 1]], points[F[:, 2]]
    d = np.where((F[:, 3] >= 0)[:, None], points[np.maximum(F[:, 3], 0)], c)
    n = np.cross(c - a, d - b)  # the diagonals' cross product: a quad's mean normal
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    centroid = np.where((F[:, 3] >= 0)[:, None], (a + b + c + d) / 4, (a + b + c) / 3)
    n *= np.sign(np.einsum("ij,ij->i", C - centroid, n))[:, None]
    return F, n


def layer_envelope(cells, kinds: tuple[str, ...], layers: int, surface_faces: np.ndarray, open_edge: np.ndarray):
    """The faces to trim at: the whole surface, the outer offset, and the sides standing on the surface's open edges.

    Cells left out (thinned away, squeezed) leave notches in the layer. Their
    floor is still the part's surface, and a sphere next to one must not
    stand above it, so the surface is taken from the surface mesh, not from
    the cells kept. The notches' walls are faces of distorted cells, warped
    far from any plane, and lie inside the layer's room: they are not cut.

    Parameters
    ----------
    cells : cqcell.cells.Cells
    kinds : tuple of str
        ``surface``, ``outer``, ``side``, as in :func:`envelope_faces`.
    layers : int
    surface_faces : (s, 4) int
        The surface mesh's quads and triangles (-1 padded), into layer 0 of ``cells.points``.
    open_edge : (n,) bool
        Surface vertices on the surface's open edges.

    Returns
    -------
    corners : (f, 4) int
    inward : (f, 3) float
    """
    cell_kinds = tuple(k for k in kinds if k != "surface")
    corners, inward = envelope_faces(cells.points, cells.hexes, cells.wedges, cell_kinds, cells.hex_layer, cells.wedge_layer, layers)
    n = len(open_edge)
    if "side" in kinds and len(corners):
        valid = corners >= 0
        level = np.where(valid, corners // n, -1)
        outer = np.all(~valid | (level == len(cells.points) // n - 1), axis=1)
        on_edge = np.all(~valid | open_edge[np.where(valid, corners % n, 0)], axis=1)
        keep = outer | on_edge
        corners, inward = corners[keep], inward[keep]
    if "surface" not in kinds or not len(surface_faces):
        return corners, inward
    P = cells.points
    F = np.asarray(surface_faces, np.int64)
    a, b, c = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    d = np.where((F[:, 3] >= 0)[:, None], P[np.maximum(F[:, 3], 0)], c)
    nrm = np.cross(c - a, d - b)  # the surface mesh is wound towards its layer
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    return np.vstack([corners, F]), np.vstack([inward, nrm])


def _closest_on_faces(points: np.ndarray, corners: np.ndarray, q: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point (k, 3) and distance (k,) from each q[i] to the face faces[i] (a quad as two triangles)."""
    best_d = np.full(len(q), np.inf)
    best_p = np.zeros((len(q), 3))
    F = corners[faces]
    tri_sets = [(0, 1, 2), (0, 2, 3)]
    for t in tri_sets:
        valid = F[:, t[2]] >= 0
        if not valid.any():
            continue
        tri = np.stack([points[np.maximum(F[:, i], 0)] for i in t], axis=1)
        p = trimesh.triangles.closest_point(tri, q)
        d = np.linalg.norm(p - q, axis=1)
        better = valid & (d < best_d)
        best_d[better], best_p[better] = d[better], p[better]
    return best_p, best_d


#: A node this far behind an envelope face (in strut lengths, against the face's inward normal) is not in its cell.
_BEHIND = 0.05


def _own_faces(faces: np.ndarray, behind: np.ndarray) -> np.ndarray:
    """(j,) bool: the envelope faces a node takes its cuts from, of the ``faces`` (j, 4) its sphere reaches.

    Where a wall is thinner than two layers, the layers grown from its two
    sides are thinned until they nearly meet, and their outer faces lie back
    to back a gap apart (0.03 to 0.35 of a cell on a 3 mm wall at cell 3).
    A sphere on one side reaches the other side's faces, whose cells lie
    beyond them: their cuts would take away the node's own half, and the
    struts' middle discs with it. So a face the node lies behind
    (``behind``, (j,) bool) is left out, unless it shares an edge with a
    face the node does not lie behind: the far wing of a reflex crease, whose
    cut joins the near wing's.
    """
    keep = ~behind
    if keep.all() or not keep.any():
        return keep
    edges = {frozenset(e) for f in faces[keep] for e in zip(f[f >= 0], np.roll(f[f >= 0], -1))}
    for i in np.flatnonzero(behind).tolist():
        f = faces[i][faces[i] >= 0]
        keep[i] = any(frozenset(e) in edges for e in zip(f, np.roll(f, -1)))
    return keep


def _node_planes(
    v: np.ndarray, normals: np.ndarray, feet: np.ndarray, faces: np.ndarray, centroids: np.ndarray, points: np.ndarray
) -> list[np.ndarray]:
    """The cuts of one node from the envelope faces it reaches: merged planes, reflex creases joined into one cut.

    Parameters
    ----------
    v : (3,) float
    normals, feet : (j, 3) float
        Each face's inward normal and its point closest to ``v``.
    faces : (j, 4) int
        The faces' corners into ``points``, -1 padded for triangles.
    centroids : (j, 3) float
    points : (p, 3) float

    Notes
    -----
    Two planes form a reflex crease (a bracket's inner corner seen from the
    layer) where faces of theirs share an edge and each face, going away
    from that edge, leaves the other's kept side. The test is made at a
    shared edge only: at a hole's rim the top face meets each facet of the
    wall at a convex edge, though it passes behind the plane of a facet it
    does not touch, and joining them would keep a sphere standing out of the
    part.
    """
    groups: list[list[int]] = []
    for i in np.argsort(np.linalg.norm(feet - v, axis=1)):
        for g in groups:
            if normals[g[0]] @ normals[i] > _MERGE_COS:
                g.append(i)
                break
        else:
            groups.append([i])
    planes = []
    for g in groups:
        n = normals[g].mean(axis=0)
        n /= np.linalg.norm(n)
        planes.append((n, float(np.mean(feet[g] @ n))))
    group_of = np.empty(len(normals), np.int64)
    for k, g in enumerate(groups):
        group_of[g] = k
    pairs = []
    corner_sets = [set(f[f >= 0].tolist()) for f in faces]
    for a in range(len(faces)):
        for b in range(a + 1, len(faces)):
            ga, gb = int(group_of[a]), int(group_of[b])
            edge = corner_sets[a] & corner_sets[b]
            if ga == gb or len(edge) < 2:
                continue
            mid = points[list(edge)].mean(axis=0)
            # Each face's direction away from the edge, against the other's normal: both point into the
            # other's kept side at a convex edge, out of it at a reflex one. Measured from the edge, not from
            # the planes' offsets, as a warped cell face's plane need not pass through its own edge.
            into_a, into_b = centroids[a] - mid, centroids[b] - mid
            la, lb = np.linalg.norm(into_a), np.linalg.norm(into_b)
            if min(la, lb) <= 1e-12 * max(la, lb, 1e-300):
                continue  # a face collapsed onto the edge (a squeezed cell) points nowhere: its planes stay cut apart
            turn = planes[gb][0] @ into_a / la + planes[ga][0] @ into_b / lb
            if turn < -1e-6:
                pairs.append((ga, gb))
    label = _components(len(planes), pairs)
    return [np.array([np.r_[n, c] for (n, c), k in zip(planes, label) if k == g]) for g in np.unique(label)]


def _components(n: int, pairs) -> np.ndarray:
    """(n,) int: the connected component of each of n items joined by ``pairs``."""
    e = np.asarray(pairs, np.int64).reshape(-1, 2)
    return connected_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)), directed=False)[1]


def _snap(node_cuts: list, strut_cuts: list, length: float) -> None:
    """Make nearly equal planes equal, in place: a sliver between two planes 1e-4 apart defeats OCCT's booleans.

    Planes within 1e-3 of each other in normal (radians) and in offset (in
    strut lengths), as on one flat face of a part where one plane comes from
    a node and one from a strut's axis, become the first of them.
    """
    rows = [(lst, i, j) for cuts in (node_cuts, strut_cuts) for lst in cuts for i, c in enumerate(lst) for j in range(len(c))]
    if not rows:
        return
    P = np.array([lst[i][j] for lst, i, j in rows])
    key = np.c_[P[:, :3], P[:, 3] / length]
    label = _components(len(P), cKDTree(key).query_pairs(1e-3, output_type="ndarray"))
    first = np.full(label.max() + 1, len(P))
    np.minimum.at(first, label, np.arange(len(P)))
    for k in np.flatnonzero(first[label] != np.arange(len(P))).tolist():
        lst, i, j = rows[k]
        lst[i] = lst[i].copy()
        lst[i][j] = P[first[label[k]]]


def crosses(cut: np.ndarray, p0: np.ndarray, p1: np.ndarray, r0: float, r1: float, tol: float) -> bool:
    """Whether a cone or cylinder from ``p0`` (radius r0) to ``p1`` (r1) reaches into the region ``cut`` removes.

    The removed region is where every plane of the cut is crossed. Worked in
    plain floats: the trim plan and the hub unions ask it about 20,000 times
    on a plate, about one plane at a time (4.5 us a call, against 66 us with
    numpy on arrays of one row).
    """
    a, b = p0.tolist(), p1.tolist()
    ux, uy, uz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    norm = max(math.sqrt(ux * ux + uy * uy + uz * uz), 1e-300)
    for nx, ny, nz, c in cut.tolist():
        nu = (nx * ux + ny * uy + nz * uz) / norm
        s = math.sqrt(max(1 - nu * nu, 0.0))
        low0 = nx * a[0] + ny * a[1] + nz * a[2] - c - r0 * s
        low1 = nx * b[0] + ny * b[1] + nz * b[2] - c - r1 * s
        if min(low0, low1) >= -tol:
            return False
    return True


def sphere_crosses(cut: np.ndarray, c: np.ndarray, R: float, tol: float) -> bool:
    return bool(np.all(cut[:, :3] @ c - cut[:, 3] - R < -tol))


def _axis_pair(ca: np.ndarray, cb: np.ndarray, p0: np.ndarray, p1: np.ndarray, u: np.ndarray, length: float):
    """Planes (4,), (4,) of the cuts ``ca`` (at p0) and ``cb`` (at p1) that one envelope face holds with the strut in it, or None.

    Both ends lie on the plane and the axis runs along it. A cut of several
    planes (a reflex crease) offers each of its planes.
    """
    for pa in ca:
        if abs(pa[:3] @ u) >= 0.2 or abs(pa[:3] @ p0 - pa[3]) >= 0.2 * length:
            continue
        for pb in cb:
            if pa[:3] @ pb[:3] >= _MERGE_COS and abs(pb[:3] @ u) < 0.2 and abs(pb[:3] @ p1 - pb[3]) < 0.2 * length:
                return pa, pb
    return None


def trim_plan(
    cells,
    nodes: np.ndarray,
    struts: np.ndarray,
    radii_ends: np.ndarray,
    R: np.ndarray,
    layers: int,
    surface: tuple[np.ndarray, np.ndarray],
    kinds: tuple[str, ...] = ("surface", "outer", "side"),
) -> TrimPlan:
    """The cuts that keep the lattice inside its cells' envelope.

    Parameters
    ----------
    cells : cqcell.cells.Cells
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    R : (n,) float
        Sphere radius per node (zeros without spheres).
    layers : int
    surface : ((s, 4) int, (n,) bool)
        The surface mesh's faces, left-out cells' included, and its open-edge vertices (:func:`layer_envelope`).
    kinds : tuple of str
        Envelope faces to trim at (a skin's side is left out: there the nodes overlap the skin).
    """
    corners, inward = layer_envelope(cells, kinds, layers, *surface)
    n, m = len(nodes), len(struts)
    node_cuts: list = [[] for _ in range(n)]
    strut_cuts: list = [[] for _ in range(m)]
    in_env = np.zeros(m, np.int64)
    forced = np.zeros(n, bool)
    if not len(corners):
        return TrimPlan(node_cuts, strut_cuts, in_env, forced, {"envelope_faces": 0})
    pts = cells.points
    valid = corners >= 0
    centroid = np.einsum("fk,fkj->fj", valid, pts[np.maximum(corners, 0)]) / valid.sum(axis=1, keepdims=True)
    reach = np.max(np.where(valid, np.linalg.norm(pts[np.maximum(corners, 0)] - centroid[:, None], axis=2), 0), axis=1)
    length = np.linalg.norm(nodes[struts[:, 1]] - nodes[struts[:, 0]], axis=1)
    tol = 1e-6 * float(np.median(length))
    rnode = np.zeros(n)
    np.maximum.at(rnode, struts[:, 0], radii_ends[:, 0])
    np.maximum.at(rnode, struts[:, 1], radii_ends[:, 1])
    extent = np.maximum(R, rnode)  # what of a node can stand out: its sphere, or its struts' ends
    tree = cKDTree(centroid)
    cand = tree.query_ball_point(nodes, extent + reach.max() + tol)
    qi = np.repeat(np.arange(n), [len(c) for c in cand])
    fi = np.fromiter((f for c in cand for f in c), np.int64, count=len(qi))
    if len(qi):
        feet, dist = _closest_on_faces(pts, corners, nodes[qi], fi)
        hit = dist < extent[qi] - tol
        qi, fi, feet = qi[hit], fi[hit], feet[hit]
    order = np.argsort(qi, kind="stable")
    qi, fi, feet = qi[order], fi[order], feet[order]
    bounds = np.flatnonzero(np.r_[True, qi[1:] != qi[:-1], True]) if len(qi) else np.zeros(1, np.int64)
    behind = np.einsum("ij,ij->i", inward[fi], nodes[qi] - feet) < -_BEHIND * float(np.median(length))
    for b0, b1 in zip(bounds[:-1], bounds[1:]):
        v = int(qi[b0])
        keep = _own_faces(corners[fi[b0:b1]], behind[b0:b1])
        if not keep.any():
            continue
        f = fi[b0:b1][keep]
        node_cuts[v] = _node_planes(nodes[v], inward[f], feet[b0:b1][keep], corners[f], centroid[f], pts)
    # Struts: one axis plane for those in the envelope, then the ends' other planes where they cross.
    u = (nodes[struts[:, 1]] - nodes[struts[:, 0]]) / length[:, None]
    for k in np.flatnonzero([bool(node_cuts[a] or node_cuts[b]) for a, b in struts]).tolist():
        a, b = struts[k]
        p0, p1 = nodes[a], nodes[b]
        used_a, used_b = set(), set()  # positions in node_cuts[a], node_cuts[b] that became axis planes
        cuts = []
        for i, ca in enumerate(node_cuts[a]):
            for j, cb in enumerate(node_cuts[b]):
                if j in used_b:
                    continue
                pair = _axis_pair(ca, cb, p0, p1, u[k], length[k])
                if pair is None:
                    continue
                # The strut lies in the envelope. Where a reflex cut holds that plane, its other planes only
                # keep more than the axis plane does, so the whole cut is spent on it.
                pa, pb = pair
                w = pa[:3] + pb[:3]
                w -= (w @ u[k]) * u[k]
                w /= np.linalg.norm(w)
                cuts.append(np.r_[w, w @ p0][None])
                in_env[k] += 1
                used_a.add(i)
                used_b.add(j)
                break
        others = [c for i, c in enumerate(node_cuts[a]) if i not in used_a] + [c for j, c in enumerate(node_cuts[b]) if j not in used_b]
        cuts += [c for c in others if crosses(c, p0, p1, radii_ends[k, 0], radii_ends[k, 1], tol)]
        strut_cuts[k] = cuts
    _snap(node_cuts, strut_cuts, float(np.median(length)))
    forced[[v for v in range(n) if node_cuts[v]]] = True
    # A cut through a strut's middle disc needs both halves in hubs, cut alike.
    mid = 0.5 * (nodes[struts[:, 0]] + nodes[struts[:, 1]])
    for k in range(m):
        if not strut_cuts[k]:
            continue
        r_mid = 0.5 * (radii_ends[k, 0] + radii_ends[k, 1])
        if in_env[k] > 0 or any(crosses(c, mid[k] - 1e-9 * u[k], mid[k] + 1e-9 * u[k], r_mid, r_mid, tol) for c in strut_cuts[k]):
            forced[struts[k]] = True
    stats = {
        "envelope_faces": int(len(corners)),
        "trimmed_nodes": int(sum(bool(c) for c in node_cuts)),
        "struts_in_envelope": int(np.count_nonzero(in_env)),
        "struts_cut": int(sum(bool(c) for c in strut_cuts)),
        "nodes_built_as_hubs": int(forced.sum()),
    }
    return TrimPlan(node_cuts, strut_cuts, in_env, forced, stats)
