"""What scripts see: warnings as ``CqcellWarning``, a progress bar, and errors worded as keyword arguments.

The pipeline reports through the ``cqcell`` logger, which the command line
prints. A script that calls :func:`cqcell.lattice` has no handler on it,
so :func:`api_diagnostics` turns each warning into ``warnings.warn`` at the
script's own line, and rewords error messages that name a flag
(``--strut-diameter``) as the keyword the script passes (``strut_diameter``).
"""

from __future__ import annotations

import contextlib
import logging
import re
import sys
import warnings
from collections.abc import Callable, Iterator

from .errors import CqcellError

log = logging.getLogger("cqcell")


class CqcellWarning(UserWarning):
    """A repair, a fallback or a left-out region: the run went on, but the result differs from what was asked."""


# Flags that stand alone on the command line and are True keywords in the API.
_SWITCHES = {"flip", "stl-only", "strict-offset", "snap-to-samples", "fem", "solve", "full"}
_FLAG = re.compile(r"--([a-z][a-z0-9-]*)(?: (?=[-+]?[0-9.]))?")


def keyword_words(message: str) -> str:
    """``message`` with command-line flags written as the API's keyword arguments.

    ``--offset 0.5`` becomes ``offset=0.5``, ``--flip`` becomes ``flip=True``
    and ``--side in`` becomes ``side="in"``; other flags become their keyword.
    """
    message = re.sub(r"--side (in|out)\b", r'side="\1"', message)

    def word(m: re.Match) -> str:
        name = m.group(1)
        if name in _SWITCHES:
            return f"{name.replace('-', '_')}=True"
        if name == "out":
            return "out_dir"
        return name.replace("-", "_") + ("=" if m.group(0).endswith(" ") else "")

    return _FLAG.sub(word, message)


def _outside_cqcell() -> int:
    """The stacklevel, counted from a logging handler's ``emit``, of the first frame outside cqcell and logging."""
    frame = sys._getframe(2)
    level = 2
    while frame is not None:
        name = frame.f_globals.get("__name__", "")
        if not (name == "cqcell" or name.startswith(("cqcell.", "logging", "contextlib"))):
            break
        frame = frame.f_back
        level += 1
    return level


class _ToWarnings(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)

    def emit(self, record: logging.LogRecord) -> None:
        warnings.warn(keyword_words(record.getMessage()), CqcellWarning, stacklevel=_outside_cqcell())


def progress_bar(enabled: bool | Callable | None, desc: str = "B-rep nodes", file=None) -> Callable | None:
    """A ``progress(done, total)`` callback: a tqdm bar for ``True``, the callable itself, or None."""
    if enabled is None or enabled is False:
        return None
    if callable(enabled):
        return enabled
    from tqdm.auto import tqdm

    bar: dict = {"b": None}

    def update(done: int, total: int) -> None:
        b = bar["b"]
        if b is None or total != b.total or done < b.n:  # the next lattice of a sweep starts a new bar
            if b is not None:
                b.close()
            bar["b"] = tqdm(total=total, unit="node", desc=desc, file=file)
        bar["b"].n = done
        bar["b"].refresh()
        if done >= total:
            bar["b"].close()

    return update


@contextlib.contextmanager
def api_diagnostics() -> Iterator[None]:
    """Within the block, cqcell's warnings are ``CqcellWarning`` and its errors speak of keyword arguments."""
    handler = _ToWarnings()
    log.addHandler(handler)
    level = log.level
    if log.getEffectiveLevel() > logging.WARNING:
        log.setLevel(logging.WARNING)
    try:
        yield
    except CqcellError as exc:
        if exc.args and isinstance(exc.args[0], str):
            exc.args = (keyword_words(exc.args[0]),) + exc.args[1:]
        raise
    finally:
        log.removeHandler(handler)
        log.setLevel(level)
