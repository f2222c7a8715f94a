"""report.html: summary, verdicts, links, units, the 3-D view, opened in a real browser."""

from __future__ import annotations

import json
import re
import shutil
from html.parser import HTMLParser

import numpy as np
import pytest

from cqcell.cli import main
from cqcell.mesh_out.preview import lattice_preview, sphere_mesh, strut_mesh
from cqcell.report.labels import check_rows
from cqcell.shapes import two_planes

from .conftest import SMALL, write_binary_stl


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    stl = write_binary_stl(tmp / "two planes.stl", two_planes())
    out = tmp / "o"
    assert main(["run", str(stl), *SMALL, "--cell", "bcc", "--strut-diameter", "0.05", "--stl-only", "--out", str(out), "-q"]) == 0
    return out


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.hrefs, self.srcs, self.meta = [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "a":
            self.hrefs.append(a.get("href"))
        if tag == "img":
            self.srcs.append(a.get("src"))
        if tag == "meta":
            self.meta.append(a)


def test_page_has_summary_links_units_and_no_raw_keys(run_dir):
    page = (run_dir / "report.html").read_text(encoding="utf-8")
    p = _Links()
    p.feed(page)
    assert any(m.get("name") == "viewport" for m in p.meta)
    assert "Lattice on two planes.stl" in page and "cqcell 0.1.0" in page and "units: mm" in page
    assert "Checks: every check passed" in page
    # Every output file is linked, and every link and image resolves beside the page.
    written = {f.name for f in run_dir.iterdir() if f.suffix not in (".png", ".html")}
    assert written <= set(p.hrefs)
    for ref in p.hrefs + p.srcs:
        assert (run_dir / ref).is_file(), ref
    # Values carry units, and no key of report.json is shown raw.
    text = re.sub(r"<script>.*?</script>", "", page, flags=re.S)
    assert "mm³" in text and " mm<" in text and " s<" in text
    report = json.loads((run_dir / "report.json").read_text(encoding="utf-8"))
    raw = {k for sec in ("lattice", "stl", "mesh", "timings_s") for k in report[sec] if "_" in k}
    shown = {k for k in raw if re.search(rf">{k}<", text)}
    assert not shown, shown


def test_a_failed_check_is_shown_failed():
    report = {
        "stl": {
            "watertight": False,
            "winding_consistent": True,
            "degenerate": 0,
            "open_edges": 4,
            "overused_edges": 0,
            "bodies": 1,
            "expected_bodies": 1,
            "cavities": 0,
        },
        "brep": {"step_reimport": {"ok": True, "solids": 1, "valid": True, "volume": 1.0}},
    }
    rows = {name: ok for name, ok, _ in check_rows(report)}
    assert rows["STL is watertight, consistently wound, with no degenerate triangles"] is False
    assert rows["STEP re-imports as valid solid(s) of the same volume"] is True
    from cqcell.report.html import render

    assert "1 of 4 checks failed" in render(report, [], {})


def test_preview_primitives_are_closed_where_they_should_be():
    # A strut's prism has 2 s triangles; an icosahedron is closed and its faces lie at the node radius.
    v, f = strut_mesh(np.zeros((2, 3)), np.array([[0, 0, 1.0], [1, 0, 0]]), np.array([0.1, 0.2]), np.array([0.1, 0.1]), sides=5)
    assert f.shape == (20, 3) and v.shape == (20, 3)
    r = np.linalg.norm(v[:5, :2], axis=1)
    np.testing.assert_allclose(r, 0.1, rtol=1e-6)
    import trimesh

    sv, sf = sphere_mesh(np.array([[1.0, 2, 3]]), np.array([0.5]))
    ball = trimesh.Trimesh(sv, sf)
    assert ball.is_watertight and ball.volume > 0
    centres = ball.triangles_center - [1, 2, 3]
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", centres, ball.face_normals)), 0.5, rtol=1e-6)
    pre = lattice_preview(np.array([[0, 0, 0.0], [0, 0, 1]]), np.array([[0, 1]]), np.array([[0.1, 0.1]]), np.array([0.2, 0.2]), budget=100)
    assert pre.triangles == 2 * 8 + 40


def _browser():
    pw = pytest.importorskip("playwright.sync_api", reason="playwright is in the test extras")
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    return pw, exe


def test_page_in_chromium_draws_the_lattice(run_dir, tmp_path):
    pw, exe = _browser()
    problems = []
    with pw.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"])
        page = browser.new_page(viewport={"width": 1000, "height": 900})
        page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: problems.append(str(e)))
        page.goto((run_dir / "report.html").as_uri())
        page.wait_for_selector(".view[data-ready=true]", timeout=60_000)
        images = page.evaluate("Array.from(document.images).map(i => [i.getAttribute('src'), i.complete && i.naturalWidth > 0])")
        for img in page.query_selector_all("img"):
            img.scroll_into_view_if_needed()
        page.wait_for_function("Array.from(document.images).every(i => i.complete)", timeout=30_000)
        images = page.evaluate("Array.from(document.images).map(i => [i.getAttribute('src'), i.naturalWidth > 0])")
        shot = tmp_path / "canvas.png"
        page.locator(".view canvas").screenshot(path=str(shot))
        browser.close()
    assert not problems, problems
    assert len(images) >= 5 and all(ok for _, ok in images), images
    from PIL import Image

    px = np.asarray(Image.open(shot).convert("RGB"), float)
    background = np.array([0xF4, 0xF5, 0xF7], float)
    drawn = np.any(np.abs(px - background) > 30, axis=2).mean()
    assert 0.005 < drawn < 0.9, drawn  # the lattice covers part of the canvas, not none of it and not all


def test_an_stl_only_run_draws_its_figures_in_a_second_process(tmp_path):
    from cqcell.config import Config
    from cqcell.pipeline import run
    from cqcell.shapes import half_cylinder

    res = run(half_cylinder(), Config(cell_size=0.5, offset=0.4, stl_only=True), tmp_path / "o")
    assert res.pending_figures is None and "figures_wait" in res.report["timings_s"]
    for name in ("partitions", "flattened", "mesh", "offset", "histograms", "lattice"):
        assert (tmp_path / "o" / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "lattice.png" in (tmp_path / "o" / "report.html").read_text()


def test_a_figure_job_reports_a_failed_drawing_and_stops_when_cancelled(tmp_path):
    from types import SimpleNamespace

    from cqcell.report.background import FigureJob

    with pytest.raises(RuntimeError, match="not drawn .*AttributeError"):
        FigureJob(SimpleNamespace(), tmp_path).result()  # inputs without arrays
    job = FigureJob(SimpleNamespace(), tmp_path)
    job.cancel()
    assert not job._side._proc.is_alive()


def test_figures_whose_second_process_fails_are_drawn_in_the_run_itself(tmp_path, monkeypatch):
    from cqcell.config import Config
    from cqcell.pipeline import run
    from cqcell.report import background
    from cqcell.shapes import half_cylinder

    def died(self):
        self.cancel()
        raise RuntimeError("the figures were not drawn (its process ended with status -9)")

    monkeypatch.setattr(background.FigureJob, "result", died)
    run(half_cylinder(), Config(cell_size=0.5, offset=0.4, stl_only=True), tmp_path / "o")
    for name in ("partitions", "mesh", "lattice"):
        assert (tmp_path / "o" / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
