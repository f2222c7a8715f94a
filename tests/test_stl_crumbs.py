"""Shells of a union that enclose no volume are left out of the mesh; small real pieces stay."""

from __future__ import annotations

import numpy as np
import trimesh

from cqcell.mesh_out.stl import check_mesh, without_strays


def test_shells_of_no_volume_go_and_a_small_body_stays():
    cube = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]])
    crumb = trimesh.creation.box(bounds=[[3, 0, 0], [3 + 1e-4, 1e-4, 1e-4]])  # 1e-12: a body by its sign
    void = trimesh.creation.box(bounds=[[0.4] * 3, [0.4 + 1e-4] * 3])
    void.invert()  # wound inwards: a void of -1e-12
    speck = trimesh.creation.box(bounds=[[5, 0, 0], [5.1, 0.1, 0.1]])  # 1e-3: small, but material
    mesh = trimesh.util.concatenate([cube, crumb, void])
    before = check_mesh(mesh)
    assert before.bodies == 2 and before.cavities == 1 and not before.ok
    kept, after, count, loose = without_strays(mesh, before, 1, 1.0, trimmed=False)
    assert count == 2 and loose == 0 and after.ok and after.bodies == 1 and after.cavities == 0
    assert np.isclose(kept.volume, 1.0, rtol=0, atol=1e-12) and len(kept.faces) == len(cube.faces)
    with_speck = trimesh.util.concatenate([cube, speck])
    check = check_mesh(with_speck)
    same, again, none, loose = without_strays(with_speck, check, 1, 1.0, trimmed=False)
    assert none == 0 and loose == 0 and same is with_speck and again.bodies == 2


def test_a_trimmed_mesh_loses_its_small_loose_pieces_only():
    cube = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]])
    sliver = trimesh.creation.box(bounds=[[3, 0, 0], [3.05, 0.05, 0.05]])  # 1.25e-4: under LOOSE
    piece = trimesh.creation.box(bounds=[[5, 0, 0], [5.2, 0.2, 0.2]])  # 8e-3: over it
    mesh = trimesh.util.concatenate([cube, sliver])
    check = check_mesh(mesh)
    kept, after, crumbs, loose = without_strays(mesh, check, 1, 1.0, trimmed=True)
    assert (crumbs, loose) == (0, 1) and after.ok and np.isclose(kept.volume, 1.0)
    assert without_strays(mesh, check, 1, 1.0, trimmed=False)[3] == 0  # untrimmed, a small piece is material
    both = trimesh.util.concatenate([cube, sliver, piece])
    assert without_strays(both, check_mesh(both), 1, 1.0, trimmed=True)[3] == 0  # one extra too large: none go
