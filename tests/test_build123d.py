"""cqcell for build123d (the ``build123d`` extra): a Part that unions with a user's plate."""

from __future__ import annotations

import pytest

bd = pytest.importorskip("build123d", reason='the build123d extra is not installed (pip install -e ".[build123d]")')


def test_cadquery_and_build123d_share_one_ocp():
    import cadquery as cq

    import cqcell.api  # noqa: F401

    box = cq.Workplane().box(2, 3, 4).val()
    assert abs(bd.Solid(box.wrapped).volume - 24) < 1e-9
    assert box.toVtkPolyData().GetNumberOfPolys() == 12  # cadquery's VTK half of OCP is intact


def test_lattice_is_a_part_that_unions_with_a_plate():
    import cqcell.build123d

    plate = bd.Box(40, 24, 4)
    top = plate.faces().sort_by(bd.Axis.Z)[-1]
    lat = cqcell.build123d.lattice(top, cell_size=8, offset=5, cell="bcc", strut_diameter=1.0)
    assert isinstance(lat, bd.Part) and len(lat.solids()) == 1 and lat.is_valid
    assert abs(lat.volume - lat.lattice.report["brep"]["volume"]) < 1e-6 * lat.volume
    # The layer stands on the top face (z = 2) and reaches the offset.
    bb = lat.bounding_box()
    assert bb.min.Z < 2 < bb.max.Z and abs(bb.max.Z - (2 + 5)) < 1.0
    part = plate + lat
    assert len(part.solids()) == 1 and part.is_valid
    # Only the node spheres on the face dip into the plate: the union loses a little, never more than the lattice.
    assert plate.volume + 0.9 * lat.volume < part.volume < plate.volume + lat.volume
