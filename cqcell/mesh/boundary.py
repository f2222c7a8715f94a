"""Partition boundaries, their corners, and the mesh nodes they share (thesis §3.3, §3.6).

The thesis meshes each partition on its own and then matches the boundary
points of neighbouring partitions, averaging equal counts and combining
points from the start of the boundary when the counts differ. Here the same
matching is done once, before the partitions are meshed: every boundary line
between two corners is divided into ``round(length / L)`` equal pieces and
both partitions use exactly those nodes. Corners take precedence (they are the
line ends), the mesh conforms across partitions by construction, and the
triangles the thesis gets from unequal counts appear only where the grid
meets the boundary at an angle.

A corner is an end of a boundary line: a vertex where three or more
partitions meet, where a partition boundary meets the surface edge, or where
a boundary line turns by more than ``corner_angle``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..surface.sampling import SampleKind
from ..surface.topology import Surface


@dataclass(frozen=True, eq=False)
class BoundaryNodes:
    """Nodes on partition boundaries, shared by the partitions on both sides.

    Attributes
    ----------
    points : (b, 3) float
    kind : (b,) int8
        :class:`SampleKind` of the host (vertex or edge).
    ref : (b,) int
        Host vertex or edge.
    t : (b,) float
        Parameter along the host edge from ``edges[ref, 0]`` (0 for vertices).
    is_corner : (b,) bool
    chains : list of (k,) int
        Node indices of every boundary line, corner to corner.
    on_surface_edge : (b,) bool
        Node lies on the surface's own boundary.
    vertex_node : dict
        Surface vertex -> node.
    edge_nodes : dict
        Surface edge -> list of (t, node), sorted by t.
    chain_lengths : (c,) float
        Length of each boundary line along the surface.
    fewest_pieces : (c,) int
        Fewest segments each line takes: 3 on a closed loop, 2 on lines that share both ends.
    """

    points: np.ndarray
    kind: np.ndarray
    ref: np.ndarray
    t: np.ndarray
    is_corner: np.ndarray
    chains: list[np.ndarray]
    on_surface_edge: np.ndarray
    vertex_node: dict[int, int]
    edge_nodes: dict[int, list[tuple[float, int]]]
    chain_lengths: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fewest_pieces: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def on_surface_edge(surface: Surface, kind: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """(n,) bool: points on a surface vertex or edge (``kind``, ``ref`` as in Samples) that lie on the surface's own boundary."""
    on_v = np.zeros(len(surface.vertices), dtype=bool)
    on_v[surface.edges[surface.boundary_edges].ravel()] = True
    out = np.zeros(len(kind), dtype=bool)
    out[kind == SampleKind.VERTEX] = on_v[ref[kind == SampleKind.VERTEX]]
    out[kind == SampleKind.EDGE] = surface.boundary_edges[ref[kind == SampleKind.EDGE]]
    return out


def partition_edges(surface: Surface, labels: np.ndarray) -> np.ndarray:
    """(e,) bool: edges on the surface boundary or between two partitions."""
    ef = surface.edge_faces
    inner = ef[:, 1] >= 0
    out = ~inner.copy()
    out[inner] = labels[ef[inner, 0]] != labels[ef[inner, 1]]
    return out


