"""``--3mf-beams``: the lattice as a 3MF beam lattice, read back with lib3mf."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

from cqcell.cli import main
from cqcell.mesh_out.beams_3mf import BEAM_NS, read_beams_3mf
from cqcell.shapes import two_planes

from .conftest import SMALL, write_binary_stl


@pytest.fixture(scope="module")
def beams_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("beams")
    stl = write_binary_stl(tmp / "p.stl", two_planes())
    out = tmp / "o"
    args = ["run", str(stl), *SMALL, "--cell", "bcc", "--strut-grading", "linear:0.04:0.08", "--stl-only", "--3mf-beams", "--units", "inch"]
    assert main([*args, "--out", str(out), "-q"]) == 0
    return out


def test_writing_keeps_the_callers_locale(tmp_path):
    import locale

    from cqcell.mesh_out.beams_3mf import write_beams_3mf

    before = locale.setlocale(locale.LC_ALL)
    write_beams_3mf(tmp_path / "b.3mf", np.eye(3), np.array([[0, 1], [1, 2]]), np.full((2, 2), 0.1), None)
    read_beams_3mf(tmp_path / "b.3mf")
    assert locale.setlocale(locale.LC_ALL) == before  # lib3mf sets "C", which made Python read files as ASCII


def test_thin_struts_keep_their_radii(tmp_path):
    from cqcell.mesh_out.beams_3mf import write_beams_3mf

    ends = np.array([[0.0026564611, 0.0031], [0.0031, 0.0026564611]])
    write_beams_3mf(tmp_path / "t.3mf", np.eye(3) * 0.1, np.array([[0, 1], [1, 2]]), ends, np.full(3, 0.004))
    b = read_beams_3mf(tmp_path / "t.3mf")
    np.testing.assert_allclose(b.radii, ends, rtol=1e-6)  # 6 decimals, lib3mf's default, gave 1.7e-4
    np.testing.assert_allclose(b.ball_radii, 0.004, rtol=1e-6)


def test_beam_file_holds_the_lattice_graph(beams_run):
    lat = json.loads((beams_run / "lattice.json").read_text(encoding="utf-8"))
    nodes, struts, ends = np.array(lat["nodes"]), np.array(lat["struts"]), np.array(lat["radii_ends"])
    b = read_beams_3mf(beams_run / "lattice_beams.3mf")
    assert BEAM_NS in b.required and b.units == "Inch"
    # Every strut is one beam between the same two points (float32 in the file), with its graded radii.
    assert len(b.beams) == len(struts)
    np.testing.assert_allclose(b.nodes[b.beams], nodes[struts], atol=1e-5)
    np.testing.assert_allclose(b.radii, ends, rtol=1e-6)  # float32 in the file
    assert not np.allclose(b.radii[:, 0], b.radii[:, 1])  # graded: the ends differ
    # One ball per node, no smaller than its largest strut, as in the STL's spheres.
    assert b.ball_mode == "Mixed" and len(b.balls) == len(np.unique(struts))
    rmax = np.zeros(len(b.nodes))
    np.maximum.at(rmax, b.beams.ravel(), b.radii.ravel())
    assert np.all(b.ball_radii >= rmax[b.balls] - 1e-12)
    # Much smaller than the triangle mesh of the same lattice.
    assert (beams_run / "lattice_beams.3mf").stat().st_size * 20 < (beams_run / "lattice.3mf").stat().st_size
    rep = json.loads((beams_run / "report.json").read_text(encoding="utf-8"))
    assert rep["beams_3mf"]["reads_back"] and "lattice_beams.3mf" in (beams_run / "report.html").read_text(encoding="utf-8")


def test_a_reader_without_the_extension_refuses_the_file(beams_run, tmp_path):
    exe = shutil.which("prusa-slicer")
    if exe is None:
        pytest.skip("prusa-slicer is not installed (.ci/run installs it)")
    r = subprocess.run(
        [exe, "--export-gcode", str(beams_run / "lattice_beams.3mf"), "--output", str(tmp_path / "x.gcode")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert not (tmp_path / "x.gcode").exists(), "a slicer without the beam lattice extension must not print an empty part"
    assert "failed" in (r.stdout + r.stderr).lower()
