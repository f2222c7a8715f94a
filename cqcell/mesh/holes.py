"""A four-sided plane with holes (a plate with a bolt pattern) as one structured grid with a ring of quads per hole.

The outer outline is filled like any four-sided patch. Around each hole, a box
of whole grid cells is taken out and its perimeter is joined to the hole's
boundary nodes by rings of quads. That needs as many nodes on the hole as on
the box's perimeter, 2 (n_u + n_v), so the hole's boundary line gets that
count in the interval assignment, and the hole's wall takes it too.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from matplotlib.path import Path as MplPath

from ..config import Flattening
from ..surface.topology import Surface
from .boundary import BoundaryNodes
from .coons import grid_quads
from .grid import Patch, flat_partition, locate
from .optimise import optimise_quads
from .partition import Partitions, is_planar_with_holes
from .patches import PatchSides, chain_of_pairs, four_sides, loop_rings, outline_grid, ring_chains
from .quality import loop_area, polygon_areas

log = logging.getLogger(__name__)

CLEARANCE = 0.15
"""Least gap between a hole and its box, in cell sides."""
BOX_MARGIN = 0.5
"""A hole's box spans its extent plus this, in cell sides, rounded up to whole cells."""
BOX_REACH = 1.0
"""Farthest a box's centre may lie from its hole's before the boxes are centred, in cell sides."""


@dataclass(frozen=True)
class Hole:
    """A hole of a plate: the boundary lines around it and the box of grid cells that holds it."""

    chains: tuple[int, ...]
    cells: tuple[int, int]


@dataclass(frozen=True)
class HoledPlate:
    """A four-sided plane with holes: its outline, a patch like any other, and its holes."""

    outline: PatchSides
    holes: list[Hole]


def _centroid(p: np.ndarray) -> np.ndarray:
    """(2,) float: area centroid of a polygon (k, 2); its nodes' mean leans towards where they are dense."""
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    return ((p + q) * cross[:, None]).sum(axis=0) / (3.0 * cross.sum())


def find_holed_plates(
    surface: Surface, parts: Partitions, nodes: BoundaryNodes, method: Flattening, flat: dict, cell_size: float
) -> list[HoledPlate]:
    """Planes with holes whose outline is four-sided and whose holes are each one closed boundary line.

    Parameters
    ----------
    flat : dict
        Cache of :func:`~cqcell.mesh.grid.flat_partition` per partition, filled here.
    """
    L = float(cell_size)
    pair_chain = chain_of_pairs(nodes)
    found = []
    for p in range(parts.count):
        fids = parts.faces_of(p)
        if p not in flat:
            flat[p] = flat_partition(surface, fids, method)
        verts, _, _, uv, loops = flat[p]
        if len(loops) < 2 or not is_planar_with_holes(surface, fids):
            continue
        rings, puvs = loop_rings(surface, nodes, flat[p])
        areas = [loop_area(x) for x in puvs]
        outer = int(np.argmax(np.abs(areas)))
        got = four_sides(rings[outer], puvs[outer], nodes, pair_chain, float(np.sign(areas[outer])))
        if got is None:
            continue
        at, sides = got
        c = puvs[outer][at]
        e0 = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
        e1 = (c[3] - c[0]) / np.linalg.norm(c[3] - c[0])
        holes = []
        for k, (ring, puv) in enumerate(zip(rings, puvs)):
            if k == outer:
                continue
            lines = set(ring_chains(ring, pair_chain))
            if None in lines:
                break
            extent = [float(np.ptp(puv @ e)) for e in (e0, e1)]
            holes.append(Hole(tuple(sorted(lines)), tuple(int(np.ceil(x / L + BOX_MARGIN)) for x in extent)))
        else:
            found.append(HoledPlate(PatchSides(p, tuple(int(nodes.ref[rings[outer][i]]) for i in at), sides), holes))
    return found


def hole_counts(plates: list[HoledPlate]) -> list[tuple[list[int], int]]:
    """The boundary lines around each hole and the count they must sum to: the nodes on its box's perimeter."""
    return [(list(h.chains), 2 * (h.cells[0] + h.cells[1])) for pl in plates for h in pl.holes]


def _box_perimeter(i0: int, j0: int, nu: int, nv: int) -> list[tuple[int, int]]:
    """Grid indices around a box of cells, counter-clockwise in (i, j) from its corner (i0, j0)."""
    out = [(i0 + a, j0) for a in range(nu)]
    out += [(i0 + nu, j0 + b) for b in range(nv)]
    out += [(i0 + nu - a, j0 + nv) for a in range(nu)]
    out += [(i0, j0 + nv - b) for b in range(nv)]
    return out


