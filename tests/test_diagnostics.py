"""What scripts see: CqcellWarning, progress=, errors in keyword words, early checks, help()."""

from __future__ import annotations

import pydoc
import warnings

import numpy as np
import pytest

import cqcell
from cqcell.diagnostics import keyword_words
from cqcell.shapes import half_cylinder


def test_flags_become_keywords():
    assert keyword_words("use --offset 0.5 or less, or --flip") == "use offset=0.5 or less, or flip=True"
    assert keyword_words("use --strut-diameter below 0.00946") == "use strut_diameter below 0.00946"
    assert keyword_words("a smaller --cell-size keeps them") == "a smaller cell_size keeps them"
    assert keyword_words("(--side in) or (--side out)") == '(side="in") or (side="out")'
    assert keyword_words("nothing to change") == "nothing to change"


def test_an_unknown_cell_stops_before_any_meshing(monkeypatch):
    from cqcell import pipeline

    def no_work(*args, **kwargs):
        raise AssertionError("the input was read before the cell was checked")

    monkeypatch.setattr(pipeline, "prepare", no_work)
    with pytest.raises(cqcell.TemplateError, match="nosuchcell"):
        cqcell.lattice(half_cylinder(radius=1, height=0.8), cell_size=0.4, offset=0.3, cell="nosuchcell")


def test_api_errors_name_keywords_not_flags():
    with pytest.raises(cqcell.InputError) as exc:
        cqcell.lattice(half_cylinder(radius=1, height=0.8), cell_size=-1.0, offset=0.3)
    assert "cell_size" in str(exc.value) and "--" not in str(exc.value)


def test_warnings_reach_scripts_as_cqcell_warnings_at_the_callers_line():
    tris = half_cylinder(radius=1, height=0.8)
    tris = np.concatenate([tris, tris[:3]])  # three duplicate triangles: repaired, with a warning
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lat = cqcell.lattice(tris, cell_size=0.4, offset=0.3, cell="bcc", strut_diameter=0.05, stl_only=True)
    ours = [w for w in caught if issubclass(w.category, cqcell.CqcellWarning)]
    assert ours, [str(w.message) for w in caught]
    assert any("3 duplicate" in str(w.message) for w in ours)
    assert all(w.filename == __file__ for w in ours)  # the script's own line, not cqcell's
    assert all("--" not in str(w.message) for w in ours)
    assert lat.stl_mesh is not None


def test_progress_true_shows_a_bar_and_a_callable_gets_counts(capsys):
    calls = []
    cqcell.lattice(
        half_cylinder(radius=1, height=0.8),
        cell_size=0.4,
        offset=0.3,
        cell="bcc",
        strut_diameter=0.05,
        progress=lambda d, t: calls.append((d, t)),
    )
    assert calls and calls[-1][0] == calls[-1][1] > 0
    cqcell.lattice(half_cylinder(radius=1, height=0.8), cell_size=0.4, offset=0.3, cell="bcc", strut_diameter=0.05, progress=True)
    err = capsys.readouterr().err
    assert "B-rep nodes" in err and "100%" in err


def test_help_documents_every_parameter():
    from dataclasses import fields

    text = pydoc.render_doc(cqcell.lattice, renderer=pydoc.plaintext)
    for f in fields(cqcell.Config):
        assert f.name in text, f.name
    assert "progress" in text and "CqcellWarning" in text


def test_one_body_gives_a_solid_and_the_plugin_the_same_workplane():
    import cadquery as cq

    from cqcell.cad.editor import LatticeWorkplane

    lat = cqcell.lattice(half_cylinder(radius=1, height=0.8), cell_size=0.4, offset=0.3, cell="bcc", strut_diameter=0.05)
    assert isinstance(lat, LatticeWorkplane) and isinstance(lat.val(), cq.Solid) and lat.val().isValid()
    plate = cq.Workplane().box(4, 3, 0.6)
    on_top = plate.faces(">Z").cqcellLattice(cell_size=0.8, offset=0.3, cell="bcc", strut_diameter=0.08)
    assert isinstance(on_top, LatticeWorkplane) and isinstance(on_top.val(), cq.Solid)
    assert on_top.report["lattice"]["struts"] > 0 and on_top.graph is not None
