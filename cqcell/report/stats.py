"""Statistics of each stage as plain dicts for ``report.json``, and the Table 4-4 layout."""

from __future__ import annotations

import igl
import numpy as np

from ..cells import Cells
from ..geometry import scaled_jacobians
from ..mesh.build import SurfaceMesh
from ..mesh.quality import mesh_area, quad_skew_aspect, side_lengths, stats, triangulate_elements
from ..surface.distance import closest_points
from ..surface.topology import Surface


def mesh_statistics(surface: Surface, mesh: SurfaceMesh, cell_size: float, sample_points: np.ndarray | None = None) -> dict:
    """Table 4-4 quantities plus coverage and conformity."""
    skew, ar = quad_skew_aspect(mesh.points[mesh.quads]) if len(mesh.quads) else (np.zeros(0), np.zeros(0))
    sides = side_lengths(mesh.points, mesh.quads).ravel() if len(mesh.quads) else np.zeros(0)
    all_sides = np.concatenate([sides, side_lengths(mesh.points, mesh.tris).ravel() if len(mesh.tris) else np.zeros(0)])
    area = mesh_area(mesh.points, mesh.quads, mesh.tris)
    n_el = len(mesh.quads) + len(mesh.tris)
    out = {
        "partitions": int(mesh.partitions.count),
        "quads": int(len(mesh.quads)),
        "tris": int(len(mesh.tris)),
        "percent_tris": 100.0 * len(mesh.tris) / max(n_el, 1),
        "nodes": int(len(mesh.points)),
        "skew_deg": stats(skew),
        "aspect_ratio": stats(ar),
        "side": stats(sides),
        "side_percent_of_desired": stats(100.0 * sides / cell_size),
        "all_sides": stats(all_sides),
        "coverage": area / surface.area,
        "conformity": mesh.conformity(),
        "repairs": mesh.repairs,
    }
    if sample_points is not None and len(sample_points):
        tri = triangulate_elements(mesh.quads, mesh.tris)
        d2, _, _ = igl.point_mesh_squared_distance(np.ascontiguousarray(sample_points), mesh.points, tri)
        out["max_surface_to_mesh"] = float(np.sqrt(d2.max()))
    return out


def offset_statistics(surface: Surface, base: np.ndarray, layers: list[np.ndarray], distance: float) -> dict:
    """Corner-to-corner distance D and true distance per layer (Table 5-3)."""
    out = []
    prev = base
    for k, off in enumerate(layers):
        corner = np.linalg.norm(off - prev, axis=1)
        true, _, _ = closest_points(surface, off)
        out.append(
            {
                "layer": k,
                "desired": distance,
                "corner_distance": stats(corner),
                "surface_distance": stats(true),
                "surface_distance_over_target": float(true.min() / ((k + 1) * distance)),
            }
        )
        prev = off
    return {"layers": out}


def thinning_statistics(offsets, mesh: SurfaceMesh, thickness: float) -> dict:
    """Layer thickness per element (the mean of its nodes' kept fraction) and how many were thinned.

    Parameters
    ----------
    offsets : OffsetLayers
    mesh : SurfaceMesh
        The mesh the cells stand on.
    thickness : float
        The layers' full thickness.
    """
    scale = offsets.scale if offsets.scale is not None else np.ones(len(mesh.points))
    per = [scale[e].mean(axis=1) for e in (mesh.quads, mesh.tris) if len(e)]
    t = thickness * (np.concatenate(per) if per else np.ones(1))
    return {
        "thickness_min": float(t.min()),
        "thickness_p5": float(np.percentile(t, 5)),
        "thickness_median": float(np.median(t)),
        "thinned_elements": int(np.count_nonzero(t < 0.999 * thickness)),
        "elements_left_out": int(len(offsets.bad_elements)),
    }


def cell_statistics(cells: Cells) -> dict:
    jac = []
    for conn in (cells.hexes, cells.wedges):
        if len(conn):
            jac.append(scaled_jacobians(cells.points, conn).min(axis=1))
    j = np.concatenate(jac) if jac else np.zeros(0)
    return {
        "hexes": int(len(cells.hexes)),
        "wedges": int(len(cells.wedges)),
        "scaled_jacobian_min_per_cell": stats(j),
        "non_positive_jacobians": int(np.count_nonzero(j <= 0)),
    }


def table_4_4(mesh_stats: dict, cell_size: float, thesis: dict | None = None) -> str:
    """Surface mesh quality laid out like the thesis's Table 4-4 (thesis column when given)."""
    lines = []
    th = thesis or {}

    def tv(path):
        cur = th
        for p in path:
            if not isinstance(cur, dict) or p not in cur:
                return ""
            cur = cur[p]
        return cur

    lines.append(f"{'Output':34s}{'cqcell':>12s}{'thesis':>12s}")
    lines.append(f"{'Number of Quads':34s}{mesh_stats['quads']:>12d}{str(tv(['quads'])):>12s}")
    lines.append(f"{'Number of Tris':34s}{mesh_stats['tris']:>12d}{str(tv(['tris'])):>12s}")
    pt = ""
    if th.get("quads") is not None:
        pt = f"{100.0 * th['tris'] / (th['quads'] + th['tris']):.1f}%"
    lines.append(f"{'Percentage Tris':34s}{mesh_stats['percent_tris']:>11.1f}%{pt:>12s}")
    for title, key, tkey, fmt in (
        ("Quad Skew (degrees)", "skew_deg", "skew", "{:.3f}"),
        ("Quad Aspect Ratio", "aspect_ratio", "aspect_ratio", "{:.4f}"),
        ("Quad Side Length", "side", "side", "{:.4f}"),
    ):
        lines.append(title)
        if key == "side":
            lines.append(f"{'  Desired':34s}{cell_size:>12.4f}")
        for stat in ("min", "max", "mean", "std"):
            t = tv([tkey, stat])
            tstr = fmt.format(t) if t != "" else ""
            lines.append(f"{'  ' + stat.capitalize():34s}{fmt.format(mesh_stats[key][stat]):>12s}{tstr:>12s}")
    lines.append(f"{'Coverage (mesh / surface area)':34s}{100 * mesh_stats['coverage']:>11.1f}%")
    return "\n".join(lines)
