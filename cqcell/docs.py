"""Docstrings of the public functions, shared by the light wrappers in :mod:`cqcell` and their implementations.

``help(cqcell.lattice)`` then lists every parameter without importing the
CAD kernel. The Other Parameters come from :class:`cqcell.Config`'s own
Attributes, so a new field is documented in one place.
"""

from __future__ import annotations

from .config import Config

_NAMED = {"cell_size", "offset", "cell", "strut_diameter"}  # lattice() takes these by name


def _config_parameters() -> str:
    """The Attributes section of :class:`Config` without the fields ``lattice`` names itself."""
    doc = Config.__doc__ or ""
    body = doc.split("----------\n", 1)[1] if "----------\n" in doc else ""
    out, keep = [], False
    for line in body.splitlines():
        if line.startswith("    ") and not line.startswith("        ") and " : " in line:
            keep = not any(n.strip() in _NAMED for n in line.split(" : ")[0].split(","))
        if keep:
            out.append(line)
    return "\n".join(out).rstrip()


LATTICE_DOC = (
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
    progress : bool, callable or None
        ``True`` shows a progress bar (``tqdm.auto``, so also in notebooks)
        while the B-rep's nodes are built; a callable gets ``(done, total)``.
    **options
        Any other :class:`cqcell.Config` field, listed under Other Parameters.
        A callable ``strut_grading`` gets the node positions (n, 3) and their
        height h (n,) across the layers and returns diameters (n,).

    Returns
    -------
    cqcell.cad.editor.LatticeWorkplane
        A ``cq.Workplane`` with the fused solid (``.val()``: one ``cq.Solid``,
        or a Compound of Solids for several bodies), plus ``.preview`` (a
        light mesh that CQ-editor, OCP CAD Viewer and notebooks draw at once:
        ``show_object(lat.preview)``), ``.assembly``, ``.surface_mesh``,
        ``.graph``, ``.stl_mesh`` and ``.report``.

    Raises
    ------
    cqcell.errors.InputError
        Bad input or parameters; the message names the keyword to change.
        The cell name and the parameters are checked before any meshing.

    Warns
    -----
    cqcell.CqcellWarning
        Repairs of the input, regions left out, a thinner default diameter,
        and fallbacks, each with its count.

    Other Parameters
    ----------------
"""
    + _config_parameters()
    + "\n"
)
