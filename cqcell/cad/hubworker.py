"""Worker entry point: ``python -m cqcell.cad.hubworker JOB.pkl OUT.bin`` builds a chunk of node hubs."""

from __future__ import annotations

import pickle
import sys

from ..errors import CqcellError
from .fuse import build_hubs_to_file


def main(argv: list[str]) -> int:
    job, out = argv
    with open(job, "rb") as fh:
        jobs, fuzzy = pickle.load(fh)
    try:
        build_hubs_to_file(jobs, fuzzy, out)
    except CqcellError as exc:
        print(str(exc), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
