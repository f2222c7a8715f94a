"""The CLI contract: outputs, exit codes, one error line, nothing half-written, determinism."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cqcell.cli import main
from cqcell.shapes import half_cylinder, two_planes

from .conftest import SMALL, grid_tris, write_ascii_stl, write_binary_stl


@pytest.fixture
def planes_stl(tmp_path):
    return write_binary_stl(tmp_path / "planes.stl", two_planes())


def _error(capsys, status, argv):
    assert main([str(a) for a in argv]) == status
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:"), err
    assert "Traceback" not in err[0]
    return err[0]


def test_mesh_writes_the_contract_files(planes_stl, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["mesh", str(planes_stl), *SMALL, "--out", str(out), "-q"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"surface_mesh.obj", "offset_mesh.obj", "cells.vtu", "report.json"} <= names
    assert not [n for n in names if n.startswith(".")]
    import meshio

    from cqcell.mesh_out.files import read_obj

    pts, q, t = read_obj(out / "surface_mesh.obj")
    opts, oq, ot = read_obj(out / "offset_mesh.obj")
    np.testing.assert_array_equal(q, oq)
    np.testing.assert_array_equal(t, ot)
    d = np.linalg.norm(opts - pts, axis=1)
    assert d.min() >= 0.4 * 0.999
    cells = meshio.read(out / "cells.vtu")
    assert {"layer", "partition", "is_prism"} <= set(cells.cell_data)
    rep = json.loads((out / "report.json").read_text())
    assert rep["mesh"]["conformity"]["open_interior_edges"] == 0


def test_thesis_boundary_matching_from_the_command_line(planes_stl, tmp_path):
    out = tmp_path / "o"
    argv = ["mesh", str(planes_stl), *SMALL, "--boundary-matching", "thesis", "--out", str(out), "-q"]
    assert main(argv) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["config"]["boundary_matching"] == "thesis"
    assert rep["mesh"]["repairs"]["lines_equal"] + rep["mesh"]["repairs"]["lines_unequal"] == 1  # the one crease
    assert rep["mesh"]["conformity"]["open_interior_edges"] == 0


def test_flip_sends_the_offset_to_the_other_side(tmp_path):
    stl = write_binary_stl(tmp_path / "g.stl", grid_tris(4, 4))
    for flag, sign in (([], 1), (["--flip"], -1)):
        out = tmp_path / f"o{sign}"
        assert main(["mesh", str(stl), "--cell-size", "1", "--offset", "0.5", "--out", str(out), "-q", *flag]) == 0
        from cqcell.mesh_out.files import read_obj

        off = read_obj(out / "offset_mesh.obj")[0]
        assert np.allclose(off[:, 2], 0.5 * sign)


def test_config_file_and_flags_override(tmp_path, planes_stl):
    cfg = tmp_path / "c.toml"
    cfg.write_text("cell-size = 0.5\noffset = 0.3\nangle_criterion = 1.0\nsample-length = 0.1\n")
    out = tmp_path / "o"
    assert main(["mesh", str(planes_stl), "--config", str(cfg), "--offset", "0.4", "--out", str(out), "-q"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["config"]["offset"] == 0.4 and rep["config"]["cell_size"] == 0.5


def test_unknown_config_key_names_it(tmp_path, planes_stl, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("cell-size = 0.5\noffset = 0.3\nstrut_diamter = 0.1\n")
    msg = _error(capsys, 2, ["mesh", planes_stl, "--config", cfg, "--out", tmp_path / "o"])
    assert "strut_diamter" in msg


def _bad_files(tmp_path):
    files = {}
    (tmp_path / "empty.stl").write_bytes(b"")
    files["empty"] = (tmp_path / "empty.stl", "empty")
    (tmp_path / "nofacets.stl").write_text("solid x\nendsolid x\n")
    files["no facets"] = (tmp_path / "nofacets.stl", "no triangles")
    p = write_binary_stl(tmp_path / "trunc.stl", grid_tris(2, 2))
    p.write_bytes(p.read_bytes()[:-17])
    files["truncated"] = (p, "truncated")
    files["count"] = (write_binary_stl(tmp_path / "count.stl", grid_tris(2, 2), count=7), "announces 7")
    (tmp_path / "text.stl").write_text("this is a shopping list\n")
    files["text"] = (tmp_path / "text.stl", "not an STL")
    files["missing"] = (tmp_path / "missing.stl", "no such file")
    nan = grid_tris(2, 2)
    nan[1, 1, 2] = np.inf
    files["nan"] = (write_binary_stl(tmp_path / "nan.stl", nan), "NaN or infinite")
    soup = grid_tris(3, 3) + (np.arange(18)[:, None, None] * [0, 0, 5.0])  # no two triangles touch
    files["soup"] = (write_binary_stl(tmp_path / "soup.stl", soup), "triangle soup")
    deg = np.array([[[0, 0, 0], [1, 0, 0], [2, 0, 0]]] * 3, float)
    files["degenerate"] = (write_binary_stl(tmp_path / "deg.stl", deg), "non-zero area")
    files["tiny"] = (write_binary_stl(tmp_path / "tiny.stl", grid_tris(1, 1, size=0.1)), "smaller than one cell")
    return files


def test_bad_input_corpus(tmp_path, capsys):
    for name, (path, message) in _bad_files(tmp_path).items():
        out = tmp_path / f"out_{name.replace(' ', '_')}"
        t0 = time.perf_counter()
        msg = _error(capsys, 2, ["run", path, "--cell-size", "0.5", "--offset", "0.2", "--out", out])
        assert time.perf_counter() - t0 < 10
        assert message in msg, (name, msg)
        assert not out.exists() or not any(out.iterdir()), name
        assert not list(tmp_path.glob(f".{out.name}.cqcell-*")), name


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--cell-size", "0"], "--cell-size must be positive"),
        (["--offset", "-1"], "--offset must be positive"),
        (["--sample-length", "-0.1"], "--sample-length must be positive"),
        (["--sample-length", "2"], "larger than --cell-size"),
        (["--strut-diameter", "0"], "--strut-diameter must be positive"),
        (["--strut-diameter", "0.4"], "fuses neighbouring struts"),
        (["--cell", "nope"], "unknown cell 'nope'"),
        (["--offset", "3", "--flip", "--strict-offset"], "use --offset"),
        (["--cell-size", "1e-4"], "cells would be built"),
        (["--bogus"], "unrecognized arguments"),
    ],
)
def test_bad_parameters(tmp_path, capsys, extra, message):
    stl = write_binary_stl(tmp_path / "s.stl", half_cylinder())
    base = {"--cell-size": "0.25", "--offset": "0.2"}
    argv = ["run", str(stl), "--out", str(tmp_path / "o"), "--stl-only"]
    flags = dict(base)
    rest = []
    i = 0
    while i < len(extra):
        if extra[i] in flags and i + 1 < len(extra):
            flags[extra[i]] = extra[i + 1]
            i += 2
        else:
            rest.append(extra[i])
            i += 1
    for k, v in flags.items():
        argv += [k, v]
    t0 = time.perf_counter()
    msg = _error(capsys, 2, argv + rest)
    assert message in msg
    assert time.perf_counter() - t0 < 15
    assert not (tmp_path / "o").exists()


def test_concave_offset_too_large(tmp_path, capsys):
    from cqcell.shapes import plane_concave

    stl = write_binary_stl(tmp_path / "c.stl", plane_concave())
    argv = ["mesh", stl, "--cell-size", "0.5", "--offset", "6", "--angle-criterion", "0.5", "--out", tmp_path / "o"]
    msg = _error(capsys, 2, [*argv, "--strict-offset"])
    assert "folds" in msg and "use --offset" in msg
    assert "--flip" not in msg and "--offset 0 " not in msg and "--offset -" not in msg  # never a flag given or a value <= 0
    # Without --strict-offset the layer thins where it would fold, and the run goes through.
    assert main([str(a) for a in argv] + ["-q"]) == 0
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    th = rep["offset"]["thinning"]
    assert th["thinned_elements"] > 0 and th["thickness_min"] < 6 and rep["cells"]["non_positive_jacobians"] == 0


def test_output_path_that_is_a_file(tmp_path, capsys, planes_stl):
    f = tmp_path / "file"
    f.write_text("x")
    msg = _error(capsys, 2, ["mesh", planes_stl, *SMALL, "--out", f])
    assert "existing file" in msg


def test_bad_template_file(tmp_path, capsys, planes_stl):
    d = tmp_path / "tpl"
    d.mkdir()
    (d / "broken.toml").write_text(
        'name = "broken"\n[hex]\nnodes = [[0,0,0],[2,0,0]]\nstruts = [[0,1]]\n[prism]\nnodes=[[0,0,0],[1,0,0]]\nstruts=[[0,1]]\n'
    )
    msg = _error(capsys, 2, ["run", planes_stl, *SMALL, "--templates", d, "--cell", "broken", "--out", tmp_path / "o"])
    assert "broken.toml" in msg and "outside the unit cube" in msg


def test_run_is_deterministic(tmp_path):
    stl = write_ascii_stl(tmp_path / "p.stl", two_planes())
    digests = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        assert main(["run", str(stl), *SMALL, "--cell", "bcc", "--strut-diameter", "0.05", "--out", str(out), "-q"]) == 0
        digests.append({n: hashlib.sha256((out / n).read_bytes()).hexdigest() for n in ("surface_mesh.obj", "lattice.json", "lattice.stl")})
        rep = json.loads((out / "report.json").read_text())
        assert rep["brep"]["step_reimport"]["ok"] and rep["stl"]["ok"]
        digests[-1]["step_volume"] = round(rep["brep"]["step_reimport"]["volume"], 9)
    assert digests[0] == digests[1]


def test_cells_and_examples_commands(tmp_path, capsys):
    assert main(["cells"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("thesis") and len(out) >= 12
    assert main(["examples", "--out", str(tmp_path / "ex")]) == 0
    stls = sorted((tmp_path / "ex").glob("*.stl"))
    assert len(stls) == 8
    from cqcell.surface.load import load_surface

    for p in stls:
        s, rep = load_surface(p)
        assert rep.total == 0 and s.area > 0


def test_help_explains_units_and_defaults(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for flag in ("--cell-size", "--offset", "--strut-diameter", "--layers", "--flip", "--config", "--angle-criterion"):
        assert flag in text
    assert "model units" in text and "default" in text


def test_sweep_writes_one_stl_per_diameter(tmp_path):
    stl = write_binary_stl(tmp_path / "p.stl", two_planes())
    out = tmp_path / "sw"
    assert main(["sweep", str(stl), *SMALL, "--cell", "bcc", "--strut-diameter", "0.03:0.06:3", "--stl-only", "--out", str(out), "-q"]) == 0
    rows = (out / "sweep.csv").read_text().splitlines()
    assert rows[0].split(",")[:5] == ["cell_size", "cell", "strut_diameter", "volume", "relative_density"]
    assert len(rows) == 4
    dens = [float(r.split(",")[4]) for r in rows[1:]]
    assert dens == sorted(dens) and dens[0] > 0
    assert (out / "sweep_strut_diameter.png").stat().st_size > 1000
    assert len(list(out.glob("lattice_d*.stl"))) == 3


def test_figures_none_writes_no_png_but_the_report(tmp_path):
    stl = write_binary_stl(tmp_path / "p.stl", two_planes())
    out = tmp_path / "o"
    assert main(["run", str(stl), *SMALL, "--cell", "bcc", "--stl-only", "--figures", "none", "--out", str(out), "-q"]) == 0
    assert not list(out.glob("*.png"))
    assert (out / "report.html").exists() and (out / "lattice.stl").exists()
    assert "figures" not in json.loads((out / "report.json").read_text())["timings_s"]


def test_report_html_and_regeneration(tmp_path):
    stl = write_binary_stl(tmp_path / "p.stl", two_planes())
    out = tmp_path / "o"
    assert main(["run", str(stl), *SMALL, "--cell", "bcc", "--strut-diameter", "0.05", "--stl-only", "--out", str(out), "-q"]) == 0
    page = (out / "report.html").read_text()
    assert "Table 4-4" in page and "Table 4-5" in page and "partitions.png" in page and "Stage timings" in page
    for png in ("partitions.png", "flattened.png", "mesh.png", "offset.png", "lattice.png", "histograms.png"):
        assert (out / png).stat().st_size > 5000
    (out / "report.html").unlink()
    (out / "mesh.png").unlink()
    assert main(["report", str(out)]) == 0
    assert (out / "report.html").exists() and (out / "mesh.png").exists()


def test_absurd_cell_size_refused_in_under_a_second(tmp_path, capsys):
    stl = write_binary_stl(tmp_path / "s.stl", half_cylinder())  # about 2 units across
    main(["cells"])  # warm the imports so the timing is the job's own
    capsys.readouterr()
    t0 = time.perf_counter()
    msg = _error(capsys, 2, ["run", stl, "--cell-size", "1e-4", "--offset", "0.1", "--out", tmp_path / "o"])
    assert time.perf_counter() - t0 < 1.0
    assert "cells would be built" in msg and "--cell-size of at least" in msg


def test_memory_guard_refuses_before_the_brep(tmp_path, capsys, monkeypatch, planes_stl):
    import cqcell.pipeline as pipeline

    monkeypatch.setattr(pipeline, "_available_mb", lambda: 200.0)
    msg = _error(capsys, 2, ["run", planes_stl, *SMALL, "--cell", "bcc", "--out", tmp_path / "o"])
    assert "GB is free" in msg and "--stl-only" in msg
    assert not (tmp_path / "o").exists()


def _children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (from /proc)."""
    out = []
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                with open(f"/proc/{name}/stat") as fh:
                    if int(fh.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(name))
            except (OSError, ValueError, IndexError):
                pass
    return out


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        kids = _children(todo.pop())
        out += kids
        todo += kids
    return out


