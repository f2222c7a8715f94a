"""The Python API: ``cqcell.lattice(surface, cell_size=..., offset=..., cell=..., strut_diameter=...)``."""

from __future__ import annotations

from .config import Config
from .diagnostics import api_diagnostics, progress_bar
from .docs import LATTICE_DOC
from .pipeline import Stage, check_cell, run


def lattice(
    surface,
    cell_size: float,
    offset: float,
    cell: str = "thesis",
    strut_diameter: float | None = None,
    out_dir=None,
    progress=None,
    **options,
):
    with api_diagnostics():
        return _lattice(surface, cell_size, offset, cell, strut_diameter, out_dir, progress_bar(progress), **options)


def _lattice(surface, cell_size, offset, cell, strut_diameter, out_dir, progress, **options):
    from .cad.editor import make_workplane

    grading = options.pop("strut_grading", None)
    cfg = Config(
        cell_size=cell_size,
        offset=offset,
        cell=cell,
        strut_diameter=strut_diameter,
        strut_grading=grading if isinstance(grading, str) else None,
        **options,
    )
    if callable(grading):
        from .pipeline import graph_stage, mesh_stage, prepare, solid_stage

        cfg.validate()
        check_cell(cfg)
        res = mesh_stage(prepare(surface, cfg), cfg, {})
        graph_stage(res, grading=grading)
        solid_stage(res, progress)
    else:
        res = run(surface, cfg, out_dir, until=Stage.LATTICE, progress=progress, figures=out_dir is not None)
    return make_workplane(res)


lattice.__doc__ = LATTICE_DOC


def register_workplane_plugin() -> None:
    """Make ``cq.Workplane().cqcellLattice(...)`` available."""
    from .cad.editor import register_plugin

    register_plugin(lattice)


register_workplane_plugin()
