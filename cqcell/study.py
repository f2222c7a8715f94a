"""Design studies: a grid of cell sizes, cells and strut diameters, one engine task per point.

The mesh, offset and cells are computed once per cell size and the lattice
graph once per cell size and cell, here; each point's B-rep, STL and checks
run as a task on the engine (:mod:`cqcell.engine`), and the results are
gathered in the order of the grid.
"""

from __future__ import annotations

import copy
import csv
import io
import itertools
import logging
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .config import Config
from .diagnostics import api_diagnostics, progress_bar
from .engine import Engine
from .errors import InputError
from .pipeline import Result, Staging, check_cell, compression_model, graph_stage, mesh_stage, prepare, solid_stage, solve_compression
from .sandwich import mass_g
from .truss.diameter import assign_radii

log = logging.getLogger(__name__)


class Point(NamedTuple):
    """One point of a sweep."""

    cell_size: float
    cell: str
    strut_diameter: float


@dataclass(eq=False)
class PointResult:
    """What a point's task sends back: its row, report and mesh, and its solid as bytes."""

    point: Point
    row: dict
    report: dict
    stl_mesh: object  # trimesh.Trimesh
    stl_check: object  # cqcell.mesh_out.stl.MeshCheck
    step: bytes | None  # the STEP file (folder sweeps)
    brep: bytes | None  # the solid in OCCT's binary format (API sweeps)
    solid: object | None  # the FuseResult, its shape left out
    error: str | None = None  # why the point could not be built (bad input for it); nothing else is set then


#: Columns of sweep.csv: the point, then what was measured.
COLUMNS = (
    "cell_size",
    "cell",
    "strut_diameter",
    "volume",
    "relative_density",
    "mass_g",
    "stiffness",
    "surface_area",
    "struts",
    "nodes",
    "seconds",
    "worker",
    "step",
    "stl",
    "error",
)


def grid(cell_sizes: Sequence[float], cells: Sequence[str], diameters: Sequence[float]) -> list[Point]:
    """Every combination, cell size slowest and diameter fastest."""
    return [Point(float(L), str(c), float(d)) for L, c, d in itertools.product(cell_sizes, cells, diameters)]


def _label(p: Point, swept: set[str]) -> str:
    parts = []
    if "cell_size" in swept:
        parts.append(f"L{p.cell_size:.6g}")
    if "cell" in swept:
        parts.append(p.cell)
    parts.append(f"d{p.strut_diameter:.6g}")
    return "_".join(parts)


def _graphs(surface, cfg: Config, points: list[Point]) -> Iterator[tuple[tuple[float, str], Result | str]]:
    """One graph per (cell size, cell), or the reason it cannot be built; one mesh per cell size.

    The graph's crowded cells are left out for the group's thinnest struts;
    a thicker point that would fuse neighbouring struts fails on its own.
    """
    by_size: dict[float, dict[str, float]] = {}
    for p in points:
        cells = by_size.setdefault(p.cell_size, {})
        cells[p.cell] = min(cells.get(p.cell, np.inf), p.strut_diameter)
    prepared = None
    for L, cells in by_size.items():
        c = replace(cfg, cell_size=L)
        c.validate()
        prepared = prepare(surface, c) if prepared is None else prepared  # the input is read once
        try:
            meshed = mesh_stage(prepared, c, {})
        except InputError as exc:
            for name in cells:
                yield (L, name), str(exc)
            continue
        for name, dmin in cells.items():
            res = copy.copy(meshed)
            res.config = replace(c, cell=name)
            res.report = copy.deepcopy(meshed.report)
            try:
                graph_stage(res, strut_diameter=dmin, swept=True)
            except InputError as exc:
                yield (L, name), str(exc)
                continue
            yield (L, name), res


def run_point(point: Point, base: Result, files: bool) -> PointResult:
    """Build one point from its group's graph: B-rep (unless ``stl_only``), STL, checks and, with ``fem`` and ``solve``, stiffness.

    Runs as an engine task; ``base`` is never changed, as a worker may hold it for several points.
    """
    try:
        return _build_point(point, base, files)
    except InputError as exc:
        return _failed(point, str(exc))


def _failed(point: Point, error: str) -> PointResult:
    row = dict.fromkeys(COLUMNS, None) | point._asdict() | {"error": error}
    return PointResult(point, row, {}, None, None, None, None, None, error)


