"""The dask engine: sweeps and hubs as tasks, on an embedded cluster, a separate cluster, or here, with the same results."""

from __future__ import annotations

import csv
import json
import logging
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import cqcell
from cqcell.cli import main
from cqcell.engine import Engine
from cqcell.shapes import half_cylinder

from .conftest import write_binary_stl

SWEEP = ["--cell-size", "0.35,0.5", "--offset", "0.3", "--cell", "bcc,thesis", "--angle-criterion", "1.0", "--sample-length", "0.1"]


@pytest.fixture(scope="module")
def cylinder(tmp_path_factory) -> Path:
    return write_binary_stl(tmp_path_factory.mktemp("engine") / "half_cylinder.stl", half_cylinder())


def _rows(out: Path) -> list[dict]:
    with open(out / "sweep.csv") as fh:
        return list(csv.DictReader(fh))


def _dask(*args: str) -> list[str]:
    exe = shutil.which("dask")
    return [exe, *args] if exe else [sys.executable, "-m", "dask", *args]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and a worker with two processes, started the way the README says, as separate processes."""
    folder = tmp_path_factory.mktemp("cluster")
    sched_file = folder / "scheduler.json"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    procs = [
        subprocess.Popen(
            _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--dashboard-address", ":0", "--scheduler-file", str(sched_file)),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
    ]
    deadline = time.monotonic() + 60
    while not sched_file.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    address = json.loads(sched_file.read_text())["address"]
    procs.append(
        subprocess.Popen(
            _dask("worker", address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard"),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
    )
    from distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
        workers = set(client.scheduler_info(n_workers=-1)["workers"])
    yield address, workers
    for p in reversed(procs):
        p.terminate()
    for p in procs:
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()


def test_a_sweep_grid_on_a_separate_cluster_matches_the_embedded_and_the_serial_run(cylinder, cluster, tmp_path):
    address, cluster_workers = cluster
    runs = {}
    for name, extra in (("cluster", ["--scheduler", address]), ("embedded", []), ("serial", ["--workers", "1"])):
        out = tmp_path / name
        argv = ["sweep", str(cylinder), *SWEEP, "--strut-diameter", "0.03,0.05", "--stl-only", "--out", str(out), "-q", *extra]
        assert main(argv) == 0, name
        runs[name] = out
    rows = {name: _rows(out) for name, out in runs.items()}
    # 2 cell sizes x 2 cells x 2 diameters, in grid order, with one plot per swept parameter.
    assert len(rows["cluster"]) == 8
    assert [(r["cell_size"], r["cell"], r["strut_diameter"]) for r in rows["cluster"]][:3] == [
        ("0.35", "bcc", "0.03"),
        ("0.35", "bcc", "0.05"),
        ("0.35", "thesis", "0.03"),
    ]
    for p in ("cell_size", "cell", "strut_diameter"):
        assert (runs["cluster"] / f"sweep_{p}.png").stat().st_size > 1000
    # The tasks ran on the separate cluster's workers, on more than one of them.
    ran_on = {r["worker"] for r in rows["cluster"]}
    assert ran_on <= cluster_workers and len(ran_on) == 2
    assert {r["worker"] for r in rows["serial"]} == {"main"}
    # Same files, byte for byte, and the same measured volumes, wherever they were built.
    for r in rows["cluster"]:
        stl = r["stl"]
        assert (runs["cluster"] / stl).read_bytes() == (runs["embedded"] / stl).read_bytes() == (runs["serial"] / stl).read_bytes()
    assert [r["volume"] for r in rows["cluster"]] == [r["volume"] for r in rows["embedded"]] == [r["volume"] for r in rows["serial"]]
    # Denser with thicker struts, less dense with larger cells.
    vol = {(r["cell_size"], r["cell"], r["strut_diameter"]): float(r["relative_density"]) for r in rows["cluster"]}
    for L in ("0.35", "0.5"):
        for c in ("bcc", "thesis"):
            assert vol[(L, c, "0.05")] > vol[(L, c, "0.03")] > 0
    assert vol[("0.5", "thesis", "0.03")] < vol[("0.35", "thesis", "0.03")]


def test_a_brep_sweep_point_on_the_cluster_has_the_step_volume_of_a_serial_run(cylinder, cluster, tmp_path):
    address, _ = cluster
    vols = {}
    for name, extra in (("cluster", ["--scheduler", address]), ("serial", ["--workers", "1"])):
        out = tmp_path / name
        argv = ["sweep", str(cylinder), "--cell-size", "0.5", "--offset", "0.3", "--cell", "bcc", "--angle-criterion", "1.0"]
        argv += ["--sample-length", "0.1", "--strut-diameter", "0.04", "--out", str(out), "-q", *extra]
        assert main(argv) == 0
        (row,) = _rows(out)
        from cqcell.cad.step_check import check_step

        chk = check_step(out / row["step"], float(row["volume"]))
        assert chk["ok"] and chk["solids"] == 1, chk
        vols[name] = chk["volume"]
    assert vols["cluster"] == pytest.approx(vols["serial"], rel=1e-9)


def test_hubs_built_as_tasks_glue_to_the_solid_built_here(monkeypatch):
    # Every hub goes to the workers in chunks; the glued solid must not depend on it.
    from cqcell.cad import fuse
    from cqcell.config import Config
    from cqcell.pipeline import graph_stage, mesh_stage, prepare

    cfg = Config(cell_size=0.5, offset=0.4, cell="octet", angle_criterion=1.0, sample_length=0.1, strut_diameter=0.05)
    res = mesh_stage(prepare(half_cylinder(), cfg), cfg, {})
    graph_stage(res)
    g = res.graph
    told = []  # the B-rep says when it leaves the workers idle: only where it builds its hubs here
    here = fuse.fuse_lattice(g.nodes, g.struts, g.radii_ends, idle=lambda: told.append("here"))
    assert here.hubs > 8
    monkeypatch.setattr(fuse, "_MIN_TASK_HUBS", 1)
    with Engine(workers=2) as engine:
        tasks = fuse.fuse_lattice(g.nodes, g.struts, g.radii_ends, engine=engine, idle=lambda: told.append("tasks"))
        assert engine.started
    assert told == ["here"]
    assert tasks.hubs == here.hubs and tasks.direct_nodes == here.direct_nodes
    assert tasks.volume == pytest.approx(here.volume, rel=1e-12)


def test_the_api_sweep_yields_points_in_grid_order_with_their_solids():
    points = []
    for point, res in cqcell.sweep(
        half_cylinder(), cell_size=[0.5], offset=0.3, diameters=[0.03, 0.05], cell=["bcc"], angle_criterion=1.0, sample_length=0.1
    ):
        points.append(point)
        assert res.solid is not None and res.solid.volume > 0
        assert np.allclose(2 * res.graph.radii, point.strut_diameter)
        assert res.stl_check.ok
    assert [p.strut_diameter for p in points] == [0.03, 0.05]


def test_an_unreachable_scheduler_is_a_clear_error(cylinder, tmp_path, capsys):
    argv = ["run", str(cylinder), "--cell-size", "0.5", "--offset", "0.3", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")]
    argv += ["--angle-criterion", "1.0", "--sample-length", "0.1"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: no dask scheduler answers at tcp://127.0.0.1:9"), err
    assert "--scheduler" not in err[0].split(";", 1)[1] or "leave out --scheduler" in err[0]
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def hub_lattice():
    """A lattice with union hubs, and its mesh built in this process alone: (graph, hub layout, mesh, stats)."""
    from cqcell.config import Config
    from cqcell.mesh_out.stl import lattice_mesh
    from cqcell.pipeline import graph_stage, hub_layout_of, mesh_stage, prepare

    # Spheres of 3 r that touch make hubs of several nodes; the other nodes are hulls, clean or with crossing pairs.
    cfg = Config(cell_size=0.5, offset=0.4, cell="thesis", angle_criterion=1.0, sample_length=0.1, strut_diameter=0.1, node_scale=3.0)
    res = mesh_stage(prepare(half_cylinder(), cfg), cfg, {})
    graph_stage(res)
    g = res.graph
    layout = hub_layout_of(res)
    here, how = lattice_mesh(g.nodes, g.struts, g.radii_ends, layout, True)
    assert how["method"] == "stitched" and how["union_hubs"] > 8 and how["paired_nodes"] > 8 and how["side_share"] == 0
    return g, layout, here, how


def test_hulls_and_hub_unions_as_tasks_give_the_same_mesh_byte_for_byte(monkeypatch, hub_lattice):
    from cqcell.mesh_out import stitch
    from cqcell.mesh_out.stl import lattice_mesh

    g, layout, here, how = hub_lattice
    monkeypatch.setattr(stitch, "_MIN_TASK_HUBS", 1)
    monkeypatch.setattr(stitch, "_MIN_TASK_WORKERS", 2)
    monkeypatch.setattr(stitch, "_HULL_BLOCK", 16)  # the node hulls go to the workers too, in blocks of 16
    with Engine(workers=2) as engine:
        tasks, how2 = lattice_mesh(g.nodes, g.struts, g.radii_ends, layout, True, engine=engine)
        assert engine.started
    assert how2["union_hubs"] == how["union_hubs"]
    assert np.array_equal(here.vertices, tasks.vertices) and np.array_equal(here.faces, tasks.faces)


def test_the_mesh_built_on_a_worker_beside_the_brep_is_the_mesh_built_here(hub_lattice):
    from cqcell.mesh_out.job import MeshJob

    g, layout, here, how = hub_lattice
    with Engine(workers=2) as engine:
        mesh, how2, seconds = MeshJob(engine, g.nodes, g.struts, g.radii_ends, layout, True, 24, 1).result()
    assert how2["check"].ok and how2["union_hubs"] == how["union_hubs"] and seconds > 0
    assert np.array_equal(here.vertices, mesh.vertices) and np.array_equal(here.faces, mesh.faces)


def test_what_the_mesh_task_logs_on_its_worker_is_logged_here(hub_lattice, caplog):
    """A worker's log does not reach the terminal: its warnings come back with the mesh."""
    from cqcell.mesh_out.job import MeshJob

    g, layout, _, _ = hub_lattice
    # Two pieces expected of a lattice of one: the stitched mesh fails its check, and the batch union is warned of.
    with Engine(workers=2) as engine, caplog.at_level(logging.WARNING, logger="cqcell"):
        _, how, _ = MeshJob(engine, g.nodes, g.struts, g.radii_ends, layout, True, 24, 2).result()
    assert how["method"] == "batch union"
    warned = [r for r in caplog.records if r.levelno == logging.WARNING and "stitched lattice mesh was not used" in r.getMessage()]
    assert len(warned) == 1 and warned[0].name == "cqcell.mesh_out.stl"