@pytest.mark.parametrize("group", [False, True], ids=["process", "terminal"])
def test_ctrl_c_during_the_brep_stops_cleanly(tmp_path, group):
    # Interrupt a run while its dask workers build hubs: exit 130, one line
    # on stderr and no traceback, no output file, no process left behind.
    # A terminal's Ctrl-C reaches the whole process group, workers included.
    # The diamond cell's large strut holes make about 300 boolean hubs here;
    # the demo's lattice now has too few to send to workers.
    stl = write_binary_stl(tmp_path / "s.stl", half_cylinder())
    out = tmp_path / "out"
    cell = ["--cell", "diamond", "--cell-size", "0.35", "--offset", "0.33", "--sample-length", "0.025", "--strut-diameter", "0.042"]
    proc = _run_in_session([str(stl), *cell, "--angle-criterion", "0.87", "--out", str(out)])
    workers = _spawned(proc, 2)
    assert workers, "the run never started its workers"
    time.sleep(3)  # the workers are building hubs
    _interrupt_cleanly(proc, out, workers, group)


def _run_in_session(args: list[str]) -> subprocess.Popen:
    """``cqcell run *args`` as a terminal's foreground job would run it: its own process group, stderr read back.

    A shell that starts the tests in the background sets SIGINT to ignored for
    them, and the run would inherit that across exec and finish regardless
    (exit 0): the run starts with SIGINT's default handling, as a foreground
    job has it.
    """
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # a handler, not SIG_IGN: exec resets it
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "cqcell", "run", *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
    finally:
        signal.signal(signal.SIGINT, before)


