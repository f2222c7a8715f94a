"""Partition a surface by normal angle (thesis §3.3).

Regions grow from a seed face; a face joins while its normal stays within the
angle criterion of the region's reference normal, which starts as the seed's
normal. Greedy seeding (the thesis's rule) is followed by a few rounds of
re-seeding each region at the face nearest its mean normal and growing all
regions again at once, which balances their sizes without breaking the
criterion. Regions that are not topological disks (they would wrap around a
cone, a sphere or a torus and fold when flattened) are split until they are.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..surface.topology import Surface, boundary_loops, edge_table


@dataclass(frozen=True, eq=False)
class Partitions:
    """Faces grouped into partitions.

    Attributes
    ----------
    labels : (f,) int
        Partition of each face, numbered 0..k-1 in order of their first face.
    count : int
    """

    labels: np.ndarray
    count: int

    def faces_of(self, p: int) -> np.ndarray:
        return np.flatnonzero(self.labels == p)


def _neighbours(surface: Surface) -> list[list[int]]:
    adj: list[list[int]] = [[] for _ in range(len(surface.faces))]
    for a, b in surface.face_adjacency.tolist():
        adj[a].append(b)
        adj[b].append(a)
    return adj


_DIGITS = 9  # normal dot products are compared at this precision, so that rounding noise never breaks a tie


def _q(x) -> float:
    """A dot product rounded to :data:`_DIGITS`: faces of equal normal (up to noise) tie and go in index order."""
    return round(float(x), _DIGITS)


def _nearest(normals: np.ndarray, direction: np.ndarray) -> int:
    """Index of the row of ``normals`` nearest ``direction``, the first among (noise-)equal ones."""
    return int(np.argmax(np.round(normals @ direction, _DIGITS)))


def _grow(
    normals: np.ndarray,
    areas: np.ndarray,
    adj: list[list[int]],
    seeds: list[int],
    cos_limit: float,
) -> np.ndarray:
    """Grow regions from seeds at once, nearest-normal first; unclaimed faces seed new regions."""
    f = len(normals)
    labels = np.full(f, -1, dtype=np.int64)
    refs: list[np.ndarray] = []
    heap: list[tuple[float, int, int]] = []

    def push_region(seed: int) -> None:
        r = len(refs)
        refs.append(normals[seed])
        labels[seed] = r
        for g in adj[seed]:
            heapq.heappush(heap, (-_q(normals[g] @ refs[r]), g, r))

    for s in seeds:
        if labels[s] < 0:
            push_region(s)
    while True:
        while heap:
            negdot, g, r = heapq.heappop(heap)
            if labels[g] >= 0 or -negdot < _q(cos_limit):
                continue
            labels[g] = r
            for h in adj[g]:
                if labels[h] < 0:
                    heapq.heappush(heap, (-_q(normals[h] @ refs[r]), h, r))
        free = np.flatnonzero(labels < 0)
        if free.size == 0:
            return labels
        push_region(int(free[0]))


def _relabel(labels: np.ndarray) -> np.ndarray:
    """Number regions in order of their first face; splits disconnected regions apart."""
    _, first = np.unique(labels, return_index=True)
    order = np.argsort(first)
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    _, inv = np.unique(labels, return_inverse=True)
    return rank[inv]


def _components(surface: Surface, labels: np.ndarray) -> np.ndarray:
    """Split each label into its edge-connected components."""
    adj = surface.face_adjacency
    same = labels[adj[:, 0]] == labels[adj[:, 1]]
    a, b = adj[same, 0], adj[same, 1]
    f = len(labels)
    g = coo_matrix((np.ones(len(a)), (a, b)), shape=(f, f))
    _, comp = connected_components(g, directed=False)
    return _relabel(comp)


def is_disk(faces: np.ndarray) -> bool:
    """True when the faces form one topological disk (Euler characteristic 1, one boundary loop)."""
    edges, face_edges, counts = edge_table(faces)
    n_vertices = len(np.unique(faces))
    chi = n_vertices - len(edges) + len(faces)
    if chi != 1:
        return False
    return len(boundary_loops(faces, face_edges, counts == 1)) == 1


PLANAR = np.radians(0.5)
"""Faces whose normals lie this close to their region's mean normal are its plane."""
FLAT_SHARE = 0.6
"""A region with holes counts as a plate when this share of its area is plane and the rest rolls off gently.

A pocketed box's top round its pocket, with the halves of the 2 mm fillets along both its edges, is 73 % plane;
at 80 % it was cut into two disks that reached down the pocket's walls, meshed as fans of slivers.
"""
ROLL_OFF = np.radians(60.0)
"""How far the rest may turn from the plane: the halves of the fillets along its edges and holes (up to 45 degrees)."""


def is_planar_with_holes(surface: Surface, members: np.ndarray) -> bool:
    """True when the faces ``members`` (k,) int form a plane with holes: one outer loop, genus 0.

    The plane may keep the halves of the fillets around its edges and holes
    (:data:`FLAT_SHARE`, :data:`ROLL_OFF`): the polycube-like clusters give
    each half of a fillet to the face it turns from. Cut into disks, a
    filleted block's top of 40 x 30 mm with two holes became four disks and
    66 % of its cells triangles at L = 5.
    """
    n = surface.normals[members]
    a = surface.areas[members]
    mean = (n * a[:, None]).sum(axis=0)
    mean /= np.linalg.norm(mean) or 1.0
    cos = n @ mean
    if np.min(cos) < np.cos(ROLL_OFF) or a[cos >= np.cos(PLANAR)].sum() < FLAT_SHARE * a.sum():
        return False
    faces = surface.faces[members]
    edges, face_edges, counts = edge_table(faces)
    loops = len(boundary_loops(faces, face_edges, counts == 1))
    chi = len(np.unique(faces)) - len(edges) + len(faces)
    return loops >= 2 and chi == 2 - loops