@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx, Debian calculix-ccx) is not installed")
def test_a_sweep_with_fem_solve_gives_each_point_its_stiffness(cylinder, tmp_path):
    out = tmp_path / "fem"
    argv = ["sweep", str(cylinder), "--cell-size", "0.5", "--offset", "0.3", "--cell", "bcc,octet", "--angle-criterion", "1.0"]
    argv += ["--sample-length", "0.1", "--strut-diameter", "0.03,0.05", "--stl-only", "--fem", "--solve", "--out", str(out), "-q"]
    assert main(argv) == 0
    k = {(r["cell"], r["strut_diameter"]): float(r["stiffness"]) for r in _rows(out)}
    # Stretch-dominated struts: stiffness grows about as d^2; the octet has more struts per cell than bcc.
    for c in ("bcc", "octet"):
        assert 2.0 < k[(c, "0.05")] / k[(c, "0.03")] < 4.0
    assert k[("octet", "0.03")] > k[("bcc", "0.03")] > 0
    assert (out / "sweep_cell.png").stat().st_size > 1000


def test_a_sweep_point_that_cannot_be_built_is_reported_and_the_others_are_kept(cylinder, tmp_path, capsys):
    base = ["sweep", str(cylinder), "--cell-size", "0.5", "--offset", "0.3", "--cell", "bcc", "--angle-criterion", "1.0"]
    base += ["--sample-length", "0.1", "--stl-only", "-q"]
    out = tmp_path / "some"
    assert main([*base, "--strut-diameter", "0.03,0.4", "--out", str(out)]) == 0
    rows = _rows(out)
    assert not rows[0]["error"] and float(rows[0]["volume"]) > 0
    assert rows[1]["volume"] == "" and "sweep diameters below" in rows[1]["error"] and "leave it out" not in rows[1]["error"]
    assert len(list(out.glob("*.stl"))) == 1
    err = capsys.readouterr().err
    assert "warning: sweep point cell size 0.5, bcc, strut diameter 0.4 was not built" in err
    # Nothing to keep: exit 2, one error line, no folder.
    none = tmp_path / "none"
    assert main([*base, "--strut-diameter", "0.4,0.5", "--out", str(none)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: no point of the sweep could be built"), err
    assert not none.exists()


def test_a_step_that_needs_its_parameter_curves_is_written_with_them(cylinder, tmp_path):
    # This bcc lattice re-imports invalid when its STEP leaves the curves out; the run keeps a file that checks.
    out = tmp_path / "r"
    argv = ["run", str(cylinder), "--cell-size", "0.5", "--offset", "0.3", "--cell", "bcc", "--angle-criterion", "1.0"]
    argv += ["--sample-length", "0.1", "--strut-diameter", "0.04", "--figures", "none", "--out", str(out), "-q"]
    assert main(argv) == 0
    chk = json.loads((out / "report.json").read_text())["brep"]["step_reimport"]
    assert chk["ok"] and chk["valid"] and chk["solids"] == 1
    assert chk["parameter_curves"] == (not chk.get("without_them", {"ok": True})["ok"])
    from cqcell.cad.step_check import check_step

    assert check_step(out / "lattice.step", chk["volume"])["ok"]


def test_a_task_past_its_time_limit_is_stopped_with_its_worker_and_the_engine_goes_on():
    # time.sleep in a worker thread cannot be cancelled, like an OCCT boolean: only restarting the worker ends it.
    with Engine(workers=2) as engine:
        pid = engine.submit(os.getpid).result()
        started = time.monotonic()
        pending = engine.submit(time.sleep, 600)
        with pytest.raises(TimeoutError):
            pending.result(timeout=2)
        assert time.monotonic() - started < 90
        assert engine.submit(sum, [1, 2, 3]).result(timeout=60) == 6
        pids = set(engine.client().run(os.getpid).values())
    assert len(pids) == 2 and os.getpid() not in pids and pid != os.getpid()


def _sigint_blocked(pid: int) -> bool:
    """Whether SIGINT is in the blocked-signal mask of process ``pid`` (Linux)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigBlk:"):
            return bool(int(line.split()[1], 16) >> (signal.SIGINT - 1) & 1)
    raise AssertionError(f"no SigBlk line for {pid}")


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads the signal masks from /proc")
def test_workers_hold_ctrl_c_from_their_first_instruction_and_this_process_takes_it_again():
    # A Ctrl-C that reached a worker while it was still importing printed its traceback into the run's stderr.
    with Engine(workers=2) as engine:
        pids = set(engine.client().run(os.getpid).values())
        assert len(pids) == 2 and all(_sigint_blocked(pid) for pid in pids)
        assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])


def _echo_sum(a: np.ndarray) -> tuple[np.ndarray, float]:
    return a, float(a.sum())


def test_the_side_process_answers_each_task_raises_its_errors_and_passes_large_arrays_both_ways():
    from cqcell.engine import SideProcess

    side = SideProcess()
    try:
        big = np.arange(6_000_000, dtype=np.float64)  # 48 MB each way: more than a pipe holds
        t_big = side.submit(_echo_sum, big)
        t_err = side.submit(int, "not a number")
        t_small = side.submit(divmod, 17, 5)
        assert t_small.result() == (3, 2)  # asked for first, sent last
        assert t_small.result() == (3, 2)  # and again, without waiting for a second answer
        for _ in range(2):
            with pytest.raises(ValueError, match="not a number"):
                t_err.result()
        back, total = t_big.result()
        assert np.array_equal(back, big) and total == float(big.sum())
        with pytest.raises((pickle.PicklingError, AttributeError)):  # a function that cannot be sent fails where it is sent
            side.submit(lambda: 1)
        assert side.submit(max, 2, 9).result() == 9  # and the process goes on
    finally:
        side.close()


def test_a_side_process_that_dies_is_a_clear_error_and_close_ends_a_running_task():
    from cqcell.engine import SideProcess
    from cqcell.errors import CadError

    side = SideProcess()
    try:
        with pytest.raises(CadError, match="side process ended with status 3"):
            side.submit(os._exit, 3).result()
    finally:
        side.close()
    side = SideProcess()
    side.submit(time.sleep, 60)
    t0 = time.monotonic()
    side.close()
    assert time.monotonic() - t0 < 10 and not side._proc.is_alive()


def test_hulls_and_unions_shared_with_the_side_process_give_the_same_mesh_byte_for_byte(monkeypatch, hub_lattice):
    from cqcell.mesh_out import stitch
    from cqcell.mesh_out.stl import lattice_mesh

    g, layout, here, how = hub_lattice
    # However little there is to do, and however young the process, it takes half of it.
    monkeypatch.setattr(stitch, "_SIDE_MIN_SECONDS", 0.0)
    monkeypatch.setattr(stitch, "_SIDE_START", 0.0)
    monkeypatch.setattr(stitch, "_SIDE_LATENCY", 0.0)
    with Engine(workers=2) as engine:
        shared, how2 = lattice_mesh(g.nodes, g.struts, g.radii_ends, layout, True, engine=engine)
        assert not engine.started  # no dask cluster: only the side process
    assert how2["side_share"] == 0.5 and how2["union_hubs"] == how["union_hubs"]
    assert np.array_equal(here.vertices, shared.vertices) and np.array_equal(here.faces, shared.faces)


def test_a_lattice_without_union_hubs_shares_its_hulls_with_the_side_process(monkeypatch):
    # The diamond cell on the half cylinder: every node is clean, so the side process gets hulls and no union.
    from cqcell.config import Config
    from cqcell.mesh_out import stitch
    from cqcell.mesh_out.stl import lattice_mesh
    from cqcell.pipeline import graph_stage, hub_layout_of, mesh_stage, prepare

    cfg = Config(cell_size=0.35, offset=0.33, cell="diamond", angle_criterion=0.87, sample_length=0.025, strut_diameter=0.042)
    res = mesh_stage(prepare(half_cylinder(), cfg), cfg, {})
    graph_stage(res)
    g, layout = res.graph, hub_layout_of(res)
    here, how = lattice_mesh(g.nodes, g.struts, g.radii_ends, layout, True)
    assert how["method"] == "stitched" and how["union_hubs"] == 0
    monkeypatch.setattr(stitch, "_SIDE_MIN_SECONDS", 0.0)
    monkeypatch.setattr(stitch, "_SIDE_START", 0.0)
    monkeypatch.setattr(stitch, "_SIDE_LATENCY", 0.0)
    monkeypatch.setattr(stitch, "_HULL_BLOCK", 16)  # this process builds its hulls in many blocks
    sent_before = []
    own_hulls = stitch._start_hulls

    def counted(workers, pending, n):
        sent_before.append(engine.side()._sent)
        return own_hulls(workers, pending, n)

    monkeypatch.setattr(stitch, "_start_hulls", counted)
    with Engine(workers=2) as engine:
        shared, how2 = lattice_mesh(g.nodes, g.struts, g.radii_ends, layout, True, engine=engine)
    assert how2["side_share"] == 0.5 and how2["method"] == "stitched"
    # The side process had its hulls before this process built its first block, so the two built them together.
    assert len(sent_before) > 1 and sent_before[0] == 1
    assert np.array_equal(here.vertices, shared.vertices) and np.array_equal(here.faces, shared.faces)