def holed_plate_partition(
    surface: Surface, face_ids: np.ndarray, nodes: BoundaryNodes, plate: HoledPlate, first_new_node: int, flat: tuple, cell_size: float
) -> Patch | None:
    """Fill a plate with a structured grid and a ring of quads around each hole; None where that does not fit."""
    L = float(cell_size)
    verts, faces_l, V, uv, loops = flat
    rings, puvs = loop_rings(surface, nodes, flat)
    areas = [loop_area(x) for x in puvs]
    outer = int(np.argmax(np.abs(areas)))
    outline = outline_grid(surface, nodes, verts, uv, rings[outer], plate.outline.corners)
    if outline is None:
        return _no(plate, "opposite sides of the outline differ")
    grid, number = outline.grid, outline.number
    n, m = grid.shape[0] - 1, grid.shape[1] - 1
    keep_cell = np.ones((n, m), dtype=bool)
    keep_node = np.ones((n + 1, m + 1), dtype=bool)
    sign = -1.0 if outline.mirrored else 1.0
    chain_of = {c: h for h in plate.holes for c in h.chains}
    pair_chain = chain_of_pairs(nodes)
    holes_in: list[tuple[np.ndarray, np.ndarray, tuple[int, int, int, int]]] = []
    for k, (hring, huv) in enumerate(zip(rings, puvs)):
        if k == outer:
            continue
        hole = chain_of.get(pair_chain.get((min(hring[0], hring[1]), max(hring[0], hring[1]))))
        if hole is None or len(hring) != 2 * sum(hole.cells):
            return _no(plate, "a hole has other nodes than its box")
        nu, nv = hole.cells
        box = _place_box(grid, keep_cell, huv, nu, nv, BOX_REACH * L)
        if box is None:
            return _no(plate, "no room for a hole's box")
        i0, j0 = box
        keep_cell[i0 : i0 + nu, j0 : j0 + nv] = False
        keep_node[i0 + 1 : i0 + nu, j0 + 1 : j0 + nv] = False
        if np.sign(loop_area(huv)) != np.sign(areas[outer]):
            hring, huv = hring[::-1], huv[::-1]  # the same way round as the box
        holes_in.append((hring, huv, (i0, j0, nu, nv)))
    _centre_boxes(grid, [b for _, _, b in holes_in], [_centroid(h) for _, h, _ in holes_in])
    rings_out: list[tuple[list[tuple[int, int]], np.ndarray, np.ndarray]] = []
    for hring, huv, (i0, j0, nu, nv) in holes_in:
        per = _box_perimeter(i0, j0, nu, nv)
        per_uv = np.array([grid[i, j] for i, j in per])
        if _gap(per_uv, huv) < CLEARANCE * L:
            return _no(plate, "a hole comes too near its box")
        # Start the hole at the node that best faces the box's first corner.
        centre = _centroid(huv)
        ang_p = np.arctan2(*(per_uv - centre).T[::-1])
        ang_h = np.arctan2(*(huv - centre).T[::-1])
        cost = [np.sum(1 - np.cos(ang_p - np.roll(ang_h, -s))) for s in range(len(per))]
        s = int(np.argmin(cost))
        rings_out.append((per, np.roll(hring, -s), np.roll(huv, -s, axis=0)))
    # New nodes: kept inner grid nodes, then the rings' inner layers.
    inner = keep_node.copy()
    inner[0, :] = inner[-1, :] = inner[:, 0] = inner[:, -1] = False
    new_uv = [grid[inner]]
    number[inner] = first_new_node + np.arange(int(inner.sum()))
    next_id = first_new_node + int(inner.sum())
    local = grid_quads(n, m)
    cells = np.flatnonzero(keep_cell.ravel())
    quads = [number.reshape(-1)[local[cells]]]
    quads_uv = [grid.reshape(-1, 2)[local[cells]]]
    for per, hring, huv in rings_out:
        per_ids = np.array([number[i, j] for i, j in per])
        per_uv = np.array([grid[i, j] for i, j in per])
        layers = max(1, int(round(float(np.median(np.linalg.norm(per_uv - huv, axis=1))) / L)))
        levels_ids, levels_uv = [per_ids], [per_uv]
        for lv in range(1, layers):
            w = lv / layers
            levels_uv.append((1 - w) * per_uv + w * huv)
            levels_ids.append(next_id + np.arange(len(per)))
            new_uv.append(levels_uv[-1])
            next_id += len(per)
        levels_ids.append(hring)
        levels_uv.append(huv)
        for a_ids, b_ids, a_uv, b_uv in zip(levels_ids[:-1], levels_ids[1:], levels_uv[:-1], levels_uv[1:]):
            q = np.stack([a_ids, np.roll(a_ids, -1), np.roll(b_ids, -1), b_ids], axis=1)
            quv = np.stack([a_uv, np.roll(a_uv, -1, axis=0), np.roll(b_uv, -1, axis=0), b_uv], axis=1)
            quads.append(q)
            quads_uv.append(quv)
    quads = np.vstack(quads)
    quv = np.vstack(quads_uv)
    new_uv = np.vstack(new_uv)
    # Square the quads up over the new nodes; the outline's and the holes' nodes are shared and stay.
    ids, local = np.unique(quads, return_inverse=True)
    local = local.reshape(-1, 4)
    node_pos = np.empty((len(ids), 2))
    node_pos[local.ravel()] = quv.reshape(-1, 2)
    free = ids >= first_new_node
    node_pos = optimise_quads(node_pos, local, free, L)
    if (sign * polygon_areas(node_pos, local) <= 0).any():
        return _no(plate, "a quad folds")  # the boxes' shifts fold the grid and squaring it up did not undo that
    new_uv[ids[free] - first_new_node] = node_pos[free]
    tri, bary = locate(new_uv, uv, faces_l)
    if (tri < 0).any():
        return _no(plate, "a node falls outside the partition")
    return Patch(
        new_points=np.einsum("ij,ijk->ik", bary, V[faces_l[tri]]),
        new_faces=face_ids[tri],
        quads=quads,
        tris=np.zeros((0, 3), dtype=np.int64),
        uv_vertices=uv,
        uv_faces=faces_l,
        grid_uv=new_uv,
        node_uv=np.vstack(puvs),
    )