def _split_until_disks(surface: Surface, labels: np.ndarray) -> np.ndarray:
    """Cut every non-disk region in two along its principal axis until all are disks or planes with holes."""
    centroids = surface.vertices[surface.faces].mean(axis=1)
    labels = labels.copy()
    todo = list(range(labels.max() + 1))
    next_label = labels.max() + 1
    while todo:
        r = todo.pop()
        members = np.flatnonzero(labels == r)
        if members.size <= 1 or is_disk(surface.faces[members]) or is_planar_with_holes(surface, members):
            continue
        pts = centroids[members]
        centred = pts - pts.mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        proj = centred @ axis
        upper = members[proj > np.median(proj)]
        if upper.size == 0 or upper.size == members.size:
            continue
        labels[upper] = next_label
        sub = _components(surface, labels)
        # Each half may itself fall apart; give every piece its own label and recheck.
        labels = sub
        todo = list(range(labels.max() + 1))
        next_label = labels.max() + 1
    return labels


def _merge_compatible(surface: Surface, labels: np.ndarray, cos_limit: float) -> np.ndarray:
    """Join neighbouring regions whose union still has a face within the criterion of every face.

    Greedy seeding from one corner over-splits smooth surfaces; the union test
    takes, as the union's seed, its face nearest the area-weighted mean normal
    (a face, as in the thesis: the mean itself would let a sharp crease into
    one partition).
    """
    normals, areas = surface.normals, surface.areas
    adj = surface.face_adjacency
    labels = labels.copy()
    while True:
        la, lb = labels[adj[:, 0]], labels[adj[:, 1]]
        cross = la != lb
        pairs = np.unique(np.sort(np.stack([la[cross], lb[cross]], 1), axis=1), axis=0)
        best = None
        for a, b in pairs.tolist():
            members = np.flatnonzero((labels == a) | (labels == b))
            n = normals[members]
            mean = (n * areas[members, None]).sum(axis=0)
            mean /= np.linalg.norm(mean) or 1.0
            seed = n[_nearest(n, mean)]
            worst = _q(np.min(n @ seed))
            if worst >= _q(cos_limit) and (best is None or worst > best[0]):
                best = (worst, a, b)
        if best is None:
            return labels
        labels[labels == best[2]] = best[1]


def _reseed(normals, areas, adj, labels, cos_limit, rounds):
    """Regrow all regions at once from the face nearest each region's mean normal, up to ``rounds`` times."""
    for _ in range(rounds):
        seeds = []
        for r in range(labels.max() + 1):
            members = np.flatnonzero(labels == r)
            if members.size == 0:
                continue
            mean = (normals[members] * areas[members, None]).sum(axis=0)
            mean /= np.linalg.norm(mean) or 1.0
            seeds.append(int(members[_nearest(normals[members], mean)]))
        new = _grow(normals, areas, adj, seeds, cos_limit)
        if new.max() == labels.max() and np.array_equal(new, labels):
            break
        labels = new
    return labels


def partition(surface: Surface, angle_criterion: float, refine: int = 4) -> Partitions:
    """Divide a surface into regions of similar normal that each flatten without folding.

    Parameters
    ----------
    surface : Surface
    angle_criterion : float
        Largest angle in radians between any face normal and its region's reference normal.
    refine : int
        Rounds of re-seeding at the face nearest each region's mean normal.

    Returns
    -------
    Partitions
    """
    if not angle_criterion > 0:
        raise ValueError("angle_criterion must be positive")
    normals, areas = surface.normals, surface.areas
    adj = _neighbours(surface)
    cos_limit = float(np.cos(angle_criterion))
    labels = _grow(normals, areas, adj, [0], cos_limit)
    labels = _reseed(normals, areas, adj, labels, cos_limit, refine)
    labels = _merge_compatible(surface, labels, cos_limit)
    labels = _components(surface, labels)
    labels = _split_until_disks(surface, labels)
    labels = _relabel(labels)
    return Partitions(labels=labels, count=int(labels.max()) + 1)


def merge_small(surface: Surface, parts: Partitions, min_area: float) -> Partitions:
    """Merge partitions smaller than ``min_area`` into the neighbour they share most boundary with.

    A merge is kept only when the result is still a disk. Tiny partitions
    give slivers between partition boundaries, which no grid can mesh well.
    """
    labels = parts.labels.copy()
    areas = surface.areas
    changed = True
    while changed:
        changed = False
        region_area = np.bincount(labels, weights=areas)
        for r in np.argsort(region_area):
            if region_area[r] >= min_area or region_area[r] == 0:
                continue
            ef = surface.edge_faces
            inner = ef[:, 1] >= 0
            la, lb = labels[ef[inner, 0]], labels[ef[inner, 1]]
            lengths = np.linalg.norm(np.diff(surface.vertices[surface.edges[inner]], axis=1)[:, 0], axis=1)
            touching = (la == r) ^ (lb == r)
            other = np.where(la[touching] == r, lb[touching], la[touching])
            if other.size == 0:
                continue
            shared = np.bincount(other, weights=lengths[touching])
            for q in np.argsort(-shared):
                if shared[q] <= 0:
                    break
                trial = np.where(labels == r, q, labels)
                if is_disk(surface.faces[trial == q]):
                    labels = trial
                    changed = True
                    break
            if changed:
                break
    labels = _relabel(labels)
    return Partitions(labels=labels, count=int(labels.max()) + 1)
