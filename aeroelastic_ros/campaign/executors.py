"""Where the cases run: any ``concurrent.futures.Executor``.

* ``processes`` (default): :class:`concurrent.futures.ProcessPoolExecutor` on this machine's
  cores (nothing to install); its workers ignore SIGINT, so Ctrl-C reaches the campaign alone;
* ``serial``: in this process, one case after the other (the baseline of the overhead);
* ``dask-local``: a Dask ``LocalCluster`` of ``workers`` single-threaded worker processes on
  127.0.0.1, through ``Client(cluster).get_executor()``;
* ``tcp://HOST:PORT``: an existing Dask scheduler, ``Client(address).get_executor()``.

Dask is the optional extra ``aeroelastic_ros[cluster]``; it is imported only when asked for.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
from concurrent.futures import Executor, Future, ProcessPoolExecutor

__all__ = ["SerialExecutor", "open_executor", "check_scheduler"]

_TCP = re.compile(r"^tcp://[A-Za-z0-9._\-\[\]:]+:\d{1,5}$")


def check_scheduler(s: str) -> str:
    if s in ("processes", "serial", "dask-local") or _TCP.match(s):
        return s
    raise ValueError(f"--scheduler {s!r}: allowed processes, serial, dask-local, tcp://HOST:PORT")


class SerialExecutor(Executor):
    """Runs each submitted call at once, in this process."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        f: Future = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as e:  # noqa: BLE001 - handed to the caller through the future
            if isinstance(e, KeyboardInterrupt):
                raise
            f.set_exception(e)
        return f


def _quiet_worker() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _dask():
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ValueError("--scheduler dask-local/tcp://: Dask is not installed "
                         "(pip install 'aeroelastic_ros[cluster]')") from None  # fmt: skip
    return Client, LocalCluster


@contextlib.contextmanager
def open_executor(scheduler: str, workers: int | None):
    """``(executor, workers, text)`` for ``scheduler``; closed (and a LocalCluster stopped) on
    leaving, pending work cancelled."""
    n = workers or os.cpu_count() or 1
    if scheduler == "serial":
        yield SerialExecutor(), 1, "serial (this process)"
        return
    if scheduler == "processes":
        ex = ProcessPoolExecutor(max_workers=n, initializer=_quiet_worker)
        try:
            yield ex, n, f"process pool of {n}"
        finally:
            ex.shutdown(wait=True, cancel_futures=True)
        return
    Client, LocalCluster = _dask()
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)  # its INFO lines are not ours
    if scheduler == "dask-local":
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # inherited by the worker processes
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)  # fmt: skip
        client = Client(cluster)
        text = f"Dask LocalCluster of {n}"
    else:
        cluster = None
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError) as e:
            raise ValueError(f"--scheduler {scheduler}: cannot connect: {e}") from None
        n = max(1, sum(w.get("nthreads", 1)
                       for w in client.scheduler_info()["workers"].values()))  # fmt: skip
        text = f"Dask cluster {scheduler} ({n} threads)"
    try:
        yield client.get_executor(pure=False), n, text
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
