"""Where a sweep's tasks run: inline (one worker), a pool of worker processes (one BLAS thread each), or a Dask
cluster (``--scheduler``). One `Executor` serves a whole sweep: its pool starts once, and each worker loads the
engine's imports and compiled kernels once, in the pool's initializer, not per task; a Dask client connects once,
before the sweep creates anything on disk. A task is (tag, a module-level function, its arguments), so that worker
processes can import and unpickle it; results are yielded as tasks finish. No physical quantities: the units are
those of the tasks' results.

On Linux the workers are forked from the sweep's process (they start in milliseconds with everything it has
imported and compiled; spawning fresh interpreters costs ~1.5-2.5 s a worker, as much as one time-engine point)
unless other Python threads run (then they are spawned); elsewhere they are spawned.
"""

from __future__ import annotations

import os
import sys
import threading
import warnings
from contextlib import contextmanager

from boompump.errors import InputError

_BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _workers(workers: int | None) -> int:
    return max(1, int(workers)) if workers else (os.cpu_count() or 1)


@contextmanager
def _one_blas_thread():
    """One BLAS thread in the interpreters spawned inside the block (read when they load OpenBLAS); the parent's
    environment is restored. With the default (a thread per core) two workers on two cores oversubscribe, and the
    time engine scaled 1.3x instead of 1.8x from 1 to 2 workers."""
    saved = {k: os.environ.get(k) for k in _BLAS_THREADS}
    os.environ.update({k: "1" for k in _BLAS_THREADS})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _loaded_blas() -> list:
    """(set, get) thread-count functions of every OpenBLAS loaded in this process (numpy's and scipy's builds;
    Linux: found in /proc/self/maps), [] where that cannot be told."""
    import ctypes

    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as f:
            paths = {line.split()[-1] for line in f if line.rstrip().endswith(".so") or ".so." in line}
    except OSError:
        return []
    out = []
    for path in sorted(p for p in paths if p.startswith("/") and "openblas" in os.path.basename(p).lower()):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for prefix, suffix in (("openblas", ""), ("openblas", "64_"), ("scipy_openblas", ""), ("scipy_openblas", "64_")):
            set_, get = (getattr(lib, f"{prefix}_{verb}_num_threads{suffix}", None) for verb in ("set", "get"))
            if set_ is not None and get is not None:
                out.append((set_, get))
                break
    return out


@contextmanager
def one_blas_thread_here():
    """One BLAS thread in this process inside the block (restored after): the sweep's small matrix products run
    as they do in its workers, and a busy second core cannot stall a threaded product."""
    libs = _loaded_blas()
    saved = [get() for _, get in libs]
    for set_, _ in libs:
        set_(1)
    try:
        yield
    finally:
        for (set_, _), n in zip(libs, saved):
            set_(n)


def _start_method() -> str:
    """fork on Linux when this process runs no other Python thread (a lock held by one would stay locked in the
    child; OpenBLAS's own threads are fork-safe), else spawn."""
    return "fork" if sys.platform.startswith("linux") and threading.active_count() == 1 else "spawn"


def pool_starts_fast() -> bool:
    """Whether a pool's workers start in milliseconds here (forked), rather than in seconds (spawned)."""
    return _start_method() == "fork"


def _init_worker(warm, forked: bool) -> None:
    """A pool worker's start: one BLAS thread, then the engine's imports and compiled kernels, once per process."""
    if forked:
        for set_, _ in _loaded_blas():
            set_(1)
    if warm is not None:
        warm()


class Executor:
    """Runs a sweep's tasks: inline when ``workers`` is 1, on a process pool of ``workers`` (default: all cores)
    started on first use and kept for the sweep, or on the Dask cluster at ``scheduler``. ``warm``: a module-level
    function each pool worker runs once when it starts. Use as a context manager: it connects on entry, and this
    process keeps one BLAS thread inside it."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None, warm=None):
        self.scheduler = scheduler
        self.workers = 1 if scheduler is not None else _workers(workers)
        self._warm = warm
        self._pool = None
        self._client = None
        self._blas = None

    @property
    def parallel(self) -> bool:
        return self.scheduler is not None or self.workers > 1

    def __enter__(self) -> Executor:
        if self.scheduler is not None:
            self._client = _connect(self.scheduler)
        self._blas = one_blas_thread_here()
        self._blas.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.close()
        finally:
            self._blas.__exit__(None, None, None)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def map(self, fn, arg_list: list) -> list:
        """``[fn(*args) for args in arg_list]``, run where the executor runs tasks."""
        out = {}
        for i, r in self.imap([(i, fn, args) for i, args in enumerate(arg_list)]):
            out[i] = r
        return [out[i] for i in range(len(arg_list))]

    def imap(self, tasks):
        """Yield (tag, result) as the tasks (tag, function, arguments) finish."""
        if not tasks:
            return
        if self._client is not None:
            yield from self._imap_dask(tasks)
        elif self.workers == 1:
            for tag, fn, args in tasks:
                yield tag, fn(*args)
        else:
            yield from self._imap_pool(tasks)

    def _imap_pool(self, tasks):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with _one_blas_thread(), warnings.catch_warnings():
            # (workers start at a submit, all of them inside the block; Python >= 3.12 warns of a fork in a process
            # with threads, which here are OpenBLAS's own, parked and fork-safe: _start_method spawns otherwise)
            warnings.filterwarnings("ignore", message=r".*use of fork\(\) may lead to deadlocks",
                                    category=DeprecationWarning)
            if self._pool is None:
                method = _start_method()
                self._pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context(method),
                                                 initializer=_init_worker, initargs=(self._warm, method == "fork"))
            futures = {self._pool.submit(fn, *args): tag for tag, fn, args in tasks}
        yield from _drain(futures, as_completed)

    def _imap_dask(self, tasks):
        from distributed import as_completed

        futures = {self._client.submit(fn, *args, pure=False): tag for tag, fn, args in tasks}
        yield from _drain(futures, as_completed)


def _drain(futures: dict, as_completed):
    """(tag, result) of each future as it completes (a process pool's or Dask's ``as_completed``); on any error or
    Ctrl-C the futures not yet run are cancelled."""
    try:
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    except BaseException:
        for f in futures:
            f.cancel()
        raise


def _connect(scheduler: str):
    """A Dask client of ``scheduler``, or one `InputError` line; a TCP address is probed first, so that nothing
    listening there fails at once rather than after the client's timeout."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler: dask.distributed is not installed (pip install 'boompump[cluster]')") from None
    if scheduler.startswith("tcp://"):
        import socket

        host, _, port = scheduler[len("tcp://"):].rstrip("/").rpartition(":")
        if not host or not port.isdigit():
            raise InputError(f"--scheduler: expected tcp://HOST:PORT, got {scheduler!r}")
        try:
            socket.create_connection((host.strip("[]"), int(port)), timeout=10).close()
        except OSError as exc:
            why = exc.strerror or str(exc) or type(exc).__name__
            raise InputError(f"--scheduler: cannot connect to {scheduler!r}: {why}") from None
    try:
        return Client(scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--scheduler: cannot connect to {scheduler!r}: {' '.join(str(exc).split())}") from None
