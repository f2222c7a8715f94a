"""The Python API: ``cqcell.lattice(surface, cell_size=..., offset=..., cell=..., strut_diameter=...)``."""

from __future__ import annotations

from .config import Config
from .pipeline import Stage, run


def lattice(surface, cell_size: float, offset: float, cell: str = "thesis", strut_diameter: float | None = None, out_dir=None, **options):
    """Build a conformal lattice on a surface.

    Parameters
    ----------
    surface : path, (f, 3, 3) array, trimesh.Trimesh, cq.Workplane or cq.Shape
        The surface or part: a mesh file (STL, OBJ, PLY, OFF, 3MF, GLB) or a
        B-rep file (STEP, IGES, BREP), triangles, or CadQuery shapes. A closed
        part gets its layer inside the material (``side="out"``: outside);
        an open surface along its normals (``flip=True``: against them).
    cell_size, offset : float
        Element side L and layer thickness D, model units.
    cell : str
        Unit-cell template name.
    strut_diameter : float or None
        Constant diameter; 12 % of ``cell_size`` when None.
    out_dir : path or None
        Also write the files of ``cqcell run`` there.
    **options
        Any other :class:`cqcell.Config` field (``layers``, ``flip``, ``strut_grading``, ``stl_only``, ...).

    Returns
    -------
    cqcell.cad.editor.LatticeWorkplane
        A ``cq.Workplane`` with the fused solid (``show_object`` it), plus
        ``.assembly``, ``.surface_mesh``, ``.graph``, ``.stl_mesh`` and ``.report``.
    """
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

        res = mesh_stage(prepare(surface, cfg), cfg, {})
        graph_stage(res, grading=grading)
        solid_stage(res)
    else:
        res = run(surface, cfg, out_dir, until=Stage.LATTICE, figures=out_dir is not None)
    return make_workplane(res)


def register_workplane_plugin() -> None:
    """Make ``cq.Workplane().cqcellLattice(...)`` available."""
    from .cad.editor import register_plugin

    register_plugin(lattice)


register_workplane_plugin()
