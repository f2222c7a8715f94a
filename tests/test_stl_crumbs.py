"""Shells of a union that enclose no volume are left out of the mesh; small real pieces stay."""

from __future__ import annotations

import numpy as np
import trimesh

from cqcell.mesh_out.stl import _without_crumbs, check_mesh


def test_shells_of_no_volume_go_and_a_small_body_stays():
    cube = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]])
    crumb = trimesh.creation.box(bounds=[[3, 0, 0], [3 + 1e-4, 1e-4, 1e-4]])  # 1e-12: a body by its sign
    void = trimesh.creation.box(bounds=[[0.4] * 3, [0.4 + 1e-4] * 3])
    void.invert()  # wound inwards: a void of -1e-12
    speck = trimesh.creation.box(bounds=[[5, 0, 0], [5.1, 0.1, 0.1]])  # 1e-3: small, but material
    mesh = trimesh.util.concatenate([cube, crumb, void])
    before = check_mesh(mesh)
    assert before.bodies == 2 and before.cavities == 1 and not before.ok
    kept, after, count = _without_crumbs(mesh, before, 1, length=1.0)
    assert count == 2 and after.ok and after.bodies == 1 and after.cavities == 0
    assert np.isclose(kept.volume, 1.0, rtol=0, atol=1e-12) and len(kept.faces) == len(cube.faces)
    with_speck = trimesh.util.concatenate([cube, speck])
    check = check_mesh(with_speck)
    same, again, none = _without_crumbs(with_speck, check, 1, length=1.0)
    assert none == 0 and same is with_speck and again.bodies == 2
