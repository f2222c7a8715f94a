"""The lattice graph: template struts mapped into every cell, deduplicated across cells.

A strut shared by two cells must exist once: duplicate coincident struts break
every boolean kernel. Nodes are merged within a tolerance of the cell size,
then struts are made unique by their sorted node pair.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..cells import Cells
from ..geometry import cluster_points, segment_segment_distance
from .mapping import map_cells
from .templates import CellPattern, Template

# Cell faces as the parametric test that a template node lies on them.
_HEX_FACES = {  # side faces are numbered like the surface element's edges k -> k+1
    "side0": lambda p: np.isclose(p[:, 1], 0),
    "side1": lambda p: np.isclose(p[:, 0], 1),
    "side2": lambda p: np.isclose(p[:, 1], 1),
    "side3": lambda p: np.isclose(p[:, 0], 0),
    "bottom": lambda p: np.isclose(p[:, 2], 0),
    "top": lambda p: np.isclose(p[:, 2], 1),
}
_WEDGE_FACES = {
    "side0": lambda p: np.isclose(p[:, 1], 0),
    "side1": lambda p: np.isclose(p[:, 0] + p[:, 1], 1),
    "side2": lambda p: np.isclose(p[:, 0], 0),
    "bottom": lambda p: np.isclose(p[:, 2], 0),
    "top": lambda p: np.isclose(p[:, 2], 1),
}


# Template face on side j (nodes j -> j+1) of the surface element, for each offset side.
# Cells reverse the base when the offset runs against the winding (hexes) or with it
# (wedges, whose VTK base turns away from the top); see cqcell.cells.
_SIDE_MAPS = {
    1: (["side0", "side1", "side2", "side3"], ["side1", "side0", "side2"]),
    -1: (["side2", "side1", "side0", "side3"], ["side0", "side1", "side2"]),
}


@dataclass(eq=False)
class LatticeGraph:
    """Nodes and struts of the whole lattice.

    Attributes
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    relative_radii : (m,) float
        Template radius factor of each strut.
    height : (n,) float
        Position across the layers, 0 on the surface and 1 on the outermost offset.
    on_boundary : (n,) bool
        Node lies on the lattice's outer boundary.
    layer : (m,) int
        Cell layer of each strut.
    dropped_zero_length : int
    owners : (k, 2) int
        (strut, surface element) for every cell that holds the strut; elements
        are numbered quads first, then triangles, as in the surface mesh.
    radii : (m,) float
        Strut radii once a diameter is assigned.
    radii_ends : (m, 2) float
        Radius at each end (equal for constant diameters; cones when graded).
    """

    nodes: np.ndarray
    struts: np.ndarray
    relative_radii: np.ndarray
    height: np.ndarray
    on_boundary: np.ndarray
    layer: np.ndarray
    dropped_zero_length: int = 0
    owners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    radii_ends: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def lengths(self) -> np.ndarray:
        return np.linalg.norm(self.nodes[self.struts[:, 0]] - self.nodes[self.struts[:, 1]], axis=1)

    def degree(self) -> np.ndarray:
        return np.bincount(self.struts.ravel(), minlength=len(self.nodes))

    def keeping(self, keep: np.ndarray) -> LatticeGraph:
        """The graph with only the struts where ``keep`` (m,) bool is true, and the nodes they use."""
        struts = self.struts[keep]
        used = np.unique(struts)
        remap = np.full(len(self.nodes), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        new_index = np.full(len(self.struts), -1, dtype=np.int64)
        new_index[keep] = np.arange(int(np.count_nonzero(keep)))
        owners = self.owners[keep[self.owners[:, 0]]] if len(self.owners) else self.owners
        owners = np.column_stack([new_index[owners[:, 0]], owners[:, 1]]) if len(owners) else owners
        return LatticeGraph(
            nodes=self.nodes[used],
            struts=remap[struts],
            relative_radii=self.relative_radii[keep],
            height=self.height[used],
            on_boundary=self.on_boundary[used],
            layer=self.layer[keep],
            dropped_zero_length=self.dropped_zero_length,
            owners=owners,
            radii=self.radii[keep] if len(self.radii) else self.radii,
            radii_ends=self.radii_ends[keep] if len(self.radii_ends) else self.radii_ends,
        )

    def elements_of(self, struts: np.ndarray) -> np.ndarray:
        """(e,) int: the surface elements whose cells hold any of ``struts`` (k,) int."""
        hit = np.isin(self.owners[:, 0], struts)
        return np.unique(self.owners[hit, 1])


def _exterior_sides(quads: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q, 4), (t, 3) bool: element sides used by one element (the surface mesh boundary)."""
    sides = [np.stack([el, np.roll(el, -1, axis=1)], 2).reshape(-1, 2) for el in (quads, tris) if len(el)]
    key = np.sort(np.concatenate(sides), axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    once = counts[inv.ravel()] == 1
    nq = 4 * len(quads)
    return once[:nq].reshape(-1, 4), once[nq:].reshape(-1, 3)


def _cell_nodes(cells_pts, conn, layer_of, element_of, pattern: CellPattern, faces, exterior_sides, n_layers, side_map):
    """Mapped nodes, their boundary flags and heights for one cell kind."""
    k = len(conn)
    p = len(pattern.nodes)
    mapped = map_cells(cells_pts, conn, pattern.nodes).reshape(-1, 3)
    on = {name: test(pattern.nodes) for name, test in faces.items()}
    boundary = np.zeros((k, p), dtype=bool)
    ext = exterior_sides[element_of]
    for j, name in enumerate(side_map):
        boundary |= ext[:, j : j + 1] & on[name][None, :]
    boundary |= (layer_of == 0)[:, None] & on["bottom"][None, :]
    boundary |= (layer_of == n_layers - 1)[:, None] & on["top"][None, :]
    height = (layer_of[:, None] + pattern.nodes[None, :, 2]) / n_layers
    return mapped, boundary.ravel(), height.ravel()


def build_graph(cells: Cells, template: Template, quads: np.ndarray, tris: np.ndarray, n_layers: int, cell_size: float) -> LatticeGraph:
    """Insert the template into every cell and deduplicate across cells.

    Parameters
    ----------
    cells : Cells
    template : Template
    quads, tris : arrays
        The surface mesh elements the cells stand on (for the outer boundary).
    n_layers : int
    cell_size : float
        Sets the merge tolerance (1e-7 of it).

    Returns
    -------
    LatticeGraph
    """
    ext_q, ext_t = _exterior_sides(quads, tris)
    hex_map, wedge_map = _SIDE_MAPS[cells.side]
    parts_nodes, parts_bnd, parts_h, parts_struts, parts_rel, parts_layer, parts_elem = [], [], [], [], [], [], []
    offset = 0
    for conn, layer_of, elem_of, first_elem, pattern, faces, ext, side_map in (
        (cells.hexes, cells.hex_layer, cells.hex_element, 0, template.hex, _HEX_FACES, ext_q, hex_map),
        (cells.wedges, cells.wedge_layer, cells.wedge_element, len(quads), template.prism, _WEDGE_FACES, ext_t, wedge_map),
    ):
        if len(conn) == 0:
            continue
        m, b, h = _cell_nodes(cells.points, conn, layer_of, elem_of, pattern, faces, ext, n_layers, side_map)
        p = len(pattern.nodes)
        s = (np.arange(len(conn))[:, None, None] * p + pattern.struts[None]).reshape(-1, 2) + offset
        parts_nodes.append(m)
        parts_bnd.append(b)
        parts_h.append(h)
        parts_struts.append(s)
        parts_rel.append(np.tile(pattern.radii, len(conn)))
        parts_layer.append(np.repeat(layer_of, len(pattern.struts)))
        parts_elem.append(np.repeat(elem_of + first_elem, len(pattern.struts)))
        offset += len(m)
    allnodes = np.vstack(parts_nodes)
    first, index_map = cluster_points(allnodes, 1e-7 * cell_size)
    nodes = allnodes[first]
    bnd = np.zeros(len(nodes), dtype=bool)
    np.logical_or.at(bnd, index_map, np.concatenate(parts_bnd))
    height = np.zeros(len(nodes))
    height[index_map] = np.concatenate(parts_h)
    struts = index_map[np.vstack(parts_struts)]
    rel = np.concatenate(parts_rel)
    layer = np.concatenate(parts_layer)
    elem = np.concatenate(parts_elem)
    zero = struts[:, 0] == struts[:, 1]
    struts, rel, layer, elem = struts[~zero], rel[~zero], layer[~zero], elem[~zero]
    key = np.sort(struts, axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    rel_u = np.zeros(len(uniq))
    np.maximum.at(rel_u, inv, rel)
    layer_u = np.full(len(uniq), np.iinfo(np.int64).max)
    np.minimum.at(layer_u, inv, layer)
    return LatticeGraph(
        nodes=nodes,
        struts=uniq,
        relative_radii=rel_u,
        height=height,
        on_boundary=bnd,
        layer=layer_u,
        dropped_zero_length=int(np.count_nonzero(zero)),
        owners=np.unique(np.stack([inv, elem], axis=1), axis=0),
    )


@dataclass(frozen=True)
class GraphReport:
    components: int
    shortest_strut: float
    dangling_inside: int
    dangling_on_boundary: int
    crossing_pairs: int
    dropped_zero_length: int

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def check_graph(g: LatticeGraph, radius: np.ndarray | None = None) -> GraphReport:
    """Connectivity, shortest strut, dangling ends and crossings closer than the radii.

    Parameters
    ----------
    g : LatticeGraph
    radius : (m,) float or None
        Strut radii for the crossing test; ``g.radii`` when None.
    """
    n = len(g.nodes)
    s = g.struts
    graph = coo_matrix((np.ones(len(s)), (s[:, 0], s[:, 1])), shape=(n, n))
    used = np.zeros(n, dtype=bool)
    used[s.ravel()] = True
    nc, labels = connected_components(graph, directed=False)
    comps = len(np.unique(labels[used]))
    deg = g.degree()
    dangling = deg == 1
    r = g.radii if radius is None else radius
    crossing = 0
    if len(r) == len(s) and len(s):
        crossing = _crossings(g.nodes, s, r)
    return GraphReport(
        components=int(comps),
        shortest_strut=float(g.lengths.min()) if len(s) else 0.0,
        dangling_inside=int(np.count_nonzero(dangling & ~g.on_boundary)),
        dangling_on_boundary=int(np.count_nonzero(dangling & g.on_boundary)),
        crossing_pairs=int(crossing),
        dropped_zero_length=g.dropped_zero_length,
    )


def struts_within(nodes: np.ndarray, struts: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Every pair of struts that share no node and come within ``reach`` of each other, and how close.

    Struts are cut into pieces no longer than the median strut, so that the
    search radius around a piece's midpoint is that length plus ``reach``,
    not the longest strut's: a few long struts in distorted cells had made it
    16 million candidate pairs on a thin-walled part instead of one million.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    reach : float

    Returns
    -------
    pairs : (k, 2) int
        Strut indices, the smaller first.
    distance : (k,) float
        Shortest distance between the two axes, at most ``reach``.
    """
    empty = np.zeros((0, 2), np.int64), np.zeros(0)
    if len(struts) < 2:
        return empty
    p, q = nodes[struts[:, 0]], nodes[struts[:, 1]]
    lengths = np.linalg.norm(q - p, axis=1)
    piece = max(float(np.median(lengths)), 1e-12)
    count = np.maximum(np.ceil(lengths / piece).astype(np.int64), 1)
    owner = np.repeat(np.arange(len(struts)), count)
    first = np.cumsum(count) - count
    t = (np.arange(len(owner)) - first[owner] + 0.5) / count[owner]  # each piece's midpoint along its strut
    mid = p[owner] + t[:, None] * (q - p)[owner]
    pairs = cKDTree(mid).query_pairs(piece + reach, output_type="ndarray")
    if len(pairs) == 0:
        return empty
    pairs = np.sort(owner[pairs], axis=1)
    key = np.unique(pairs[:, 0] * len(struts) + pairs[:, 1])  # one row per strut pair (np.unique on rows is 3x slower)
    pairs = np.column_stack([key // len(struts), key % len(struts)])
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    a, b = struts[pairs[:, 0]], struts[pairs[:, 1]]
    pairs = pairs[~((a[:, :1] == b).any(axis=1) | (a[:, 1:] == b).any(axis=1))]
    a, b = struts[pairs[:, 0]], struts[pairs[:, 1]]
    d = segment_segment_distance(nodes[a[:, 0]], nodes[a[:, 1]], nodes[b[:, 0]], nodes[b[:, 1]])
    near = d <= reach
    return pairs[near], d[near]


def _crossings(nodes: np.ndarray, struts: np.ndarray, radii: np.ndarray) -> int:
    pairs, d = struts_within(nodes, struts, 2 * float(radii.max()))
    return int(np.count_nonzero(d < radii[pairs[:, 0]] + radii[pairs[:, 1]]))
