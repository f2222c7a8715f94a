"""A dask worker that dies under a task stops the run with a CadError, not an internal failure."""

from __future__ import annotations

import os

import pytest

from cqcell.engine import Engine
from cqcell.errors import CadError


def test_a_worker_that_dies_holding_scattered_data_is_a_cad_error():
    """The skins' boolean takes scattered data; its worker's death cancels the task instead of killing it."""
    with Engine(None, 2) as engine:
        pending = engine.submit(os._exit, engine.share(3))
        with pytest.raises(CadError, match="a dask worker died"):
            pending.result()