def _build_point(point: Point, base: Result, files: bool) -> PointResult:
    t0 = time.perf_counter()
    spacing = base.report["lattice"]["largest_sensible_diameter"]
    if point.strut_diameter >= spacing:
        raise InputError(
            f"a strut diameter of {point.strut_diameter:g} fuses neighbouring struts of the {point.cell} cells at cell size "
            f"{point.cell_size:g} (the closest struts that share no node are {spacing:.4g} apart); sweep diameters below {spacing:.3g}"
        )
    res = copy.copy(base)
    res.graph = copy.deepcopy(base.graph)
    res.report = copy.deepcopy(base.report)
    res.solid = res.stl_mesh = res.stl_check = None
    cfg = res.config
    assign_radii(res.graph, None, point.strut_diameter, cfg.layers)
    res.report["lattice"]["strut_diameter"] = {"min": point.strut_diameter, "max": point.strut_diameter, "nominal": point.strut_diameter}
    solid_stage(res, None, None, Engine.here())
    step = brep = None
    if res.solid is not None:
        if files:
            step = _step_bytes(res.solid.shape, cfg.units.value, res.solid.volume, res.report["lattice"]["pieces"])
        else:
            from .cad.tasks import to_bytes

            brep = to_bytes(res.solid.shape)
    stiffness = _stiffness(res) if cfg.fem and cfg.solve else None
    vol = res.solid.volume if res.solid is not None else res.stl_check.volume
    row = {
        "cell_size": point.cell_size,
        "cell": point.cell,
        "strut_diameter": point.strut_diameter,
        "volume": vol,
        "relative_density": vol / res.report["lattice"]["cell_volume"],
        "mass_g": mass_g(vol, cfg.material, cfg.units.value),
        "stiffness": stiffness,
        "surface_area": float(res.stl_mesh.area),
        "struts": len(res.graph.struts),
        "nodes": len(res.graph.nodes),
        "seconds": round(time.perf_counter() - t0, 3),
        "worker": _worker(),
        "error": None,
    }
    solid = replace(res.solid, shape=None) if res.solid is not None else None
    return PointResult(point, row, res.report, res.stl_mesh, res.stl_check, step, brep, solid)


def _step_bytes(shape, units: str, volume: float, solids: int) -> bytes:
    """The point's STEP file, re-imported and checked as a run's is."""
    import os
    import tempfile

    from .cad.export import write_checked_step
    from .errors import ExportError

    fd, path = tempfile.mkstemp(suffix=".step", prefix="cqcell-sweep-")
    os.close(fd)
    try:
        chk = write_checked_step(shape, path, volume, units, solids)
        if not chk["ok"]:
            raise ExportError(f"the point's STEP did not re-import as {solids} valid solid(s) of the same volume ({chk})")
        return Path(path).read_bytes()
    finally:
        os.unlink(path)


def _stiffness(res: Result) -> float:
    res.report["fem"] = solve_compression(compression_model(res))
    return float(res.report["fem"]["stiffness"])


def _worker() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "main"


def _run(
    groups: list[tuple[tuple[float, str], Result]], points: list[Point], engine: Engine, files: bool, progress=None
) -> Iterator[PointResult]:
    """Every point's result, in grid order; every group's tasks are sent before any is waited for."""
    batches = []
    done = 0

    def tick(_i, _r):
        nonlocal done
        done += 1
        if progress:
            progress(done, len(points))

    try:
        results: dict[int, PointResult] = {}
        for key, base in groups:
            index = [i for i, p in enumerate(points) if (p.cell_size, p.cell) == key]
            if isinstance(base, str):  # the group's mesh or graph could not be built
                results.update((i, _failed(points[i], base)) for i in index)
                done += len(index)
                continue
            batch = engine.start_map(run_point, [points[i] for i in index], base=engine.share(base), files=files)
            batches.append((index, batch))
        for index, batch in batches:
            results.update(zip(index, batch.wait(tick), strict=True))
        for i in range(len(points)):
            yield results[i]
    except BaseException:
        for _i, b in batches:
            b.cancel()
        raise


def _groups(surface, cfg: Config, points: list[Point]) -> list[tuple[tuple[float, str], Result | str]]:
    cfg.validate()
    for name in dict.fromkeys(p.cell for p in points):
        check_cell(replace(cfg, cell=name))  # every cell name before any work
    return list(_graphs(surface, cfg, points))


