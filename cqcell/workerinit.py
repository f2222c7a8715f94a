"""Set-up of the embedded cluster's workers (a dask preload module).

A terminal's Ctrl-C reaches every process of the group: the workers ignore
it, and the main process stops them when it stops. Their connection chatter
at shutdown is silenced; a task's error reaches the caller as an exception.
"""

from __future__ import annotations

import logging
import signal


def dask_setup(worker) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.getLogger("distributed").setLevel(logging.CRITICAL)


def dask_teardown(worker) -> None:
    pass