def _spawned(proc: subprocess.Popen, count: int) -> list[int]:
    """Up to two minutes' wait for ``count`` spawned processes under ``proc``: their pids (fewer if it ended first)."""
    found: list[int] = []
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        found = [c for c in _descendants(proc.pid) if "spawn_main" in open(f"/proc/{c}/cmdline").read()]
        if len(found) >= count:
            break
        time.sleep(0.1)
    return found


def _interrupt_cleanly(proc: subprocess.Popen, out: Path, spawned: list[int], group: bool) -> None:
    """Ctrl-C ``proc`` (its whole process group when ``group``): exit 130, one stderr line, no output, no process left."""
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-3000:]
    said = [line for line in err.strip().splitlines() if not line.startswith("warning:")]  # warnings of the run before it
    assert "Traceback" not in err and len(said) == 1, err
    assert not out.exists() or not any(out.iterdir())
    time.sleep(1)
    assert not [p for p in spawned if os.path.exists(f"/proc/{p}")]


def test_ctrl_c_while_the_side_process_builds_hub_unions_stops_cleanly(tmp_path):
    # A hub-heavy lattice, STL only: 1,716 of its 3,373 nodes are union hubs, about 20 s of unions, of
    # which the side process takes a share. A terminal's Ctrl-C reaches it too; it ignores it, and the run ends it.
    stl = write_binary_stl(tmp_path / "s.stl", half_cylinder())
    out = tmp_path / "out"
    cell = ["--cell-size", "0.1", "--offset", "0.08", "--strut-diameter", "0.012", "--stl-only", "--figures", "none"]
    proc = _run_in_session([str(stl), *cell, "--out", str(out)])
    side = _spawned(proc, 1)
    assert side, "the run never started its side process"
    time.sleep(1.5)  # importing, then uniting hubs
    _interrupt_cleanly(proc, out, side, group=True)


def test_a_ctrl_c_inside_an_extension_module_import_is_an_interrupt():
    """pybind11 turns a Ctrl-C during a module's initialisation into ImportError("initialization failed")."""
    from cqcell.cli import _interrupted

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ctrl_c:
            raise ImportError("initialization failed") from ctrl_c
    except ImportError as exc:
        assert _interrupted(exc)
    assert not _interrupted(ImportError("initialization failed"))
