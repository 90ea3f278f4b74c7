"""Executors for concurrent evaluations: serial, local processes, or a Dask cluster."""

from __future__ import annotations

from concurrent.futures import Executor, Future

from crossgauge.errors import CrossgaugeError

__all__ = ["SerialExecutor", "make_executor"]


class SerialExecutor(Executor):
    """Runs each task at submit time, in the calling process (no concurrency)."""

    def submit(self, fn, /, *args, **kwargs):
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:  # delivered through the future, like a real executor
            fut.set_exception(exc)
        return fut


class _DaskExecutor(Executor):
    """A Dask ``Client.get_executor()`` that also closes its client on shutdown."""

    def __init__(self, client):
        self.client = client
        self._ex = client.get_executor()

    def submit(self, fn, /, *args, **kwargs):
        return self._ex.submit(fn, *args, **kwargs)

    def map(self, fn, *iterables, **kwargs):
        return self._ex.map(fn, *iterables, **kwargs)

    def shutdown(self, wait=True, **kwargs):
        try:
            self._ex.shutdown(wait=wait)
        finally:
            self.client.close()


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """A context-managed executor for :func:`minimize_mam`.

    scheduler: address of a running Dask scheduler (``tcp://host:8786``): evaluations go
    to its workers (dask imported only here); the client is closed on exit.
    workers: number of local processes (a ``ProcessPoolExecutor``) if scheduler is None;
    None or 1 gives a :class:`SerialExecutor` (in-process).
    Use as ``with make_executor(4, None) as ex: minimize_mam(..., executor=ex)``.
    """
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError:
            raise CrossgaugeError(
                "--scheduler needs dask.distributed; install it with pip install 'crossgauge[dask]'"
            ) from None
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError, ValueError) as exc:
            raise CrossgaugeError(
                f"cannot connect to the Dask scheduler at {scheduler} ({exc}); check the address"
            ) from None
        return _DaskExecutor(client)
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise CrossgaugeError(f"workers must be a positive integer, got {workers!r}; pass e.g. --workers 2")
    if workers is None or workers == 1:
        return SerialExecutor()
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=workers)
