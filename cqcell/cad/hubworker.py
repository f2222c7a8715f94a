"""Worker entry point: ``python -m cqcell.cad.hubworker JOB.pkl OUT.bin TICKS`` builds a chunk of node hubs.

One byte is appended to TICKS per finished hub, for the caller's progress bar.
"""

from __future__ import annotations

import pickle
import signal
import sys

from ..errors import CqcellError
from .fuse import build_hubs_to_file


def main(argv: list[str]) -> int:
    job, out, ticks = argv
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # the parent held it back while starting us
    with open(job, "rb") as fh:
        jobs, fuzzy = pickle.load(fh)
    with open(ticks, "ab", buffering=0) as tick_file:
        try:
            build_hubs_to_file(jobs, fuzzy, out, lambda: tick_file.write(b"."))
        except CqcellError as exc:
            print(str(exc), file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
