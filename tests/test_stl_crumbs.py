"""Shells of a union that enclose no volume are left out of the mesh; small real pieces stay."""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh

from cqcell.mesh_out.stl import check_mesh, shell_check, without_strays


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


def test_the_check_less_some_shells_is_the_check_of_the_mesh_without_them():
    cube = trimesh.creation.box(bounds=[[0, 0, 0], [2, 2, 2]])
    void = trimesh.creation.icosphere(subdivisions=2, radius=0.4)
    void.apply_translation([1, 1, 1])
    void.invert()
    ball = trimesh.creation.icosphere(subdivisions=1, radius=0.5)
    ball.apply_translation([4, 0, 0])
    torn = trimesh.creation.box(bounds=[[6, 0, 0], [7, 1, 1]])
    torn = trimesh.Trimesh(torn.vertices, torn.faces[1:], process=False)  # one facet gone: three open edges
    flipped = trimesh.creation.box(bounds=[[8, 0, 0], [9, 1, 1]])
    flipped.faces[0] = flipped.faces[0][::-1]  # winding broken, edges still used twice
    parts = [cube, void, ball, torn, flipped]
    mesh = trimesh.util.concatenate(parts)
    whole, stats = shell_check(mesh, 1)
    assert whole == check_mesh(mesh, 1) and whole.open_edges == 3 and not whole.winding_consistent
    assert int(np.count_nonzero(stats.faces)) == len(parts)
    first = np.cumsum([0] + [len(p.faces) for p in parts])
    shell_of_part = [int(stats.face_shell[a]) for a in first[:-1]]
    for drop_parts in ([1], [2, 3], [3, 4], [1, 2, 3, 4], []):
        drop = np.zeros(len(stats.faces), dtype=bool)
        drop[[shell_of_part[i] for i in drop_parts]] = True
        rest = trimesh.util.concatenate([p for i, p in enumerate(parts) if i not in drop_parts])
        expected = check_mesh(rest, 1)
        got = stats.check(1, drop)
        assert np.isclose(got.volume, expected.volume, rtol=1e-12)
        assert dataclasses.replace(got, volume=expected.volume) == expected, drop_parts
