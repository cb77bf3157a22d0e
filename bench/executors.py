"""Where a matrix run's tasks (``bench.tasks``) execute: in this process
(the default, no cluster), on a local Dask cluster (``--workers N``:
processes, one thread each), or on an existing Dask scheduler
(``--scheduler tcp://HOST:PORT``). The runner sees one interface:
``submit(fn, *args, timing=...)`` returns a future, ``as_completed(futures)``
yields them as they finish; futures may be passed as arguments;
``release(future)`` drops a result the runner has written, so that a run
holds the arrays of the cells not yet written, not of every cell.

Timed tasks ask for one unit of the worker resource ``timing``: a worker
started with ``--resources timing=1`` runs one of them at a time, so a
cell's cold and warm timings are never shared with another timed task on
that worker. A cluster with no such worker is refused before any work."""

from __future__ import annotations

import logging

from infra.interrupt import interrupted

TIMING_RESOURCE = "timing"


class ExecutorError(RuntimeError):
    """The cluster cannot be reached or cannot run the tasks as asked."""


class CodeMismatch(ExecutorError):
    """A worker refused a task: its own code hash is not the client's
    (another checkout, or files edited after it loaded them). Raised on the
    worker (``bench.tasks.require_code``), passed through to the client."""


class _Lazy:
    """An in-process future: computed on first ``result()``, its future
    arguments first. Lazy, so that the runner writes each cell as soon as it
    is done and an interrupted run loses at most the cell in progress."""

    def __init__(self, fn, args):
        self.fn, self.args = fn, args
        self._done, self._value, self._error = False, None, None

    def result(self):
        if not self._done:
            try:
                args = [a.result() if isinstance(a, _Lazy) else a for a in self.args]
                self._value = self.fn(*args)
            except MemoryError as exc:  # kept (without its frames' arrays) and raised to each caller
                self._error = exc.with_traceback(None)
            except RuntimeError as exc:
                if interrupted(exc):  # Ctrl-C inside a Dr.Jit loop: an interruption, not a crash
                    raise KeyboardInterrupt from exc
                raise
            self._done, self.args = True, ()
        if self._error is not None:
            raise self._error
        return self._value

    def release(self):
        self._value = None  # done: a task that took it as an argument has run, or takes None

    @property
    def finished(self) -> bool:
        return self._done and self._error is None


class InProcess:
    name = "in-process"
    workers = 1

    def submit(self, fn, *args, timing: bool = False, key: str | None = None):
        return _Lazy(fn, args)

    @staticmethod
    def share(value):
        return value

    def as_completed(self, futures, started=None):
        """``started(future)`` is called as each task begins (here, one at a time)."""
        for f in futures:
            if started is not None:
                started(f)
            try:
                f.result()
            except MemoryError:  # raised again where the runner asks for this future's result
                pass
            yield f

    @staticmethod
    def result(future):
        return future.result()

    @staticmethod
    def release(future):
        future.release()

    @staticmethod
    def finished(future) -> bool:
        """Computed without error (and not written yet, where the runner asks)."""
        return future.finished

    def describe(self) -> dict:
        return {"executor": self.name}

    def close(self) -> None:
        pass