def _no(plate: HoledPlate, why: str) -> None:
    log.debug("partition %d keeps the grid mesher: %s", plate.outline.partition, why)
    return None


def _place_box(grid: np.ndarray, free: np.ndarray, huv: np.ndarray, nu: int, nv: int, reach: float) -> tuple[int, int] | None:
    """The box of nu x nv free cells, a cell from other boxes, centred nearest the hole; None if no box lies within ``reach``.

    A box may stand on the outline: a hole nearer an edge than a cell and a
    half (a corner bolt hole) then has the outline as its box's side. A box
    kept a cell inside the outline there lay off the hole by most of a cell
    and took the nearest free cells, far from the hole, once its neighbours
    had taken the cells around it; centring such a box on its hole folded
    the grid.
    """
    n, m = free.shape
    centre = _centroid(huv)
    best, best_d = None, reach
    for i0 in range(n - nu + 1):
        for j0 in range(m - nv + 1):
            if not free[max(i0 - 1, 0) : i0 + nu + 1, max(j0 - 1, 0) : j0 + nv + 1].all():
                continue
            d = float(np.linalg.norm(0.25 * (grid[i0, j0] + grid[i0 + nu, j0] + grid[i0, j0 + nv] + grid[i0 + nu, j0 + nv]) - centre))
            if d < best_d:
                best, best_d = (i0, j0), d
    return best


def _centre_boxes(grid: np.ndarray, boxes: list[tuple[int, int, int, int]], centres: list[np.ndarray], reach: float = 2.0) -> None:
    """Move the inner grid lines so that each box is centred on its hole, fading out ``reach`` cells away (in place)."""
    n, m = grid.shape[0] - 1, grid.shape[1] - 1
    ii, jj = np.meshgrid(np.arange(n + 1), np.arange(m + 1), indexing="ij")
    inner = (ii > 0) & (ii < n) & (jj > 0) & (jj < m)
    for _ in range(3):  # neighbouring boxes move each other a little: settle them together
        for (i0, j0, nu, nv), c in zip(boxes, centres):
            box_centre = 0.25 * (grid[i0, j0] + grid[i0 + nu, j0] + grid[i0, j0 + nv] + grid[i0 + nu, j0 + nv])
            di = np.maximum(np.maximum(i0 - ii, ii - (i0 + nu)), 0)
            dj = np.maximum(np.maximum(j0 - jj, jj - (j0 + nv)), 0)
            w = np.clip(1.0 - np.maximum(di, dj) / reach, 0.0, 1.0) * inner
            grid += w[..., None] * (c - box_centre)


def _gap(per: np.ndarray, huv: np.ndarray) -> float:
    """Least distance from the hole's nodes to the box's perimeter; negative when a node lies outside the box."""
    e = np.diff(np.vstack([per, per[:1]]), axis=0)
    w = huv[:, None, :] - per[None, :, :]
    t = np.clip(np.einsum("hkd,kd->hk", w, e) / np.einsum("kd,kd->k", e, e), 0, 1)
    gap = float(np.linalg.norm(w - t[..., None] * e[None], axis=-1).min())
    return gap if MplPath(per).contains_points(huv).all() else -gap