def sweep(
    surface,
    cell_size: float | Sequence[float],
    offset: float,
    diameters: Sequence[float],
    cell: str | Sequence[str] = "thesis",
    progress=None,
    **options,
) -> Iterator[tuple[Point, Result]]:
    """Yield ``(point, result)`` for every point of the grid ``cell_size`` x ``cell`` x ``diameters``.

    Each result carries ``solid`` (unless ``stl_only``), ``stl_mesh`` and its
    report. Points run as tasks on the engine (``workers=``, ``scheduler=``);
    the mesh is computed once per cell size and the graph once per cell size
    and cell.
    """
    with api_diagnostics():
        sizes = [cell_size] if isinstance(cell_size, int | float) else list(cell_size)
        cells = [cell] if isinstance(cell, str) else list(cell)
        cfg = Config(cell_size=sizes[0], offset=offset, cell=cells[0], **options)
        points = grid(sizes, cells, diameters)
        groups = _groups(surface, cfg, points)
        bases = {k: b for k, b in groups if not isinstance(b, str)}
        with Engine(cfg.scheduler, cfg.workers) as engine:
            for r in _run(groups, points, engine, files=False, progress=progress_bar(progress)):
                if r.error is not None:
                    log.warning("sweep point %s was not built: %s", _text(r.point), r.error)
                    continue
                yield r.point, _result(bases[(r.point.cell_size, r.point.cell)], r)


def _result(base: Result, r: PointResult) -> Result:
    """A point's Result: the group's mesh and cells with the point's graph radii, solid and mesh."""
    res = copy.copy(base)
    res.graph = copy.deepcopy(base.graph)
    assign_radii(res.graph, None, r.point.strut_diameter, base.config.layers)
    res.report, res.stl_mesh, res.stl_check = r.report, r.stl_mesh, r.stl_check
    if r.solid is not None:
        from .cad.tasks import from_bytes

        res.solid = replace(r.solid, shape=from_bytes(r.brep))
    return res


def sweep_to_folder(surface, cfg: Config, points: list[Point], out_dir, progress=None, plots: bool = True) -> list[dict]:
    """Write each point's STEP and STL, ``sweep.csv`` and one ``sweep_<parameter>.png`` per swept parameter into ``out_dir``."""
    from .mesh_out.stl import write_mesh
    from .report.figures import sweep_plots

    swept = {name for name in ("cell_size", "cell", "strut_diameter") if len({getattr(p, name) for p in points}) > 1}
    stage = Staging(out_dir)
    rows: list[dict] = []
    try:
        groups = _groups(surface, cfg, points)
        with Engine(cfg.scheduler, cfg.workers) as engine:
            for r in _run(groups, points, engine, files=True, progress=progress):
                if r.error is not None:
                    rows.append(r.row)
                    continue
                label = _label(r.point, swept)
                row = dict(r.row, stl=f"lattice_{label}.stl", step="" if r.step is None else f"lattice_{label}.step")
                write_mesh(r.stl_mesh, stage.path(row["stl"]), cfg.units.value, r.stl_check)
                if r.step is not None:
                    stage.path(row["step"]).write_bytes(r.step)
                rows.append(row)
        failed = [r for r in rows if r["error"]]
        if len(failed) == len(rows):
            raise InputError(f"no point of the sweep could be built; the first: {failed[0]['error']}")
        for r in failed:
            log.warning("sweep point %s was not built: %s", _text(Point(r["cell_size"], r["cell"], r["strut_diameter"])), r["error"])
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(COLUMNS), lineterminator="\n")
        w.writeheader()
        w.writerows([{k: ("" if r[k] is None else r[k]) for k in COLUMNS} for r in rows])
        stage.path("sweep.csv").write_text(buf.getvalue())
        if plots:
            sweep_plots([r for r in rows if not r["error"]], sorted(swept) or ["strut_diameter"], stage.tmp)
        stage.commit()
    except BaseException:
        stage.abort()
        raise
    for r in rows:
        if r["stl"]:
            r["stl"] = str(Path(out_dir) / r["stl"])
    return rows


def _text(p: Point) -> str:
    return f"cell size {p.cell_size:g}, {p.cell}, strut diameter {p.strut_diameter:g}"