class DaskExecutor:
    def __init__(self, workers: int | None = None, scheduler: str | None = None, timeout_s: float = 10.0):
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - a dependency of the package
            raise ExecutorError(f"Dask distributed is not installed ({exc}); `pip install distributed`") from None
        self.cluster = None
        # the cluster's own log lines (a lost connection, a task that raised) would print tracebacks
        # before the one-line error the CLI gives; the errors themselves still reach the runner
        for name in ("distributed", "distributed.client", "distributed.worker", "distributed.nanny"):
            logging.getLogger(name).setLevel(logging.CRITICAL)
        try:
            if scheduler:
                self.client = Client(scheduler, timeout=timeout_s)
            else:
                self.cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                            resources={TIMING_RESOURCE: 1}, dashboard_address=":0",
                                            silence_logs=logging.CRITICAL)
                self.client = Client(self.cluster)
        except (OSError, TimeoutError) as exc:
            self.close()
            raise ExecutorError(f"cannot reach the Dask scheduler {scheduler or '(local)'}: {exc}") from None
        info = self.client.scheduler_info().get("workers", {})
        timed = [w for w in info.values() if w.get("resources", {}).get(TIMING_RESOURCE, 0) >= 1]
        if not timed:
            where = scheduler or "the local cluster"
            self.close()
            raise ExecutorError(f"no worker of {where} offers the '{TIMING_RESOURCE}' resource: start workers with "
                                f"`dask worker {scheduler or 'ADDRESS'} --nthreads 1 --resources {TIMING_RESOURCE}=1`")
        self.workers = len(info)
        self.name = f"dask ({'local, ' if self.cluster else ''}{self.workers} workers)"

    def submit(self, fn, *args, timing: bool = False, key: str | None = None):
        return self.client.submit(fn, *args, resources={TIMING_RESOURCE: 1} if timing else None, pure=False,
                                  key=key)

    def share(self, value):
        """A value many tasks take (a cached truth): sent to the cluster once."""
        return self.client.scatter(value)

    def as_completed(self, futures, started=None):
        """``started`` is not called: the workers run many tasks at once and
        say nothing when one begins; progress counts finished tasks."""
        from distributed import as_completed

        yield from as_completed(futures)

    @staticmethod
    def result(future):
        """The task's value; the task's own exceptions pass through (they are
        the library's, with their messages), the cluster's become an
        ``ExecutorError`` (a task whose workers kept dying, a lost connection)."""
        try:
            return future.result()
        except Exception as exc:
            if type(exc).__module__.split(".")[0] in ("distributed", "dask", "tornado", "asyncio"):
                raise ExecutorError(f"the cluster failed a task ({type(exc).__name__}: {exc})") from exc
            raise

    @staticmethod
    def release(future):
        """The client's hold on the result; the cluster keeps it while a
        task that takes it as an argument still has to run."""
        future.release()

    @staticmethod
    def finished(future) -> bool:
        """The task finished on a worker without error (its result can be fetched)."""
        return future.status == "finished"

    def describe(self) -> dict:
        return {"executor": self.name, "scheduler": self.client.scheduler.address, "workers": self.workers}

    def close(self) -> None:
        for thing in (getattr(self, "client", None), self.cluster):
            if thing is not None:
                try:
                    thing.close()
                except Exception:  # closing a half-started cluster: nothing more to do
                    pass


def check_scheduler_address(address: str) -> str:
    """``--scheduler`` as ``tcp://HOST:PORT`` (or ``HOST:PORT``, Dask's
    default protocol), checked before Dask parses it: Dask raises
    ValueError or TypeError for a missing or non-numeric port and for the
    ``inproc://`` (same process only) and ``ucx://`` (ucx-py) protocols.
    Raises ``ExecutorError``; returns the address."""
    shown = f"--scheduler {address!r}"
    if not address.strip():
        raise ExecutorError(f"{shown}: empty (give tcp://HOST:PORT, or leave --scheduler out to run in-process)")
    protocol, sep, rest = address.partition("://")
    if not sep:
        protocol, rest = "tcp", address
    if protocol != "tcp":
        raise ExecutorError(f"{shown}: protocol {protocol + '://'!r} is not supported (use tcp://HOST:PORT)")
    if rest.startswith("["):  # [IPv6]:PORT
        host, close, port = rest[1:].partition("]")
        port = port[1:] if close and port.startswith(":") else None
    else:
        host, colon, port = rest.rpartition(":")
        port = port if colon else None
    if port is None:
        raise ExecutorError(f"{shown}: no port (expected tcp://HOST:PORT)")
    if not (port.isascii() and port.isdigit() and 1 <= int(port) <= 65535):
        raise ExecutorError(f"{shown}: port {port!r} is not a number in 1..65535")
    if not host or any(c.isspace() or c in "/?#@[]" or (c == ":" and not rest.startswith("[")) for c in host):
        raise ExecutorError(f"{shown}: {'no host' if not host else f'host {host!r} is not a host name or address'} "
                            "(expected tcp://HOST:PORT)")
    return address


def make_executor(workers: int | None = None, scheduler: str | None = None):
    if workers and scheduler is not None:
        raise ExecutorError("--workers and --scheduler exclude each other")
    if scheduler is not None:  # "" is an error, not the in-process default
        return DaskExecutor(scheduler=check_scheduler_address(scheduler))
    if workers:
        if workers < 1:
            raise ExecutorError(f"--workers {workers}: must be at least 1")
        return DaskExecutor(workers=workers)
    return InProcess()
