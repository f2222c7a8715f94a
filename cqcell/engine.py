"""The execution engine: dask.distributed, embedded or on the user's own cluster.

Independent work (hub booleans, the STEP re-import check, the points of a
sweep) runs as tasks. Without ``scheduler`` the engine is an embedded
``LocalCluster``: one spawned worker process per core, one thread each,
started on first use and stopped with the engine. With ``scheduler`` (or
``CQCELL_SCHEDULER``) it connects to a running scheduler and leaves the
cluster running. One local worker means no cluster: tasks run here, in
order, and give the same results.

Workers are spawned, never forked: a forked child inherits the thread pools
of OCCT and the mesh engine and can deadlock. Shapes travel as BRep bytes.

Work of the run's critical path that no dask worker is started for (the
STL stage's hulls and unions, the figures of an ``--stl-only`` run) can go
to a :class:`SideProcess` instead: one spawned process beside this one, with
no event loop. On 2 cores
a dask worker ran the same hub unions 1.5 times slower than this process,
while a plain second process ran them at full speed.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from .errors import CadError, InputError

log = logging.getLogger(__name__)

SCHEDULER_ENV = "CQCELL_SCHEDULER"
_PRELOAD = ("cqcell.workerinit",)


@contextlib.contextmanager
def main_hidden() -> Iterator[None]:
    """``__main__`` looks like an interactive session while workers spawn.

    A spawned process re-imports the caller's main script, and a script
    without an ``if __name__ == "__main__"`` guard would then start cqcell
    again in every worker. Tasks are functions of cqcell's own modules, so the
    workers never need the caller's script.
    """
    main = sys.modules.get("__main__")
    if main is None or not hasattr(main, "__file__"):
        yield
        return
    saved = {k: main.__dict__[k] for k in ("__file__", "__spec__") if k in main.__dict__}
    main.__dict__.pop("__file__", None)
    main.__spec__ = None
    try:
        yield
    finally:
        main.__dict__.update(saved)


class Engine:
    """Runs tasks on dask.distributed, or here when there is a single local worker.

    Parameters
    ----------
    scheduler : str or None
        Address of a running scheduler (``tcp://host:8786``); None reads
        ``CQCELL_SCHEDULER`` and otherwise embeds a local cluster.
    workers : int or None
        Size of the embedded cluster (default one worker per core); 1 runs
        every task in this process.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None, environ: bool = True) -> None:
        self.address = scheduler or (os.environ.get(SCHEDULER_ENV) if environ else None) or None
        self._from_env = not scheduler and self.address is not None
        self.size = int(workers or os.cpu_count() or 1)
        self._client = None
        self._cluster = None
        self._side: SideProcess | None = None

    @classmethod
    def here(cls) -> Engine:
        """An engine that runs every task in this process, whatever ``CQCELL_SCHEDULER`` says (inside a task)."""
        return cls(workers=1, environ=False)

    @property
    def serial(self) -> bool:
        """True when tasks run in this process, in order."""
        return self.address is None and self.size <= 1

    @property
    def remote(self) -> bool:
        """True on a user's cluster: workers may not see this machine's files."""
        return self.address is not None

    @property
    def started(self) -> bool:
        return self._client is not None

    def client(self):
        """The dask client, connecting or starting the local cluster on first use."""
        if self._client is None:
            self._client = self._connect()
        return self._client

    def _connect(self):
        import dask
        from distributed import Client, LocalCluster

        if self.address is not None:
            try:
                return Client(self.address, timeout="20s", set_as_default=False)
            except (OSError, TimeoutError) as exc:
                local = f"unset {SCHEDULER_ENV}" if self._from_env else "leave out --scheduler"
                raise InputError(
                    f"no dask scheduler answers at {self.address} ({type(exc).__name__}); start one with "
                    f"'dask scheduler', or {local} to run on this machine"
                ) from None
        # Dask's default worker environment (a low malloc trim threshold, one OpenMP thread) made manifold3d's
        # unions 30 % slower in a worker than here (measured on 1,716 hubs); our tasks are short and allocation-heavy.
        from distributed.deploy.spec import SpecCluster

        # The cluster's chatter stays out of the terminal while it shuts down too: LocalCluster's silence_logs lasts
        # until its close, which restores the level it found, and comms that close late then log tracebacks at INFO.
        logging.getLogger("distributed").setLevel(logging.ERROR)
        before = set(SpecCluster._instances)
        try:
            with main_hidden(), _sigint_held(), dask.config.set({"distributed.nanny.pre-spawn-environ": {}}):
                self._cluster = LocalCluster(
                    n_workers=self.size,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",  # any free port: two runs at once must not clash
                    silence_logs=logging.ERROR,
                    preload=list(_PRELOAD),
                )
        except BaseException:
            # Interrupted while the workers start (a Ctrl-C on a loaded machine): the half-made cluster is only in
            # dask's registry, whose exit hook would close it again and print its Status.init traceback.
            for cluster in set(SpecCluster._instances) - before:
                _abandon(cluster)
            raise
        # The scheduler runs in this process, and its garbage-collection timer is a gc callback: a Ctrl-C that lands
        # in it is printed as "Exception ignored" and lost, and the run went on to the end.
        from distributed.gc import disable_gc_diagnosis

        disable_gc_diagnosis(force=True)
        client = Client(self._cluster, set_as_default=False)
        log.info("started a local dask cluster of %d worker(s); dashboard %s", self.size, client.dashboard_link)
        return client

    def nworkers(self) -> int:
        """Workers available to tasks (1 when serial)."""
        if self.serial:
            return 1
        if self.address is None:
            return self.size  # known without starting the cluster
        return max(1, len(self.client().scheduler_info(n_workers=-1)["workers"]))

    def start_map(self, fn: Callable, items: Sequence, **kwargs) -> Batch:
        """Send ``fn(item, **kwargs)`` for every item and return at once; a serial engine runs them at :meth:`Batch.wait`."""
        if self.serial or not items:
            return Batch(None, [], (fn, list(items), kwargs))
        client = self.client()
        return Batch(client, client.map(fn, list(items), pure=False, **kwargs), None)

    def submit(self, fn: Callable, *args, **kwargs) -> Pending:
        """``fn(*args, **kwargs)`` as one task, collected by :meth:`Pending.result`; serial engines run it then."""
        if self.serial:
            return self.later(fn, *args, **kwargs)
        client = self.client()
        return Pending(client, client.submit(fn, *args, pure=False, **kwargs))

    def share(self, obj):
        """``obj`` sent to the workers once, for many tasks to take as an argument; itself when serial."""
        if self.serial:
            return obj
        return self.client().scatter(obj, hash=False)

    def later(self, fn: Callable, *args, **kwargs) -> Pending:
        """``fn(*args, **kwargs)`` run here when its result is asked for: work too small to send."""
        return Pending(None, lambda: fn(*args, **kwargs))

    def side(self, preload: tuple[str, ...] = ()) -> SideProcess | None:
        """The process beside this one, started on first use; None when tasks run here (one worker) or on one core.

        ``preload`` names modules a new process imports at once, while its first task is being prepared here
        (importing cqcell's mesh modules took 1 to 2.3 s, which its first task waited for).
        """
        if self.serial or (os.cpu_count() or 1) < 2:
            return None
        if self._side is None:
            try:
                self._side = SideProcess(preload)
            except OSError as exc:  # no second process here: the work stays in this one
                log.info("no side process: %s", exc)
                return None
        return self._side

    def peak_memory_mb(self) -> dict:
        """Peak resident memory of this process and of every worker the engine has started or reached, in MB."""
        out = {"main": _peak_rss_mb()}
        if self._client is not None:
            with contextlib.suppress(Exception):
                peaks = self._client.run(_peak_rss_mb)
                out["workers"] = {addr: round(mb, 1) for addr, mb in sorted(peaks.items())}
        out["main"] = round(out["main"], 1)
        return out

    def close(self) -> None:
        """Stop the embedded cluster; a user's cluster keeps running."""
        client, cluster, side = self._client, self._cluster, self._side
        self._client = self._cluster = self._side = None
        if side is not None:
            side.close()
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=10)
        if cluster is not None:
            try:
                cluster.close(timeout=10)
            except Exception:
                _abandon(cluster)

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _abandon(cluster) -> None:
    """End the worker processes of a cluster whose close failed, and mark it closed.

    A Ctrl-C while a worker is still starting leaves it in ``Status.init``,
    which dask's close asserts against; dask's exit hook would then close the
    cluster again and print that traceback.
    """
    from distributed.core import Status

    for nanny in list(getattr(cluster, "workers", {}).values()):
        pid = getattr(getattr(getattr(nanny, "process", None), "process", None), "pid", None)
        if pid:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGTERM)
    cluster.status = Status.closed


