"""Vertices that float32 joins: the mesh check sees the file's topology, and the clean-up parts them."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import trimesh

from cqcell.mesh_out.stl import check_mesh, write_mesh
from cqcell.mesh_out.twins import float32_twins, separate_twins

from .conftest import admesh_fields


def _two_cubes_touching_along_an_edge() -> trimesh.Trimesh:
    """Unit cubes [0,1]^3 and [1,2]x[1,2]x[0,1], each with its own vertices: closed in memory, one line of contact."""
    a = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]])
    b = trimesh.creation.box(bounds=[[1, 1, 0], [2, 2, 1]])
    return trimesh.Trimesh(np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + len(a.vertices)]), process=False)


def test_float32_twins_map_each_vertex_to_the_smallest_index_at_its_float32_position():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [1e-9, 0, 0], [1 + 1e-9, 0, 0], [2, 0, 0]])
    assert float32_twins(v).tolist() == [0, 1, 2, 1, 4]  # 1e-9 is a float32 of its own; 1 + 1e-9 rounds to 1
    assert float32_twins(np.zeros((0, 3))).tolist() == []


def test_touching_sheets_fail_the_check_as_a_reader_sees_them_until_they_are_parted(tmp_path):
    mesh = _two_cubes_touching_along_an_edge()
    before = check_mesh(mesh, expected_bodies=2)
    # The two vertex pairs on the shared edge become one in the file: that edge is used four times.
    assert not before.ok and before.overused_edges == 1

    v, moved = separate_twins(mesh.vertices, mesh.faces, length=1.0)
    assert moved == 4
    parted = trimesh.Trimesh(v, mesh.faces, process=False)
    after = check_mesh(parted, expected_bodies=2)
    assert after.ok and after.bodies == 2
    assert np.all(float32_twins(v) == np.arange(len(v)))
    # Each copy moved into its own cube, by at most TWIN_STEP of the length: the volume is the cubes' to 1e-4.
    assert after.volume == pytest.approx(2.0, rel=1e-4)
    assert np.abs(v - mesh.vertices).max() <= 2.5e-5 + 1e-15
    if shutil.which("admesh"):
        stl = tmp_path / "cubes.stl"
        write_mesh(parted, stl, check=after)
        fields = admesh_fields(stl)
        assert fields["Number of parts"] == "2" and fields["Backwards edges"] == "0" and fields["Facets reversed"] == "0"


def test_a_mesh_without_twins_is_left_alone():
    box = trimesh.creation.box()
    v, moved = separate_twins(box.vertices, box.faces, length=1.0)
    assert moved == 0 and np.array_equal(v, box.vertices)
