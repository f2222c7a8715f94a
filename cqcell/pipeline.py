"""run(config) -> Result: every stage of cqcell, timed, logged and checked.

Outputs are written into a hidden staging folder inside the output folder's
parent and moved into place only when every stage and check has passed, so
a failure never leaves a half-written file where the user looks.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC
from enum import Enum, StrEnum
from pathlib import Path

import numpy as np

from .cells import Cells, build_cells
from .config import Config, NodeMode
from .engine import Engine
from .errors import CadError, InputError, ResourceError
from .inputs import Prepared, prepare
from .mesh.build import CellCheck, SurfaceMesh, build_surface_mesh, without_elements
from .mesh_out import files
from .offset.layers import OffsetLayers, offset_layers
from .offset.thinning import MIN_SCALE
from .report.stats import cell_statistics, mesh_statistics, offset_statistics, thinning_statistics
from .skin import SkinPlan, cell_levels
from .surface.repair import RepairReport
from .surface.sampling import Samples, estimate_sample_count, sample
from .surface.topology import Surface
from .truss.diameter import assign_radii, cell_volume, diameter_for_density, strut_volume
from .truss.graph import LatticeGraph, build_graph, check_graph, struts_within
from .truss.hubs import pieces as lattice_pieces
from .truss.spacing import GAP, NOMINAL, clearance, crowded_cells, default_candidates, default_diameter, too_fine_advice
from .truss.templates import Template, get_template

log = logging.getLogger(__name__)


class Stage(StrEnum):
    MESH = "mesh"  # surface mesh, offset and cells
    GRAPH = "graph"  # plus the lattice graph
    LATTICE = "lattice"  # plus STL (and STEP unless stl_only)


@dataclass(eq=False)
class Result:
    """Everything a run produced; arrays stay in memory for scripts and CQ-editor."""

    config: Config
    surface: Surface
    repairs: RepairReport
    samples: Samples
    mesh: SurfaceMesh
    offsets: OffsetLayers
    cells: Cells
    graph: LatticeGraph | None = None
    template: Template | None = None
    solid: object | None = None  # cqcell.cad.fuse.FuseResult
    stl_mesh: object | None = None  # trimesh.Trimesh
    stl_check: object | None = None  # cqcell.mesh_out.stl.MeshCheck of stl_mesh
    pending_step_check: object | None = None  # _StepCheck: the re-import check of a written lattice.step
    pending_figures: object | None = None  # cqcell.report.background.FigureJob: figures drawn beside the STL stage
    report: dict = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)
    prepared: Prepared | None = None
    skins: SkinPlan | None = None
    preview: object | None = None  # cqcell.mesh_out.preview.Preview: a light mesh for viewers
    surface_faces: np.ndarray | None = None  # (e, 4) int: every surface element, -1 padded, left-out cells' included
    # The mesh before cells whose struts crowd were left out: its layer holds there, and a hollow core spans it.
    layer_mesh: SurfaceMesh | None = None


def _timed(report: dict, name: str):
    class _T:
        def __enter__(self):
            self.t = time.perf_counter()
            log.info("%s ...", name)

        def __exit__(self, *exc):
            dt = time.perf_counter() - self.t
            report.setdefault("timings_s", {})[name] = round(dt, 4)
            log.info("%s: %.2f s", name, dt)

    return _T()


def _guard_cells(surface: Surface, cfg: Config) -> int:
    """Refuse surfaces smaller than a cell, and jobs above ``max_cells``, before any work."""
    L = cfg.cell_size
    extent = float(np.max(surface.bbox[1] - surface.bbox[0]))
    if extent < L or surface.area < L * L:
        raise InputError(
            f"the surface (largest extent {extent:.4g}, area {surface.area:.4g}) is smaller than one cell of side "
            f"{L:g}; use a --cell-size below {min(extent, np.sqrt(surface.area)):.3g}"
        )
    est_cells = int(surface.area / (L * L) * cfg.layers)
    if est_cells > cfg.max_cells:
        raise ResourceError(
            f"about {est_cells:,} cells would be built (limit --max-cells {cfg.max_cells:,}); "
            f"use a --cell-size of at least {L * np.sqrt(est_cells / cfg.max_cells):.3g} or raise --max-cells"
        )
    return est_cells


def _guard_resources(surface: Surface, cfg: Config, increment: float) -> dict:
    """Estimate samples and their memory before sampling; refuse what cannot fit."""
    est_cells = _guard_cells(surface, cfg)
    # Count samples from edge lengths and areas before building any (about 100 bytes each).
    est_samples = estimate_sample_count(surface, increment)
    if est_samples > 2e7:
        raise ResourceError(
            f"about {est_samples:,} samples would be needed at --sample-length {increment:.3g} "
            f"(~{est_samples * 100 / 2**30:.1f} GB); use a --sample-length of at least {increment * np.sqrt(est_samples / 2e7):.3g}"
        )
    return {"estimated_cells": est_cells, "estimated_samples": int(est_samples)}


# Peak memory measured by benchmarks/fuse.py: about 0.4 MB a strut for the whole run
# (4.0 GB at 9,739 struts), and a fifth of that for the mesh-engine STL alone.
_MB_PER_STRUT = {"brep": 0.42, "stl": 0.2}


def _available_mb() -> float:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("inf")


def _guard_memory(struts: int, stl_only: bool, report: dict) -> None:
    """Refuse a lattice whose estimated peak memory exceeds what the machine has free."""
    need = 300 + struts * _MB_PER_STRUT["stl" if stl_only else "brep"]
    have = _available_mb()
    report.setdefault("estimates", {}).update(struts=struts, peak_memory_mb=round(need))
    if need > 0.9 * have:
        hint = "" if stl_only else " or --stl-only"
        raise ResourceError(
            f"{struts:,} struts need about {need / 1024:.1f} GB but {have / 1024:.1f} GB is free; use a larger --cell-size{hint}"
        )


def mesh_stage(prepared: Prepared, cfg: Config, report: dict) -> Result:
    """Sample, mesh, offset and build cells on every chosen body at once."""
    cfg.validate()
    surface, repairs = prepared.surface, prepared.repairs
    extent = float(np.max(surface.bbox[1] - surface.bbox[0]))
    _guard_cells(surface, cfg)
    increment = cfg.increment(extent)
    if increment > cfg.cell_size:
        raise InputError(
            f"the sampling increment {increment:.4g} is larger than --cell-size {cfg.cell_size:g}; "
            f"use a --sampling-criterion of at least {extent / cfg.cell_size * 3:.3g}, or leave it out (a third of the cell size)"
        )
    report["estimates"] = _guard_resources(surface, cfg, increment)
    report["input"] = {
        "triangles": int(len(surface.faces)),
        "vertices": int(len(surface.vertices)),
        "area": surface.area,
        "bbox": surface.bbox.tolist(),
        "boundary_loops": len(surface.boundary_loops),
        "convex_edges": int(np.count_nonzero(surface.convexity == 1)),
        "concave_edges": int(np.count_nonzero(surface.convexity == -1)),
        "repairs": dict(repairs.__dict__),
        "bodies_skipped": prepared.skipped,
    }
    report["bodies"] = [
        {
            "index": b.index,
            "closed": b.closed,
            "side_rule": b.rule,
            "triangles": int(len(b.surface.faces)),
            "area": b.surface.area,
            "part_volume": b.volume,
            "bbox": b.surface.bbox.tolist(),
        }
        for b in prepared.bodies
    ]
    with _timed(report, "sample"):
        samples = sample(surface, increment)
    report["samples"] = {"increment": increment, "count": len(samples)}
    from .sandwich import skin_plan

    skins = skin_plan(cfg, all(b.closed for b in prepared.bodies))
    tried: dict[int, tuple[SurfaceMesh, OffsetLayers]] = {}

    def offset_of(m: SurfaceMesh, strict: bool = False) -> OffsetLayers:
        return offset_layers(
            surface, samples, m.points, m.kind, m.ref, [m.quads, m.tris], cfg.offset, cfg.layers, cfg.offset_method, strict
        )

    def cells(candidate: SurfaceMesh) -> CellCheck:
        """What the layer does to a candidate mesh's cells; its offsets are kept for the one chosen."""
        off = offset_of(candidate)
        tried[id(candidate)] = (candidate, off)
        return cell_check(cfg, candidate, off, skins)

    with _timed(report, "mesh"):
        mesh = build_surface_mesh(
            surface,
            samples,
            cfg.cell_size,
            cfg.angle_criterion,
            cfg.flattening,
            cfg.snap_to_samples,
            boundary_matching=cfg.boundary_matching,
            mesher=cfg.mesher,
            cells=cells,
        )
    with _timed(report, "offset"):
        kept = tried.get(id(mesh))
        if kept is not None and kept[0] is mesh and not cfg.strict_offset:
            offsets = kept[1]  # the choice between meshes offset it already
        else:
            offsets = offset_of(mesh, cfg.strict_offset)
    report["mesh"] = mesh_statistics(surface, mesh, cfg.cell_size, samples.points)
    if len(offsets.bad_elements) == mesh.n_elements:
        thickest = min(float(np.median(offsets.scale)), 0.5) * cfg.offset
        raise InputError(
            f"every cell would be thinner than {100 * MIN_SCALE:.0f} % of the layer: the part's walls are thinner than the "
            f"layer; use an --offset of at most {thickest:.3g} and a --cell-size close to it"
        )
    surface_faces = _element_faces(mesh)  # the whole surface, which --trim keeps the lattice inside
    if len(offsets.bad_elements):
        # Cells that fold even at the thinnest layer are left out, not built inside out.
        log.warning(
            "left out %d cell(s) that would be thinner than %.0f %% of the layer or fold (tight concave regions, walls "
            "thinner than the layer, features smaller than a cell); a smaller --cell-size follows such features",
            len(offsets.bad_elements) * cfg.layers,
            100 * MIN_SCALE,
        )
        mesh = without_elements(mesh, offsets.bad_elements)
    with _timed(report, "cells"):
        cells = _cells(mesh, offsets, skins, cfg.offset)
    report["offset"] = offset_statistics(surface, mesh.points, offsets.layers, cfg.offset)
    report["offset"].update(method=offsets.method.value, seconds=offsets.seconds)
    report["offset"]["thinning"] = thinning_statistics(offsets, mesh, cfg.offset * cfg.layers)
    report["cells"] = cell_statistics(cells)
    if report["cells"]["non_positive_jacobians"]:
        from .errors import CadError

        raise CadError(
            f"cell check failed: {report['cells']['non_positive_jacobians']} cell(s) have a non-positive Jacobian after thinning"
        )
    return Result(
        cfg, surface, repairs, samples, mesh, offsets, cells, report=report, prepared=prepared, skins=skins, surface_faces=surface_faces
    )


