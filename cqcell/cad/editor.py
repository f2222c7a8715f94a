"""CadQuery objects for scripts and CQ-editor: the lattice as a Workplane, an Assembly by layer, and a Workplane plugin."""

from __future__ import annotations

from collections.abc import Callable

import cadquery as cq
import numpy as np

from .solids import compound, strut_solid


class LatticePreview(cq.Workplane):
    """A light view of a lattice that CQ-editor, OCP CAD Viewer and notebooks draw at once.

    Its one object is a ``cq.Compound`` of surfaceless faces carrying cqcell's
    own low-poly mesh (see :mod:`cqcell.cad.display`), so no viewer meshes
    the B-rep. ``preview.mesh`` is that mesh as arrays, ``preview.trimesh``
    as a ``trimesh.Trimesh`` and ``preview.solid`` the full fused solid.
    """

    mesh = None  # cqcell.mesh_out.preview.Preview
    solid: cq.Shape | None = None

    @property
    def trimesh(self):
        import trimesh

        v, f = self.mesh.merged()
        return trimesh.Trimesh(v, f, process=False)

    def _repr_javascript_(self):
        return None  # CadQuery's repr meshes the shape; the HTML view below draws the mesh as it is

    def _repr_html_(self) -> str:
        import html

        from ..report.viewer import standalone_html

        page = standalone_html(self.mesh, height="440px")
        return f'<iframe srcdoc="{html.escape(page, quote=True)}" style="width:100%;height:480px;border:0"></iframe>'


def make_preview(mesh, solid: cq.Shape | None) -> LatticePreview:
    """Wrap a :class:`~cqcell.mesh_out.preview.Preview` for viewers."""
    from .display import mesh_compound

    wp = LatticePreview(obj=None)
    wp.objects = [mesh_compound([(p.vertices, p.faces) for p in mesh.parts])]
    wp.mesh = mesh
    wp.solid = solid
    return wp


class LatticeWorkplane(cq.Workplane):
    """A ``cq.Workplane`` holding the fused lattice solid, plus the arrays that made it.

    ``result.val()`` is the solid (a Compound of Solids for several bodies).
    ``show_object(result.preview)`` draws the lattice at once in CQ-editor or
    OCP CAD Viewer; ``show_object(result)`` meshes the full B-rep for display,
    which takes longer than building it. In a notebook, ``result`` itself is
    shown by the light view. ``result.assembly`` groups the struts by layer;
    ``result.surface_mesh``, ``result.offset_points``, ``result.graph`` and
    ``result.stl_mesh`` hold the intermediate stages.
    """

    pipeline = None  # cqcell.pipeline.Result
    assembly: cq.Assembly | None = None
    _preview: LatticePreview | None = None

    @property
    def preview(self) -> LatticePreview | None:
        """The light view (built on first use); None when the run made no mesh."""
        if self._preview is None and self.pipeline is not None and self.pipeline.preview is not None:
            self._preview = make_preview(self.pipeline.preview, self.objects[0] if self.objects else None)
        return self._preview

    def _repr_javascript_(self):
        return None if self.preview is not None else super()._repr_javascript_()

    def _repr_html_(self):
        return None if self.preview is None else self.preview._repr_html_()

    @property
    def surface_mesh(self):
        return None if self.pipeline is None else self.pipeline.mesh

    @property
    def offset_points(self):
        return None if self.pipeline is None else self.pipeline.offsets.layers

    @property
    def graph(self):
        return None if self.pipeline is None else self.pipeline.graph

    @property
    def stl_mesh(self):
        return None if self.pipeline is None else self.pipeline.stl_mesh

    @property
    def report(self) -> dict:
        return {} if self.pipeline is None else self.pipeline.report


def make_workplane(result) -> LatticeWorkplane:
    """Wrap a pipeline result: one ``cq.Solid`` per body, as one Solid or a Compound of them; nothing without a B-rep."""
    objs = []
    if result.solid is not None:
        solids = cq.Shape.cast(result.solid.shape).Solids()
        objs = [solids[0] if len(solids) == 1 else cq.Compound.makeCompound(solids)]
    wp = LatticeWorkplane(obj=None)
    wp.objects = objs
    wp.pipeline = result
    wp.assembly = assembly_by_layer(result.graph) if result.graph is not None else None
    return wp


def assembly_by_layer(graph, max_struts: int = 20000) -> cq.Assembly:
    """Unfused strut cylinders grouped by cell layer, one part per layer, coloured by layer."""
    asm = cq.Assembly(name="cqcell_lattice")
    layers = np.unique(graph.layer)
    colors = ["steelblue", "darkorange", "seagreen", "firebrick", "slateblue", "goldenrod"]
    for k in layers.tolist():
        idx = np.flatnonzero(graph.layer == k)[:max_struts]
        solids = [strut_solid(graph.nodes[a], graph.nodes[b], r0, r1) for (a, b), (r0, r1) in zip(graph.struts[idx], graph.radii_ends[idx])]
        asm.add(cq.Shape.cast(compound(solids)), name=f"layer_{k}", color=cq.Color(colors[k % len(colors)]))
    return asm


def _plugin_input(wp: cq.Workplane):
    """Faces picked from a solid stay part of it, so their layer goes under the skin, into the material."""
    from .tessellate import PartFaces

    vals = wp.vals()
    solid = wp.findSolid(searchStack=True, searchParents=True) if vals and all(isinstance(v, cq.Face) for v in vals) else None
    return vals if solid is None else PartFaces(solid, list(vals))


def register_plugin(runner: Callable) -> None:
    """Add ``cq.Workplane.cqcellLattice(cell_size, offset, ...)`` and ``cqcellLighten(skin, ...)``, as CadQuery documents plugins.

    ``cqcellLattice`` builds the lattice on the faces, shells or solids on the
    stack (``skin=`` adds face sheets) and puts the fused solid on a new
    stack entry. ``cqcellLighten`` turns the solid on the stack into the same
    part made of its own outer skin with the conformal layer inside it.
    """

    def cqcellLattice(
        self,
        cell_size: float,
        offset: float,
        cell: str = "thesis",
        strut_diameter: float | None = None,
        **options,
    ):
        res = runner(_plugin_input(self), cell_size=cell_size, offset=offset, cell=cell, strut_diameter=strut_diameter, **options)
        res.parent = self  # chains like newObject, and keeps .graph, .report and .assembly
        return res

    def cqcellLighten(
        self,
        skin: float,
        cell_size: float,
        layers: int = 1,
        offset: float | None = None,
        core: str = "solid",
        drain_holes: float | None = None,
        cell: str = "thesis",
        strut_diameter: float | None = None,
        **options,
    ):
        solid = self.findSolid(searchStack=True, searchParents=True)
        res = runner(
            solid,
            cell_size=cell_size,
            offset=offset if offset is not None else cell_size,
            cell=cell,
            strut_diameter=strut_diameter,
            skin=skin,
            layers=layers,
            core=core,
            drain_holes=drain_holes,
            **options,
        )
        res.parent = self
        return res

    cq.Workplane.cqcellLattice = cqcellLattice
    cq.Workplane.cqcellLighten = cqcellLighten
