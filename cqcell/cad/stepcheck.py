"""Re-import check of a written STEP file in its own process, so that it overlaps the mesh stage.

``python -m cqcell.cad.stepcheck OUT.json`` imports OCCT, then reads one
line ``FILE.step VOLUME`` from stdin and writes the result of
:func:`cqcell.cad.export.check_step` as JSON. The checker is started before
the B-rep is built, so its interpreter start is off the critical path.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..errors import ExportError


@dataclass
class PendingCheck:
    """A checker process: :meth:`submit` a file, then :meth:`result` waits for it."""

    proc: subprocess.Popen
    out: Path

    def submit(self, path: str | os.PathLike, expected_volume: float, expected_solids: int = 1) -> None:
        self.proc.stdin.write(f"{os.fspath(path)}\t{float(expected_volume)!r}\t{int(expected_solids)}\n".encode())
        self.proc.stdin.close()

    def result(self) -> dict:
        try:
            err = self.proc.stderr.read()
            self.proc.wait()
        except BaseException:
            self.cancel()
            raise
        if self.proc.returncode != 0 or not self.out.exists():
            last = (err or b"").decode(errors="replace").strip().splitlines()
            raise ExportError(f"the STEP re-import check failed to run ({last[-1] if last else self.proc.returncode})")
        data = json.loads(self.out.read_text())
        self.out.unlink(missing_ok=True)
        return data

    def cancel(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.out.unlink(missing_ok=True)


def start_checker() -> PendingCheck:
    """Start a checker in a fresh interpreter (no fork: the caller may run thread pools)."""
    fd, out = tempfile.mkstemp(prefix="cqcell-stepcheck-", suffix=".json")
    os.close(fd)
    os.unlink(out)
    proc = subprocess.Popen(
        [sys.executable, "-m", "cqcell.cad.stepcheck", out],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    return PendingCheck(proc, Path(out))


def main(argv: list[str]) -> int:
    from .export import check_step

    (out,) = argv
    line = sys.stdin.readline()
    if not line.strip():
        return 0  # the caller stopped before a file was ready
    path, volume, solids = line.rstrip("\n").split("\t")
    result = check_step(path, float(volume), expected_solids=int(solids))
    tmp = out + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(result, fh)
    os.replace(tmp, out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
