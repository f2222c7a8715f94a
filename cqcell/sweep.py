"""Strut-diameter sweeps: one mesh, cells and graph; one STEP and STL per diameter."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator, Sequence
from pathlib import Path

from .config import Config
from .diagnostics import api_diagnostics, progress_bar
from .pipeline import Result, Staging, check_cell, graph_stage, mesh_stage, prepare, solid_stage
from .truss.diameter import assign_radii


def _label(d: float) -> str:
    return f"{d:.6g}"


def sweep(surface, cell_size: float, offset: float, diameters: Sequence[float], progress=None, **options) -> Iterator[tuple[float, Result]]:
    """Yield ``(diameter, result)`` for each diameter; the mesh, cells and graph are computed once.

    Each result carries ``solid`` (unless ``stl_only``) and ``stl_mesh`` for its diameter.
    """
    with api_diagnostics():
        cfg = Config(cell_size=cell_size, offset=offset, **options)
        yield from _sweep(surface, cfg, diameters, progress_bar(progress))


def _sweep(surface, cfg: Config, diameters: Sequence[float], progress=None) -> Iterator[tuple[float, Result]]:
    cfg.validate()
    check_cell(cfg)
    res = mesh_stage(prepare(surface, cfg), cfg, {})
    graph_stage(res, strut_diameter=max(diameters))  # checks the largest against the strut spacing
    for d in diameters:
        assign_radii(res.graph, None, d, cfg.layers)
        res.report["lattice"]["strut_diameter"] = {"min": d, "max": d, "nominal": d}
        res.solid = None
        solid_stage(res, progress)
        yield d, res


def sweep_to_folder(surface, cfg: Config, diameters: Sequence[float], out_dir, progress=None) -> list[dict]:
    """Write ``lattice_d<value>.step|.stl``, ``sweep.csv`` and ``sweep.png`` into ``out_dir``."""
    from .cad.export import write_step
    from .mesh_out.stl import write_mesh

    stage = Staging(out_dir)
    rows: list[dict] = []
    try:
        for d, res in _sweep(surface, cfg, diameters, progress):
            label = _label(d)
            stl = f"lattice_d{label}.stl"
            step = "" if res.solid is None else f"lattice_d{label}.step"
            write_mesh(res.stl_mesh, stage.path(stl), cfg.units.value, res.stl_check)
            if res.solid is not None:
                write_step(res.solid.shape, stage.path(step), cfg.units.value)
            vol = res.solid.volume if res.solid is not None else res.stl_check.volume
            rows.append(
                {
                    "strut_diameter": d,
                    "volume": vol,
                    "relative_density": vol / res.report["lattice"]["cell_volume"],
                    "surface_area": float(res.stl_mesh.area),
                    "struts": len(res.graph.struts),
                    "nodes": len(res.graph.nodes),
                    "step": step,
                    "stl": stl,
                }
            )
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        stage.path("sweep.csv").write_text(buf.getvalue())
        from .report.figures import sweep_plot

        sweep_plot(rows, stage.path("sweep.png"))
        files = stage.commit()
    except BaseException:
        stage.abort()
        raise
    for r in rows:
        r["stl"] = str(Path(out_dir) / r["stl"])
    del files
    return rows