def cell_check(cfg: Config, mesh: SurfaceMesh, offsets: OffsetLayers, skins: SkinPlan) -> CellCheck:
    """What a candidate mesh's layer and lattice would leave out, and how thick its default struts could be.

    The cells whose offsets fold are left out, as the mesh stage does; the
    lattice of the rest is built and its crowded cells found as the graph
    stage finds them (:func:`~cqcell.truss.spacing.crowded_cells`), at the
    given diameter or at the default's candidates.
    """
    kept_mesh = without_elements(mesh, offsets.bad_elements) if len(offsets.bad_elements) else mesh
    if kept_mesh.n_elements == 0:
        return CellCheck(mesh.n_elements, 0.0)
    g = _lattice_graph(cfg, _cells(kept_mesh, offsets, skins, cfg.offset), kept_mesh, skins, get_template(cfg.cell, cfg.templates))
    given = cfg.strut_diameter
    wanted = np.array([given]) if given is not None else default_candidates(cfg.cell_size)
    reach = max(float(default_candidates(cfg.cell_size).max()), given or 0.0)
    floor = float(default_candidates(cfg.cell_size)[-1])
    kept, crowded = crowded_cells(g, kept_mesh.n_elements, wanted, _closest_struts(g, reach, cfg.cell_size), floor)
    left_out = len(offsets.bad_elements) + len(crowded)
    if not np.isfinite(kept):
        return CellCheck(left_out, 0.0)  # too crowded at every diameter tried: the run would stop
    strut = 1.0 if given is not None else min(1.0, GAP * kept / (NOMINAL * cfg.cell_size))
    return CellCheck(left_out, strut)


