"""The light display path: ``lat.preview`` for CAD viewers and the notebook view, drawn without meshing the B-rep."""

from __future__ import annotations

import numpy as np
import pytest

import cqcell
from cqcell.shapes import half_cylinder


@pytest.fixture(scope="module")
def lat():
    return cqcell.lattice(half_cylinder(radius=1, height=0.8), cell_size=0.4, offset=0.3, cell="bcc", strut_diameter=0.05)


def test_preview_is_drawn_from_its_own_triangles(lat):
    import cadquery as cq
    from OCP.BRep import BRep_Tool
    from OCP.Prs3d import Prs3d_Drawer
    from OCP.StdPrs import StdPrs_ToolTriangulatedShape
    from OCP.TopLoc import TopLoc_Location

    pre = lat.preview
    assert isinstance(pre, cq.Workplane) and pre.solid is lat.val() and isinstance(lat.val(), cq.Solid)
    shape = pre.val()
    # CQ-editor's display settings: the faces count as meshed already, so its viewer meshes nothing.
    drawer = Prs3d_Drawer()
    drawer.SetDeviationCoefficient(1e-5)
    drawer.SetDeviationAngle(0.1)
    assert StdPrs_ToolTriangulatedShape.IsTessellated_s(shape.wrapped, drawer)
    faces = shape.Faces()
    assert sum(BRep_Tool.Triangulation_s(f.wrapped, TopLoc_Location()).NbTriangles() for f in faces) == pre.mesh.triangles
    # The light mesh covers the lattice: its bounding box is the graph's grown by at most a node sphere.
    g = lat.graph
    v = pre.trimesh.vertices
    grow = 2.0 * float(g.radii_ends.max()) * 3
    assert np.all(v.min(0) >= g.nodes.min(0) - grow) and np.all(v.max(0) <= g.nodes.max(0) + grow)
    assert np.all(v.min(0) <= g.nodes.min(0)) and np.all(v.max(0) >= g.nodes.max(0))
    # Far fewer triangles than the watertight STL mesh, which viewers need not draw.
    assert pre.mesh.triangles < len(lat.stl_mesh.faces) / 2


def test_notebook_shows_the_light_view_not_cadquerys_mesh(lat):
    assert lat._repr_javascript_() is None
    page = lat._repr_html_()
    assert page.startswith("<iframe srcdoc=") and "THREE.WebGLRenderer" in page
    # Its size is the mesh and three.js, not the B-rep's tessellation.
    assert len(page) < 3 * 700_000 + 40 * lat.preview.mesh.triangles