class Batch:
    """Tasks sent by :meth:`Engine.start_map`."""

    def __init__(self, client, futures: list, run_here: tuple | None) -> None:
        self._client, self.futures, self._run_here = client, futures, run_here

    def wait(self, progress: Callable[[int, Any], None] | None = None) -> list:
        """Every result, in the order sent; ``progress(i, result)`` as task i finishes (in finishing order)."""
        if self._client is None:
            fn, items, kwargs = self._run_here
            out = []
            for i, item in enumerate(items):
                out.append(fn(item, **kwargs))
                if progress:
                    progress(i, out[-1])
            return out
        from distributed import as_completed

        index = {f.key: i for i, f in enumerate(self.futures)}
        results: list = [None] * len(self.futures)
        try:
            for fut in as_completed(self.futures, loop=self._client.loop):
                i = index[fut.key]
                results[i] = _result(fut)
                if progress:
                    progress(i, results[i])
        except BaseException:
            self.cancel()
            raise
        return results

    def cancel(self) -> None:
        if self._client is not None and self.futures:
            with contextlib.suppress(Exception):
                self._client.cancel(self.futures)


class Pending:
    """One submitted task."""

    def __init__(self, client, future) -> None:
        self._client, self._future = client, future

    def result(self, timeout: float | None = None):
        """The task's result; after ``timeout`` seconds (a task on a worker only), :class:`TimeoutError`.

        A task that runs past its ``timeout`` is stopped with its worker:
        OCCT cannot be interrupted, so the worker process is restarted.
        """
        if self._client is None:
            return self._future()
        try:
            return _result(self._future, timeout)
        except TimeoutError:
            self.stop()
            raise
        except BaseException:
            self.cancel()
            raise

    def stop(self) -> None:
        """Cancel the task and restart the worker that runs it, which ends a call that cannot be interrupted."""
        if self._client is None:
            return
        key = self._future.key
        with contextlib.suppress(Exception):
            running = [w for w, keys in self._client.processing().items() if key in keys]
            self._client.cancel([self._future], force=True)
            if running:
                self._client.restart_workers(running, timeout=60, raise_for_error=False)

    def cancel(self) -> None:
        if self._client is not None:
            with contextlib.suppress(Exception):
                self._client.cancel([self._future])


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ctrl-C ignored here for a moment: a process spawned meanwhile inherits that, from its first instruction."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextlib.contextmanager
def _sigint_held() -> Iterator[None]:
    """Ctrl-C held back in this thread while the cluster starts, and taken when it has.

    A worker process that a terminal's Ctrl-C reached while it was still
    importing printed a KeyboardInterrupt traceback (a loaded machine, where
    that import takes seconds). The signal mask, unlike a handler, passes to
    the cluster's thread created meanwhile and to every process spawned from
    it, restarted workers included, from their first instruction; their own
    set-up then ignores Ctrl-C. Held, not ignored, the run's own Ctrl-C is
    delivered when the mask is restored.
    """
    import threading

    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _side_loop(conn, preload: tuple[str, ...] = ()) -> None:
    """The side process: run each pickled ``(fn, args)`` received and send back ``("ok", result)`` or ``("error", exc)``.

    The modules of ``preload`` are imported before the first task arrives, which would otherwise wait for them.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the run that started it stops it
    import importlib
    import pickle

    for name in preload:
        with contextlib.suppress(ImportError):  # the task that needs it then fails with the reason
            importlib.import_module(name)

    while True:
        try:
            task = conn.recv_bytes()
        except EOFError:
            return
        try:
            fn, args = pickle.loads(task)
            answer = ("ok", fn(*args))
        except BaseException as exc:  # sent back to the run, which raises it
            answer = ("error", exc)
        try:
            data = pickle.dumps(answer, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:
            data = pickle.dumps(("error", RuntimeError(f"the answer could not be sent: {type(exc).__name__}: {exc}")))
        conn.send_bytes(data)


class SideProcess:
    """One spawned process that runs functions of cqcell's modules, in the order sent.

    Tasks go out through a thread of this process, so that sending a large
    task never waits for the process to take it: it may be sending a large
    answer meanwhile, which is read when its result is asked for. It ignores
    Ctrl-C; :meth:`close` ends it, also in the middle of a task.
    """

    def __init__(self, preload: tuple[str, ...] = ()) -> None:
        import multiprocessing
        import queue
        import threading

        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe(duplex=True)
        self._proc = ctx.Process(target=_side_loop, args=(child, tuple(preload)), daemon=True)
        with main_hidden(), _sigint_ignored():  # a Ctrl-C while it starts up would print its traceback
            self._proc.start()
        child.close()  # the child holds its own end: reading ours fails once it dies
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._sender = threading.Thread(target=self._send_all, name="cqcell-side-sender", daemon=True)
        self._sender.start()
        self._sent = self._received = 0
        self._answers: dict[int, bytes] = {}
        self._started = time.perf_counter()

    def age(self) -> float:
        """Seconds since the process was started."""
        return time.perf_counter() - self._started

    def _send_all(self) -> None:
        while (data := self._outbox.get()) is not None:
            try:
                self._conn.send_bytes(data)
            except (OSError, TypeError, ValueError):  # the process ended, or the pipe was closed; whoever waits finds out
                return

    def submit(self, fn: Callable, *args) -> SideTask:
        """Send ``fn(*args)`` and return at once; the process runs what it is sent in order."""
        import pickle

        self._outbox.put(pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL))  # pickled here: a failure raises here
        self._sent += 1
        return SideTask(self, self._sent - 1)

    def answer(self, number: int):
        """The result of the task sent as ``number`` (0 the first), raising its exception."""
        import pickle

        while number not in self._answers:
            try:
                self._answers[self._received] = self._conn.recv_bytes()
            except (EOFError, OSError):
                self._proc.join(timeout=1)
                raise CadError(f"the side process ended with status {self._proc.exitcode} during a task") from None
            self._received += 1
        status, value = pickle.loads(self._answers.pop(number))
        if status != "ok":
            raise value
        return value

    def close(self) -> None:
        """End the process at once, whatever it is doing."""
        self._outbox.put(None)
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()
        # The sender may be in the middle of a large task: with the process gone its write fails and it returns.
        # Closing the pipe under it instead made the write fail on a closed handle, with a traceback on Ctrl-C.
        self._sender.join(timeout=10)
        self._conn.close()


class SideTask:
    """One function sent to a :class:`SideProcess`."""

    def __init__(self, side: SideProcess, number: int) -> None:
        self._side, self._number = side, number
        self._outcome: tuple | None = None

    def result(self):
        """The function's result; its exception is raised here, again on every call."""
        if self._outcome is None:
            try:
                self._outcome = (True, self._side.answer(self._number))
            except Exception as exc:
                self._outcome = (False, exc)
        ok, value = self._outcome
        if not ok:
            raise value
        return value


def _peak_rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KB on Linux


def _result(fut, timeout: float | None = None):
    """A task's result; a worker that died (out of memory, killed) becomes a :class:`CadError`.

    A worker that dies holding data scattered to it cancels the tasks that take it: the scheduler cannot send
    it again. That is the same death, seen from the task.
    """
    from concurrent.futures import CancelledError

    from distributed import KilledWorker

    try:
        return fut.result(timeout=timeout)
    except (KilledWorker, CancelledError) as exc:
        raise CadError(f"a dask worker died while running {fut.key} ({type(exc).__name__}: {exc}); it may have run out of memory") from None