def _element_faces(mesh) -> np.ndarray:
    """(e, 4) int: the mesh's quads, then its triangles padded with -1."""
    tris = np.c_[mesh.tris.reshape(-1, 3), np.full(len(mesh.tris), -1)]
    return np.vstack([mesh.quads.reshape(-1, 4), tris]).astype(np.int64)


def _cells(mesh, offsets, skins: SkinPlan, offset: float):
    # Bodies are wound towards their layer's side, so cells always grow along the normals.
    base, layers = cell_levels(mesh.points, offsets.layers, offset, skins) if skins.any else (mesh.points, offsets.layers)
    return build_cells(base, layers, mesh.quads, mesh.tris, mesh.quad_partition, mesh.tri_partition, 1)


def _lattice_graph(cfg: Config, cells, mesh: SurfaceMesh, skins: SkinPlan | None, template: Template) -> LatticeGraph:
    """The lattice graph of ``cells`` on ``mesh``, less the struts that lie in a skin."""
    from .sandwich import without_skin_struts

    g = build_graph(cells, template, mesh.quads, mesh.tris, cfg.layers, cfg.cell_size)
    return without_skin_struts(g, skins) if skins is not None and skins.any else g


def _graph(res: Result, template: Template) -> LatticeGraph:
    """The lattice graph of the run's cells, less the struts that lie in a skin."""
    return _lattice_graph(res.config, res.cells, res.mesh, res.skins, template)