def find_corners(surface: Surface, labels: np.ndarray, on_pb: np.ndarray, corner_angle: float, window: float = 0.0) -> np.ndarray:
    """(v,) bool: vertices that end a boundary line.

    Parameters
    ----------
    surface : Surface
    labels : (f,) int
    on_pb : (e,) bool
        Edges on a partition or surface boundary.
    corner_angle : float
        A line turning by more than this (radians) ends there.
    window : float
        Arc length on either side over which the turn is measured. A boundary
        that follows the STL's triangle edges zig-zags at every vertex; over a
        window of about the cell side, only its real turns remain. 0 measures
        each vertex against its two edges.
    """
    nv = len(surface.vertices)
    e = surface.edges[on_pb]
    degree = np.bincount(e.ravel(), minlength=nv)
    corner = (degree > 0) & (degree != 2)
    # Three or more partitions around a vertex.
    vf = surface.vertex_faces.tocoo()
    pairs = np.unique(np.stack([vf.row, labels[vf.col]], 1), axis=0)
    n_parts = np.bincount(pairs[:, 0], minlength=nv)
    on_surface_boundary = np.zeros(nv, dtype=bool)
    on_surface_boundary[surface.edges[surface.boundary_edges].ravel()] = True
    corner |= (degree > 0) & (n_parts >= 3)
    corner |= on_surface_boundary & (n_parts >= 2)
    # Sharp turns along each line between those corners.
    v = surface.vertices
    turns = corner.copy()
    for cv, _ in _walk_chains(surface, on_pb, turns):
        pts = v[cv]
        if len(pts) < 3:
            continue
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        closed = cv[0] == cv[-1]
        angle = np.zeros(len(cv))
        # A closed loop without corners starts at an arbitrary vertex, which is measured too.
        for i in range(0 if closed and not corner[cv[0]] else 1, len(cv) - 1):
            if not closed and min(s[i], s[-1] - s[i]) < window:
                continue  # a corner this near an end would leave a line shorter than the window
            w = max(window, min(seg[i - 1], seg[i]))  # seg[-1] closes the loop when i == 0
            behind = _along(pts, s, s[i] - w, closed)
            ahead = _along(pts, s, s[i] + w, closed)
            d1, d2 = pts[i] - behind, ahead - pts[i]
            c = d1 @ d2 / (np.linalg.norm(d1) * np.linalg.norm(d2) + 1e-300)
            angle[i] = np.arccos(np.clip(c, -1, 1))
        if closed and not corner[cv[0]]:
            # A loop's arbitrary start may sit inside a run of turning vertices (a square's corner when the
            # loop starts there): start it at its straightest vertex instead, so no run is cut in two.
            k = int(np.argmin(angle[:-1]))
            cv = cv[k:-1] + cv[:k] + [cv[k]]
            angle = np.concatenate([angle[k:-1], angle[:k], [angle[k]]])
            pts = v[cv]
            s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        # The sharpest vertex of each run over the limit (neighbours within the window) ends the line.
        over = angle > corner_angle
        if closed and over[0]:
            corner[cv[0]] = True
        i = 1
        while i < len(cv) - 1:
            if over[i]:
                j = i
                while j + 1 < len(cv) - 1 and over[j + 1] and s[j + 1] - s[j] <= window:
                    j += 1
                corner[cv[i + int(np.argmax(angle[i : j + 1]))]] = True
                i = j + 1
            else:
                i += 1
    return corner


def _along(pts: np.ndarray, s: np.ndarray, t: float, closed: bool) -> np.ndarray:
    """Point at arc length ``t`` on a polyline (wrapped if closed, clamped if open)."""
    total = s[-1]
    t = t % total if closed and total > 0 else min(max(t, 0.0), total)
    j = int(np.clip(np.searchsorted(s, t, side="right") - 1, 0, len(pts) - 2))
    seg = s[j + 1] - s[j]
    f = (t - s[j]) / seg if seg > 0 else 0.0
    return (1 - f) * pts[j] + f * pts[j + 1]


def _walk_chains(surface: Surface, on_pb: np.ndarray, corner: np.ndarray) -> list[tuple[list[int], list[int]]]:
    """Split the boundary graph at corners into (vertices, edges) chains."""
    eidx = np.flatnonzero(on_pb)
    inc: dict[int, list[tuple[int, int]]] = {}
    for ei in eidx.tolist():
        a, b = surface.edges[ei].tolist()
        inc.setdefault(a, []).append((b, ei))
        inc.setdefault(b, []).append((a, ei))
    used: set[int] = set()
    chains: list[tuple[list[int], list[int]]] = []

    def walk(start: int, first_edge: int, nxt: int) -> tuple[list[int], list[int]]:
        verts, edges = [start], [first_edge]
        used.add(first_edge)
        cur = nxt
        while not corner[cur]:
            verts.append(cur)
            options = [(w, ei) for w, ei in inc[cur] if ei not in used]
            if not options:
                break
            w, ei = options[0]
            used.add(ei)
            edges.append(ei)
            cur = w
        verts.append(cur)
        return verts, edges

    for c in sorted(inc):
        if not corner[c]:
            continue
        for w, ei in sorted(inc[c]):
            if ei not in used:
                chains.append(walk(c, ei, w))
    # Closed loops without any corner: the smallest vertex becomes one.
    for ei in eidx.tolist():
        if ei in used:
            continue
        a, b = surface.edges[ei].tolist()
        corner[a] = True
        chains.append(walk(a, ei, b))
    return chains


