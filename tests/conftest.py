"""Fixtures: STL writers for hand-made inputs, the real test models, the thesis tables, and the --runslow switch."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
TABLES = DATA / "thesis_tables.json"
#: CLI flags for a quick lattice on the small test shapes of :mod:`cqcell.shapes`.
SMALL = ["--cell-size", "0.5", "--offset", "0.4", "--angle-criterion", "1.0", "--sample-length", "0.1"]


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="run thesis-scale tests")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow (thesis scale); run with --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


def write_binary_stl(path: Path, tris: np.ndarray, header: bytes = b"cqcell test", count: int | None = None) -> Path:
    tris = np.asarray(tris, dtype=np.float32)
    rec = np.zeros(len(tris), dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = tris
    n = len(tris) if count is None else count
    path.write_bytes(header.ljust(80, b" ")[:80] + struct.pack("<I", n) + rec.tobytes())
    return path


def write_ascii_stl(path: Path, tris: np.ndarray) -> Path:
    lines = ["solid test"]
    for t in tris:
        lines += (
            ["facet normal 0 0 0", " outer loop"]
            + [f"  vertex {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in t]
            + [" endloop", "endfacet"]
        )
    lines.append("endsolid test")
    path.write_text("\n".join(lines) + "\n")
    return path


def grid_tris(nx: int = 4, ny: int = 3, size: float = 1.0, z=lambda x, y: 0.0 * x) -> np.ndarray:
    """A square-grid height field, two triangles per cell, normals up."""
    xs, ys = np.meshgrid(np.linspace(0, size * nx, nx + 1), np.linspace(0, size * ny, ny + 1), indexing="ij")
    p = np.stack([xs, ys, z(xs, ys)], -1)
    tris = []
    for i in range(nx):
        for j in range(ny):
            a, b, c, d = p[i, j], p[i + 1, j], p[i + 1, j + 1], p[i, j + 1]
            tris += [[a, b, c], [a, c, d]]
    return np.array(tris)


def model_triangles(name: str) -> np.ndarray:
    """A real test model as a triangle soup (n, 3, 3).

    ``fandisk`` is read from ``tests/data/fandisk.ply`` (the classic quad-remeshing
    benchmark: closed, creased). ``torus`` (closed, genus 1) and ``capsule``
    (closed, doubly curved ends) are generated with trimesh, at the sizes and
    triangle counts of the trimesh project's models of those names.
    """
    import trimesh

    if name == "fandisk":
        m = trimesh.load(DATA / "fandisk.ply", process=False)
    elif name == "torus":
        m = trimesh.creation.torus(major_radius=1.0, minor_radius=0.5, major_sections=100, minor_sections=44)
    elif name == "capsule":
        m = trimesh.creation.capsule(height=1.0, radius=1.0, count=[50, 50])
    else:
        raise KeyError(name)
    return np.asarray(m.triangles)


def admesh_fields(stl) -> dict[str, str]:
    """admesh's report on an STL as {field: first word of its value}."""
    import subprocess

    out = subprocess.run(["admesh", str(stl)], capture_output=True, check=True).stdout.decode(errors="replace")
    return {k.strip(): v.strip().split()[0] for k, v in (line.split(":", 1) for line in out.splitlines() if ":" in line)}


@pytest.fixture(scope="session")
def thesis() -> dict:
    return json.loads(TABLES.read_text())


@pytest.fixture
def cli(tmp_path):
    """Run the CLI in-process; returns (status, stdout, stderr)."""
    from cqcell.cli import main

    def run(*argv, capsys=None):
        return main([str(a) for a in argv])

    return run