def _closest_struts(g: LatticeGraph, reach: float, widest: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~cqcell.truss.graph.struts_within` ``reach``, doubled up to ``widest`` until some pair comes that close.

    The search costs about the cube of its reach; a lattice whose crowded cells were left out has no pair
    within the largest diameter tried, and its clearance is found at the next step or two.
    """
    while True:
        found = struts_within(g.nodes, g.struts, reach)
        if len(found[1]) or reach >= widest:
            return found
        reach = min(2 * reach, widest)


def graph_stage(res: Result, strut_diameter: float | None = None, grading: str | Callable | None = None, swept: bool = False) -> None:
    """Lattice graph, strut diameters (constant, graded or for a target density) and its checks.

    ``swept``: the diameter is the thinnest of a sweep, which cannot be left out; errors say so.
    """
    cfg = res.config
    report = res.report
    template = get_template(cfg.cell, cfg.templates)
    with _timed(report, "graph"):
        g = _graph(res, template)
    grading = grading if grading is not None else cfg.strut_grading
    given = strut_diameter if strut_diameter is not None else cfg.strut_diameter
    left_out = 0
    # The checks read pairs closer than the largest diameter they try, and the closest pair (the clearance):
    # only where no pair is that close is the search widened to a cell size.
    reach = max(float(default_candidates(cfg.cell_size).max()), given or 0.0)
    distances = _closest_struts(g, reach, cfg.cell_size)
    if grading is None and cfg.target_density is None:
        # A few distorted cells must not set the diameter of the whole lattice: leave them out.
        wanted = np.array([given]) if given is not None else default_candidates(cfg.cell_size)
        floor = float(default_candidates(cfg.cell_size)[-1])
        kept, elements = crowded_cells(g, res.mesh.n_elements, wanted, distances, floor)
        if len(elements):
            g = _without_cells(res, template, elements, kept if np.isfinite(kept) else floor)
            distances = _closest_struts(g, reach, cfg.cell_size)
            left_out = len(elements)
    report.setdefault("estimates", {})["struts"] = int(len(g.struts))
    vol_cells = cell_volume(res.cells)
    spacing, where = clearance(g.nodes, g.struts, distances)
    at = f"({where[0]:.4g}, {where[1]:.4g}, {where[2]:.4g})"
    if not spacing > 1e-6 * cfg.cell_size:
        raise InputError(
            f"struts of neighbouring cells meet near {at}, where the layer is too thin for its cells; use a smaller --cell-size"
        )
    d = given if given is not None else default_diameter(cfg.cell_size, spacing, at)
    if cfg.target_density is not None and grading is None:
        d = diameter_for_density(g, vol_cells, cfg.target_density)
    assign_radii(g, grading, d, cfg.layers)
    dmax = 2.0 * float(g.radii_ends.max())
    if dmax >= spacing:
        if grading is not None:
            advice = f"grade the diameters to at most {0.9 * spacing:.3g} there"
        elif cfg.target_density is not None:
            advice = f"use a --target-density below {cfg.target_density * (0.9 * spacing / dmax) ** 2:.3g}"
        else:
            advice = (
                f"sweep --strut-diameter values below {spacing:.3g}"
                if swept
                else f"use --strut-diameter below {spacing:.3g}, or leave it out to get the largest that fits"
            )
        raise InputError(
            f"a strut diameter of {dmax:.4g} fuses neighbouring struts into a blob (the closest struts that share no "
            f"node are {spacing:.4g} apart, near {at}); {advice}"
        )
    if (fine := too_fine_advice(2.0 * float(g.radii_ends.min()), cfg.units.value)) is not None:
        log.warning(fine)
    moved = 0
    if res.skins is not None and res.skins.any:
        from .sandwich import embed

        moved = embed(res.surface, g, cfg, res.skins)
    rep = check_graph(g)
    est = strut_volume(g)
    report["lattice"] = {
        "cell": template.name,
        "nodes": int(len(g.nodes)),
        "struts": int(len(g.struts)),
        "strut_diameter": {"min": float(2 * g.radii_ends.min()), "max": dmax, "nominal": float(d)},
        "largest_sensible_diameter": spacing,
        "elements_left_out_crowded": left_out,
        "shortest_strut": float(g.lengths.min()),
        "struts_shorter_than_diameter": int(np.count_nonzero(g.lengths < 2 * g.radii)),
        "checks": rep.as_dict(),
        "cell_volume": vol_cells,
        "strut_volume_estimate": est,
        "relative_density_estimate": est / vol_cells,
        "nodes_moved_into_skins": moved,
    }
    n_bodies = len(res.prepared.bodies) if res.prepared is not None else 1
    if rep.components > n_bodies:
        log.warning(
            "the lattice falls into %d separate pieces on %d bod%s: left-out cells cut it; a smaller --cell-size keeps it whole",
            rep.components,
            n_bodies,
            "y" if n_bodies == 1 else "ies",
        )
    if rep.dangling_inside:
        log.warning("%d dangling strut end(s) inside the lattice", rep.dangling_inside)
    res.graph, res.template = g, template


def _warn_overlapping(cfg: Config, struts: int, overlapping: int) -> None:
    """Say why the STL fell back to one batch union, where struts that overlap a neighbour of their node are the cause.

    In cells much wider than the layer is thick, the cell's struts meet at
    narrow angles (about 12° on a 4 x 4 x 1 thesis cell) and have no point,
    clear of their neighbours, at which their two hubs could part
    (``overlapping`` of ``struts``, as the stitcher counted them). Past the
    share of hubs it merges, the STL unites the whole lattice in one batch
    (the shelled box with 2 mm walls at cell 4, layer 1: 48 % of the
    struts, 73 s of STL), and the B-rep's hubs grow alike.
    """
    from .truss.clear_cuts import MERGE_SHARE

    if overlapping <= MERGE_SHARE * struts:
        return
    wide = cfg.cell_size > 2.0 * cfg.offset
    log.warning(
        "%d of %d struts (%.0f %%) overlap another strut of their node along their whole length%s: they print as "
        "merged ribs, and the STL and the B-rep unite them in large booleans (slow)%s",
        overlapping,
        struts,
        100.0 * overlapping / struts,
        f", in cells {cfg.cell_size / cfg.offset:.2g} times wider than the layer is thick" if wide else "",
        f"; a --cell-size nearer twice the --offset ({2.0 * cfg.offset:.3g}) keeps them apart" if wide else "",
    )


def _without_cells(res: Result, template, elements: np.ndarray, kept: float) -> LatticeGraph:
    """The graph rebuilt without the cells on surface ``elements`` (e,) int that crowd struts of diameter ``kept``.

    ``res.mesh`` and ``res.cells`` lose the same cells.
    """
    cfg = res.config
    log.warning(
        "left out %d cell(s) whose struts would come within %.3g of the struts of a neighbouring cell (distorted "
        "cells where the layer is thinned or squeezed); a smaller --cell-size keeps them",
        len(elements) * cfg.layers,
        kept,
    )
    if res.layer_mesh is None:
        res.layer_mesh = res.mesh
    res.mesh = without_elements(res.mesh, elements)
    res.cells = _cells(res.mesh, res.offsets, res.skins, cfg.offset)
    res.report["cells"] = cell_statistics(res.cells)
    return _graph(res, template)


def hub_layout_of(res: Result):
    """Spheres, cut points and hubs of the graph, shared by the B-rep and the mesh."""
    from .truss.layout import lattice_layout

    g = res.graph
    return lattice_layout(g.nodes, g.struts, g.radii_ends, res.config.nodes is NodeMode.SPHERE, res.config.node_scale)


def solid_stage(res: Result, progress=None, stage: Staging | None = None, engine: Engine | None = None) -> None:
    """The fused B-rep (unless ``stl_only``), then the watertight STL with the mesh engine.

    Boolean hubs run as ``engine`` tasks (a local cluster of the config's
    size for this stage when None). With a ``stage`` and an ``engine``, the
    STEP file is written as soon as the solid exists and its re-import check
    runs as a task, overlapping the mesh stage; :func:`write_outputs`
    collects the result.
    """
    if engine is None:
        with Engine(res.config.scheduler, res.config.workers) as own:
            return solid_stage(res, progress, None, own)
    cfg, g, report = res.config, res.graph, res.report
    _guard_memory(len(g.struts), cfg.stl_only, report)
    layout = hub_layout_of(res)
    report["lattice"]["nodes_grown_to_part_holes"] = layout.parted
    # One solid and one shell per connected piece; spheres that touch join pieces the graph keeps apart.
    pieces = lattice_n = lattice_pieces(len(g.nodes), g.struts, layout.labels)
    skinned = None
    if res.skins is not None and res.skins.any:
        from .sandwich import prepare as prepare_skins

        with _timed(report, "skins"):
            skinned = prepare_skins(res)
        pieces = skinned.bodies  # the skins join every piece of a body's lattice
    report["lattice"]["pieces"] = pieces
    with_nodes = cfg.nodes is NodeMode.SPHERE
    trim = _trim_plan(res, layout)
    trial = None
    trim_n, trim_layout = lattice_n, layout
    if trim is not None:
        # The trimmed mesh first: it takes seconds, and where the cuts do not give a sound lattice the run goes on untrimmed.
        from .mesh_out.stl import lattice_mesh

        with _timed(report, "stl"):
            if with_nodes and skinned is None:  # skins join every piece of a body's lattice anyway
                from .mesh_out.parted import trimmed_hubs

                labels, trim_n = trimmed_hubs(g.nodes, g.struts, layout, trim, cfg.segments)
                trim_layout = dataclasses.replace(layout, labels=labels)
            trial = lattice_mesh(g.nodes, g.struts, g.radii_ends, trim_layout, with_nodes, cfg.segments, trim_n, engine, trim)
        if not trial[1]["check"].ok:
            report["timings_s"]["stl_trim_attempt"] = report["timings_s"].pop("stl")  # the untrimmed mesh's time comes next
            trim, trial = _trim_failed(res, f"the trimmed mesh failed its checks ({trial[1]['check'].as_dict()})"), None
    skinned_stl = None
    if skinned is not None:
        # The skinned mesh before the B-rep: where the lattice closes a pocket of its space off, both get a drain hole more.
        from .mesh_out.stl import lattice_mesh

        if trial is None:
            with _timed(report, "stl"):
                trial = lattice_mesh(g.nodes, g.struts, g.radii_ends, layout, with_nodes, cfg.segments, lattice_n, engine, trim)
        with _timed(report, "stl_skins"):
            skinned, skinned_stl, skinned_check = skinned.drained(trial[0], float(np.median(layout.length)), cfg.segments)
    jobs: list = []  # the lattice mesh, sent to a worker once the B-rep turns out to leave the workers idle

    def idle() -> None:
        from .mesh_out.job import MeshJob

        jobs.append(MeshJob(engine, g.nodes, g.struts, g.radii_ends, layout, with_nodes, cfg.segments, lattice_n))

    beside = idle if trial is None and _mesh_beside(engine, len(g.struts), stage is not None) else None
    if not cfg.stl_only:
        try:
            trim, trial = _solid(res, engine, progress, (layout, trim_layout), (lattice_n, trim_n), skinned, trim, trial, beside)
        except BaseException:
            for job in jobs:
                job.cancel()
            raise
    if skinned is None:
        pieces = _trim_parted(report, lattice_n, trim_n if trim is not None else lattice_n)
    job = jobs.pop() if jobs else None
    if job is not None:
        # Fetched before the STEP check starts: a worker reading STEP holds its GIL, and sent the 27 MB of the demo's
        # mesh 3.5 s late.
        with _timed(report, "stl_wait"):
            trial = job.result()
        report["timings_s"]["stl"] = round(trial[2], 4)
    if res.solid is not None and stage is not None:
        from .cad.export import write_step

        with _timed(report, "write_step"):
            write_step(res.solid.shape, stage.path("lattice.step"), cfg.units.value)
        res.pending_step_check = _start_step_check(
            engine, stage.path("lattice.step"), res.solid.shape, res.solid.volume, pieces, len(g.struts)
        )
    if trial is not None:
        mesh, how = trial[:2]
    else:
        from .mesh_out.stl import lattice_mesh

        with _timed(report, "stl"):
            mesh, how = lattice_mesh(g.nodes, g.struts, g.radii_ends, layout, with_nodes, cfg.segments, lattice_n, engine, trim)
    check = how.pop("check")
    if how.get("method") == "batch union":
        _warn_overlapping(cfg, len(g.struts), how["struts_overlapping_a_neighbour"])
    if how.get("loose_removed"):
        log.warning(
            "left out %d loose piece(s) of the lattice, under a thousandth of a strut length cubed each, that the trim cuts "
            "parted from it (they would print loose)",
            how["loose_removed"],
        )
    if how.get("cavities_filled"):
        log.warning(
            "filled %d void(s) of up to %.3g across that the lattice enclosed, where struts and node spheres close around "
            "empty space (squeezed cells), so that no powder or resin is trapped there%s",
            how["cavities_filled"],
            how["largest_cavity"],
            "; the STEP solid is filled alike" if res.solid is not None and res.solid.cavities_filled else "",
        )
    elif check.cavities:
        log.warning(
            "the lattice encloses %d void(s) where struts and node spheres close around empty space (thin walls whose two "
            "layers meet); powder or resin stays trapped there: a smaller --cell-size or --offset avoids it",
            check.cavities,
        )
    report["lattice"]["relative_density_measured"] = check.volume / report["lattice"]["cell_volume"]
    if skinned is not None:
        lattice_mesh_volume = check.volume
        if skinned_stl is not None and trial is not None:
            mesh, check = skinned_stl, skinned_check
        else:
            with _timed(report, "stl_skins"):
                mesh, check = skinned.mesh(mesh, float(np.median(layout.length)), cfg.segments)
        if check.cavities and len(skinned.holes):
            log.warning(
                "%d closed pocket(s) of the lattice's space are cut off from the rest, where the drain holes do not reach; "
                "powder or resin stays trapped there",
                check.cavities,
            )
        report["skins"] = skinned.report(lattice_mesh_volume, check.volume, cfg.material, cfg.units.value)
    report["stl"] = check.as_dict() | {"triangles": int(len(mesh.faces))} | how
    res.stl_check = check
    res.stl_mesh = mesh
    res.preview = _preview(g, layout.R if with_nodes else None, skinned, cfg.units.value)
    if res.solid is not None:
        report["brep"]["stl_volume_over_step"] = check.volume / res.solid.volume


def _solid(res: Result, engine: Engine, progress, layouts: tuple, counts: tuple[int, int], skinned, trim, trial, idle=None):
    """The fused B-rep into ``res.solid``, skins too; ``idle`` as :func:`~cqcell.cad.fuse.fuse_lattice` takes it.

    ``layouts`` and ``counts`` are the hub layouts and the solids of the lattice untrimmed and trimmed
    (:func:`~cqcell.mesh_out.parted.trimmed_hubs`).

    Returns the trim plan and the trimmed mesh that still apply: both None when the trimmed B-rep did not fuse.
    """
    from .cad.fuse import fuse_lattice

    cfg, g, report = res.config, res.graph, res.report
    with_nodes = cfg.nodes is NodeMode.SPHERE
    seams = None
    if skinned is not None:
        from .sandwich import seam_directions

        seams = seam_directions(res.surface, g, res.skins)
    with _timed(report, "brep"):
        args = (g.nodes, g.struts, g.radii_ends, with_nodes, cfg.node_scale, engine, progress)
        try:
            fused = fuse_lattice(*args, layouts[trim is not None], bodies=counts[trim is not None], seams=seams, trim=trim, idle=idle)
        except CadError as exc:
            if trim is None:
                raise
            trim, trial = _trim_failed(res, f"the trimmed B-rep did not fuse ({exc})"), None
            fused = fuse_lattice(*args, layouts[0], bodies=counts[0], seams=seams)
    lattice_volume = fused.volume  # the relative density is the lattice's own, skins aside
    if skinned is not None:
        with _timed(report, "brep_skins"):
            limit = _skin_time_limit(cfg, report["timings_s"]["brep"])
            fused = skinned.brep(fused, engine, limit, limit_given=cfg.skin_time_limit is not None)
    res.solid = fused
    report["brep"] = {
        "volume": fused.volume,
        "hubs": fused.hubs,
        "direct_nodes": fused.direct_nodes,
        "seconds_hubs": fused.seconds_hubs,
        "seconds_glue": fused.seconds_glue,
        "seconds_direct": fused.seconds_direct,
        "hub_task_seconds": list(fused.task_seconds),
        "glue_mode": fused.glue_mode,
        "cavities_filled": fused.cavities_filled,
        "relative_density": lattice_volume / report["lattice"]["cell_volume"],
    }
    return trim, trial


def _mesh_beside(engine: Engine, struts: int, writes_step: bool) -> bool:
    """Whether the lattice mesh may go to a worker while this process builds the B-rep (if its hubs leave the workers idle).

    Yes where the cluster has started, or where the STEP check will start it (:data:`_TASK_CHECK_STRUTS`): a
    cluster started for the mesh alone would cost more than it saves on a small lattice. Where the hubs go to the
    workers, the mesh stays here: on the thesis half cylinder's 180 hub tasks a mesh task beside them slowed the
    B-rep from 125 s to 147 s, more than the 27 s of mesh it took off this process.
    """
    return not engine.serial and (engine.started or (writes_step and _check_on_workers(engine, struts)))


def _trim_failed(res: Result, reason: str) -> None:
    """Warn that ``--trim`` was given up on this lattice, and record why; returns the plan that applies now (none)."""
    log.warning("%s; the lattice is built untrimmed, with node spheres standing out of the layer by up to their radius", reason)
    res.report["trim"] |= {"on": False, "failed": reason}
    return None


def _trim_parted(report: dict, untrimmed: int, trimmed: int) -> int:
    """The lattice's count of solids as built (``trimmed`` when the trim held), with a warning where the cuts part pieces."""
    report["lattice"]["pieces"] = trimmed
    if trimmed > untrimmed:
        report["trim"]["pieces_parted"] = trimmed - untrimmed
        log.warning(
            "the trim cuts part the lattice into %d pieces where node spheres of separate pieces touched (%d untrimmed): "
            "they print as separate parts; --no-trim keeps them joined",
            trimmed,
            untrimmed,
        )
    return trimmed


def _trim_plan(res: Result, layout):
    """The cuts of ``--trim`` (None when it is off), and their counts in the report."""
    cfg, g = res.config, res.graph
    skins = res.skins if res.skins is not None and res.skins.any else None
    # By default on for closed parts and with skins, where a sphere standing out would be a bump on the part's face
    # or would poke through a skin's open side; off on open surfaces, whose lattice users often cut or fuse themselves.
    closed = res.prepared is not None and bool(res.prepared.bodies) and all(b.closed for b in res.prepared.bodies)
    on = bool(cfg.trim) if cfg.trim is not None else (closed or skins is not None)
    res.report["trim"] = {"on": on, "default": cfg.trim is None}
    if not on:
        return None
    from .truss.trim import trim_plan

    kinds = ["side"]
    if skins is None or skins.outer <= 0:
        kinds.append("surface")
    if skins is None or (skins.inner <= 0 and skins.core is None):
        kinds.append("outer")
    c = res.cells
    layers = int(max(c.hex_layer.max(initial=0), c.wedge_layer.max(initial=0)) + 1)
    with _timed(res.report, "trim"):
        surface = (res.surface_faces, np.asarray(res.mesh.on_surface_edge, bool))
        plan = trim_plan(c, g.nodes, g.struts, g.radii_ends, layout.R, layers, surface, tuple(kinds))
    res.report["trim"] |= plan.stats | {"at": kinds}
    return plan


#: The skins' boolean may take this many times the lattice's own B-rep, and at least SKIN_TIME_FLOOR s. The lightened
#: box of the benchmarks takes 4 (STEP) to 9 (STL) times; a plate with holes that OCCT never finishes is stopped at 10.
SKIN_TIME_FACTOR = 10.0
SKIN_TIME_FLOOR = 120.0


def _skin_time_limit(cfg: Config, lattice_seconds: float) -> float:
    """Seconds the skins' boolean may run: the user's ``skin_time_limit``, else a multiple of the lattice's B-rep time."""
    if cfg.skin_time_limit is not None:
        return float(cfg.skin_time_limit)
    return max(SKIN_TIME_FLOOR, SKIN_TIME_FACTOR * lattice_seconds)


def _preview(g, node_radius, skinned, units: str):
    """The light mesh viewers draw: the lattice's primitives, and its skins see-through."""
    from .mesh_out.preview import lattice_preview

    skins = []
    if skinned is not None:
        meshes = [skinned.part] if skinned.part is not None else [s.mesh for s in skinned.slabs]
        skins = [(m.vertices, m.faces) for m in meshes]
    return lattice_preview(g.nodes, g.struts, g.radii_ends, node_radius, skins, units)


_TASK_CHECK_STRUTS = 1000  # smaller files are checked here: starting workers would cost more than the parts in parallel save


class _StepCheck:
    """The re-import check of a written STEP file, in parts (see :mod:`cqcell.cad.step_check`)."""

    def __init__(self, batch, expected_volume: float, solids: int, faces: int) -> None:
        self._batch, self._expected = batch, (expected_volume, solids, faces)

    def result(self) -> dict:
        from .cad.step_check import combine

        return combine(self._batch.wait(), *self._expected)  # a failed part cancels the others

    def cancel(self) -> None:
        self._batch.cancel()


def _check_on_workers(engine: Engine, struts: int) -> bool:
    """Whether the STEP check of a lattice of ``struts`` runs on the workers (which it starts), not here."""
    return engine.started or struts >= _TASK_CHECK_STRUTS


def _start_step_check(engine: Engine, path: Path, shape, expected_volume: float, solids: int, struts: int) -> _StepCheck:
    """The STEP re-import check as one task per worker, so that it overlaps the STL; here, later, when small."""
    from .cad.step_check import face_count
    from .cad.tasks import step_check_part

    if not _check_on_workers(engine, struts):
        batch = Engine.here().start_map(step_check_part, [0], source=str(path), parts=1)
    else:
        # A worker on another machine cannot read our staging folder: it gets the file's bytes.
        source = engine.share(path.read_bytes()) if engine.remote else str(path)
        parts = engine.nworkers()
        batch = engine.start_map(step_check_part, list(range(parts)), source=source, parts=parts)
    return _StepCheck(batch, expected_volume, solids, face_count(shape))


def solve_density(res: Result, rho: float, iterations: int = 3) -> float:
    """Correct the analytic density solution with the measured mesh volume (secant on d^2)."""
    from .mesh_out.stl import lattice_mesh

    g = res.graph
    d = float(2 * g.radii.max() / max(g.relative_radii.max(), 1e-12))
    vol_cells = res.report["lattice"]["cell_volume"]
    for _ in range(iterations):
        assign_radii(g, None, d, res.config.layers)
        layout = hub_layout_of(res)
        mesh, _ = lattice_mesh(
            g.nodes,
            g.struts,
            g.radii_ends,
            layout,
            res.config.nodes is NodeMode.SPHERE,
            res.config.segments,
            lattice_pieces(len(g.nodes), g.struts, layout.labels),
        )
        measured = mesh.volume / vol_cells
        if abs(measured - rho) < 1e-3 * rho:
            break
        d *= np.sqrt(rho / measured)
    assign_radii(g, None, d, res.config.layers)
    res.report["lattice"]["strut_diameter"]["nominal"] = d
    return d


class Staging:
    """A hidden folder beside the output folder; files move into place only on commit."""

    def __init__(self, out_dir: str | os.PathLike):
        self.out = Path(out_dir)
        if self.out.exists() and not self.out.is_dir():
            raise InputError(f"--out {self.out} is an existing file; give a folder")
        parent = self.out.resolve().parent
        if not parent.exists():
            raise InputError(f"--out {self.out}: the parent folder {parent} does not exist")
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.cqcell-", dir=parent))

    def path(self, name: str) -> Path:
        return self.tmp / name

    def commit(self) -> dict[str, Path]:
        self.out.mkdir(parents=True, exist_ok=True)
        moved = {}
        for f in sorted(self.tmp.iterdir()):
            dest = self.out / f.name
            os.replace(f, dest)
            moved[f.name] = dest
        shutil.rmtree(self.tmp, ignore_errors=True)
        return moved

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)


def write_outputs(
    res: Result,
    stage: Staging,
    stl_name: str = "lattice.stl",
    step_name: str = "lattice.step",
    figures: bool = False,
    engine: Engine | None = None,
    started: float | None = None,
) -> None:
    """Write every file of the stages that ran, each verified first; the STEP check is collected last, as it may still run.

    ``started`` is the ``time.perf_counter()`` of the run's start, for the report's run time.
    """
    cfg, mesh = res.config, res.mesh
    files.write_obj(stage.path("surface_mesh.obj"), mesh.points, mesh.quads, mesh.tris, "cqcell surface mesh")
    last = res.offsets.layers[-1]
    files.write_obj(
        stage.path("offset_mesh.obj"), last, mesh.quads, mesh.tris, "cqcell offset mesh; vertex i is the offset of surface vertex i"
    )
    for k, layer in enumerate(res.offsets.layers[:-1]):
        files.write_obj(stage.path(f"offset_mesh_layer{k + 1}.obj"), layer, mesh.quads, mesh.tris)
    c = res.cells
    files.write_vtu(
        stage.path("cells.vtu"),
        c.points,
        c.hexes,
        c.wedges,
        {
            "layer": (c.hex_layer, c.wedge_layer),
            "partition": (c.hex_partition, c.wedge_partition),
            "is_prism": (np.zeros(len(c.hexes), np.int64), np.ones(len(c.wedges), np.int64)),
        },
    )
    if res.graph is not None:
        g = res.graph
        files.write_json(stage.path("lattice.json"), files.lattice_json(g.nodes, g.struts, g.radii, g.radii_ends, cfg.units.value))
    if res.stl_mesh is not None:
        from .mesh_out.stl import write_mesh

        with _timed(res.report, "write_stl"):
            write_mesh(res.stl_mesh, stage.path(stl_name), cfg.units.value, res.stl_check)
        if stl_name == "lattice.stl":
            with _timed(res.report, "write_3mf"):
                write_mesh(res.stl_mesh, stage.path("lattice.3mf"), cfg.units.value, res.stl_check)
    if cfg.beams_3mf and res.graph is not None:
        _write_beams(res, stage.path("lattice_beams.3mf"))
    if cfg.fem and res.graph is not None:
        from .fem import cells_model

        model = compression_model(res)
        files.atomic_bytes(stage.path("lattice_beams.inp"), model[0].encode())
        files.atomic_bytes(stage.path("cells.inp"), cells_model(res.cells).encode())
        if cfg.solve:
            with _timed(res.report, "fem"):
                fem = solve_compression(model)
            res.report["fem"] = fem
            files.write_json(stage.path("fem.json"), fem)
    if figures:
        _write_figures(res, stage)
    if res.solid is not None:
        from .cad.export import write_checked_step

        pieces = res.report["lattice"]["pieces"]
        first = None
        if res.pending_step_check is not None and step_name == "lattice.step":
            # Written and being checked since the solid was built; this is only the wait.
            with _timed(res.report, "check_step_wait"):
                first = res.pending_step_check.result()
            res.pending_step_check = None
        with _timed(res.report, "check_step"):
            chk = write_checked_step(res.solid.shape, stage.path(step_name), res.solid.volume, cfg.units.value, pieces, first)
        if chk["parameter_curves"]:
            log.info("%s was written again with parameter curves: without them it did not re-import valid", step_name)
        res.report.setdefault("brep", {})["step_reimport"] = chk
        if not chk["ok"]:
            # The kernel's own round trip; the mesh outputs do not depend on it, and nothing is written yet.
            raise InputError(
                f"{step_name} did not re-import as {res.report['lattice']['pieces']} valid solid(s) of the written volume "
                f"{res.solid.volume:.10g} ({chk}): "
                "the CAD kernel's STEP round trip fails on this lattice; --stl-only writes the STL and 3MF without the STEP"
            )
    if engine is not None:
        res.report["memory_peak_mb"] = engine.peak_memory_mb()
    _mass(res)
    if started is not None:
        res.report.setdefault("run", {})["seconds"] = round(time.perf_counter() - started, 2)
    files.write_json(stage.path("report.json"), res.report)
    from .report.html import write_report

    write_report(stage.tmp, res.report, res.preview)  # with whatever figures were drawn


def _write_figures(res: Result, stage: Staging) -> None:
    """The run's figures into the staging folder: those a second process drew (:class:`~cqcell.report.background.FigureJob`), and the rest."""
    from .report.figures import cutaway_figure, write_figures

    job, res.pending_figures = res.pending_figures, None
    if job is not None:
        with _timed(res.report, "figures_wait"):
            try:
                job.result()
            except RuntimeError as exc:  # the second process died or failed: draw here, where its error would show
                log.warning("%s; drawing them again in this process", exc)
                job = None
    with _timed(res.report, "figures"):
        if job is None:
            write_figures(res, stage.tmp)
        else:
            cutaway_figure(res, stage.tmp)


def compression_model(res: Result) -> tuple[str, dict, float, object]:
    """The beam model of the run's compression test (1 % of the layer): its text, node sets, displacement and material."""
    from .fem import beam_model, material

    cfg = res.config
    mat = material(cfg.material, cfg.youngs_modulus, cfg.poisson)
    displacement = 0.01 * cfg.offset * cfg.layers
    text, sets = beam_model(res.graph, res.surface, mat, displacement, cfg.fem_support.value)
    return text, sets, displacement, mat


def solve_compression(model: tuple[str, dict, float, object]) -> dict:
    """CalculiX's solution of a :func:`compression_model`, with the material it used."""
    from .fem import solve

    text, sets, displacement, mat = model
    fem = solve(text, sets, displacement)
    fem.update(material=mat.name, E=mat.E, nu=mat.nu)
    return fem


def check_cell(cfg: Config) -> None:
    """Load the unit cell before any work, so that a bad name or template file stops the run at once."""
    get_template(cfg.cell, cfg.templates)


def _write_beams(res: Result, path: Path) -> None:
    """``lattice_beams.3mf``, read back with lib3mf before it counts as written."""
    from .mesh_out.beams_3mf import read_beams_3mf, write_beams_3mf

    g, cfg = res.graph, res.config
    balls = hub_layout_of(res).R if cfg.nodes is NodeMode.SPHERE else None
    with _timed(res.report, "write_beams"):
        write_beams_3mf(path, g.nodes, g.struts, g.radii_ends, balls, cfg.units.value)
        back = read_beams_3mf(path)
    ok = len(back.beams) == len(g.struts) and np.allclose(back.radii, g.radii_ends, rtol=1e-6)
    res.report["beams_3mf"] = {"beams": len(back.beams), "balls": len(back.balls), "ball_mode": back.ball_mode, "reads_back": bool(ok)}
    if not ok:
        from .errors import ExportError

        raise ExportError(f"{path.name} did not read back with its {len(g.struts)} beams and their radii")


def _run_info(surface_input, name: str | None = None) -> dict:
    """What was run, by which cqcell, when: the report's header (``name`` overrides what the input is called)."""
    from datetime import datetime

    from . import __version__

    if name is None and isinstance(surface_input, (str, os.PathLike)):
        name = Path(surface_input).name
    elif name is None:
        name = f"a {type(surface_input).__module__.split('.')[0]} {type(surface_input).__name__}"
    return {"input": name, "cqcell": __version__, "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")}


def _mass(res: Result) -> None:
    """The mass of what was built, in the run's material, once its volume is known."""
    from .sandwich import mass_g

    r = res.report
    volume = r.get("skins", {}).get("total_volume") or r.get("brep", {}).get("volume") or r.get("stl", {}).get("volume")
    if volume:
        r["mass_g"] = mass_g(volume, res.config.material, res.config.units.value)


def run(
    surface_input,
    cfg: Config,
    out_dir: str | os.PathLike | None,
    until: Stage = Stage.LATTICE,
    progress=None,
    figures: bool = True,
    name: str | None = None,
) -> Result:
    """Run the pipeline up to ``until`` and write its files (and PNG figures) into ``out_dir`` (None: nothing written).

    ``name`` is what the report calls the input (default: its file name, or its type).
    """
    until = Stage(until)
    cfg.validate()
    if until is not Stage.MESH:
        check_cell(cfg)
    started = time.perf_counter()
    stage = Staging(out_dir) if out_dir is not None else None
    res: Result | None = None
    engine = Engine(cfg.scheduler, cfg.workers)
    try:
        if engine.remote:
            engine.client()  # an unreachable scheduler stops the run before any work
        report: dict = {
            "run": _run_info(surface_input, name),
            "config": {k: (v.value if isinstance(v, Enum) else v) for k, v in cfg.__dict__.items()},
        }
        with _timed(report, "read"):
            prepared = prepare(surface_input, cfg)
        res = mesh_stage(prepared, cfg, report)
        if until is not Stage.MESH:
            graph_stage(res)
            if cfg.target_density is not None and until is Stage.LATTICE:
                solve_density(res, cfg.target_density)
        if until is Stage.LATTICE:
            if stage is not None and figures and cfg.stl_only:
                # The STL stage runs in this process alone: the figures take the other core meanwhile. A STEP run keeps
                # them here: beside its B-rep and workers they gained little, and a Ctrl-C test of such a run was lost
                # once in nine runs with the drawing process beside it (exit 0), which it never was without.
                from .report.background import FigureJob
                from .report.figures import figure_inputs

                try:
                    res.pending_figures = FigureJob(figure_inputs(res), stage.tmp)
                except OSError as exc:  # no second process here: the figures are drawn after the STL
                    log.info("figures drawn in this process: %s", exc)
            solid_stage(res, progress, stage, engine)
        if stage is not None:
            write_outputs(res, stage, figures=figures, engine=engine, started=started)
            res.files = stage.commit()
        return res
    except BaseException:
        if res is not None and res.pending_step_check is not None:
            res.pending_step_check.cancel()
        if res is not None and res.pending_figures is not None:
            res.pending_figures.cancel()
        if stage is not None:
            stage.abort()
        raise
    finally:
        engine.close()