def boundary_nodes(
    surface: Surface,
    labels: np.ndarray,
    cell_size: float,
    corner_angle: float = np.radians(35.0),
    pieces: np.ndarray | None = None,
) -> BoundaryNodes:
    """Place the shared mesh nodes on every partition boundary line.

    Parameters
    ----------
    surface : Surface
    labels : (f,) int
        Partition of each face.
    cell_size : float
        Target element side L.
    corner_angle : float
        A boundary line turning by more than this (radians) at a vertex ends there.
    pieces : (c,) int or None
        Segments per boundary line, in the order of ``BoundaryNodes.chains``
        (an interval assignment); None divides each line into pieces about L long.

    Returns
    -------
    BoundaryNodes
    """
    on_pb = partition_edges(surface, labels)
    corner = find_corners(surface, labels, on_pb, corner_angle, window=cell_size)
    chains_v = _walk_chains(surface, on_pb, corner)
    v = surface.vertices
    E = surface.edges

    points: list[np.ndarray] = []
    kind: list[int] = []
    ref: list[int] = []
    tpar: list[float] = []
    is_corner: list[bool] = []
    vertex_node: dict[int, int] = {}
    edge_nodes: dict[int, list[tuple[float, int]]] = {}

    def vertex_id(x: int, as_corner: bool) -> int:
        if x not in vertex_node:
            vertex_node[x] = len(points)
            points.append(v[x])
            kind.append(SampleKind.VERTEX)
            ref.append(x)
            tpar.append(0.0)
            is_corner.append(as_corner)
        return vertex_node[x]

    # Pieces per chain; chains that share both ends get at least two so no 2-gon appears.
    ends = [tuple(sorted((cv[0], cv[-1]))) for cv, _ in chains_v]
    lengths = [float(np.sum(np.linalg.norm(v[cv[1:]] - v[cv[:-1]], axis=1))) for cv, _ in chains_v]
    fewest = [3 if cv[0] == cv[-1] else 2 if ends.count(ends[k]) > 1 else 1 for k, (cv, _) in enumerate(chains_v)]
    if pieces is None:
        pieces = [max(f, int(round(length / cell_size))) for f, length in zip(fewest, lengths)]
    elif len(pieces) != len(chains_v) or any(int(n) < f for n, f in zip(pieces, fewest)):
        raise ValueError("pieces must give every boundary line at least as many segments as it needs")

    chains: list[np.ndarray] = []
    for (cv, ce), length, n in zip(chains_v, lengths, pieces):
        ids = [vertex_id(cv[0], True)]
        seg = np.linalg.norm(v[cv[1:]] - v[cv[:-1]], axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        for k in range(1, n):
            s = k * length / n
            j = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
            a, b = cv[j], cv[j + 1]
            loc = (s - cum[j]) / seg[j] if seg[j] > 0 else 0.0
            ei = ce[j]
            if loc < 1e-9:
                ids.append(vertex_id(a, False))
                continue
            if loc > 1 - 1e-9:
                ids.append(vertex_id(b, False))
                continue
            t = loc if E[ei, 0] == a else 1.0 - loc
            node = len(points)
            points.append((1 - loc) * v[a] + loc * v[b])
            kind.append(SampleKind.EDGE)
            ref.append(ei)
            tpar.append(t)
            is_corner.append(False)
            edge_nodes.setdefault(ei, []).append((t, node))
            ids.append(node)
        ids.append(vertex_id(cv[-1], True))
        chains.append(np.array(ids, dtype=np.int64))
    for lst in edge_nodes.values():
        lst.sort()

    kind_a = np.array(kind, dtype=np.int8)
    ref_a = np.array(ref, dtype=np.int64)
    on_edge = on_surface_edge(surface, kind_a, ref_a)
    return BoundaryNodes(
        points=np.array(points).reshape(-1, 3),
        kind=kind_a,
        ref=ref_a,
        t=np.array(tpar),
        is_corner=np.array(is_corner, dtype=bool),
        chains=chains,
        on_surface_edge=on_edge,
        chain_lengths=np.array(lengths),
        fewest_pieces=np.array(fewest, dtype=np.int64),
        vertex_node=vertex_node,
        edge_nodes=edge_nodes,
    )


def loop_nodes(loop: np.ndarray, surface: Surface, nodes: BoundaryNodes) -> list[int]:
    """Boundary nodes met walking a partition's boundary loop of surface vertices.

    Parameters
    ----------
    loop : (k,) int
        Surface vertices of a closed loop, in the partition's winding direction.

    Returns
    -------
    list of int
        Node indices in walking order, each once.
    """
    out: list[int] = []
    edge_of = _edge_lookup(surface)
    k = len(loop)
    for i in range(k):
        a, b = int(loop[i]), int(loop[(i + 1) % k])
        if a in nodes.vertex_node:
            out.append(nodes.vertex_node[a])
        ei = edge_of[(min(a, b), max(a, b))]
        on = nodes.edge_nodes.get(ei, [])
        if surface.edges[ei, 0] != a:
            on = on[::-1]
        out.extend(n for _, n in on)
    return out


def _edge_lookup(surface: Surface) -> dict[tuple[int, int], int]:
    cache = surface._cache
    if "edge_lookup" not in cache:
        cache["edge_lookup"] = {(int(a), int(b)): i for i, (a, b) in enumerate(surface.edges.tolist())}
    return cache["edge_lookup"]
