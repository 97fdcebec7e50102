"""Where a sweep's tasks run: inline (one worker), a pool of spawned worker processes (one BLAS thread each), or
a Dask cluster (``--scheduler``). A task is (configuration index, frequency indices, a module-level function,
its arguments), so that worker processes can import and unpickle it; results are yielded as tasks finish. No
physical quantities: the units are those of the tasks' results.
"""

from __future__ import annotations

import os

from boompump.errors import InputError

def _workers(workers: int | None) -> int:
    return max(1, int(workers)) if workers else (os.cpu_count() or 1)


def _map(fn, arg_list, workers, scheduler) -> list:
    tasks = [(i, [i], fn, args) for i, args in enumerate(arg_list)]
    out = {}
    for (i, _, _, _), r in _imap(tasks, workers, scheduler):
        out[i] = r
    return [out[i] for i in range(len(arg_list))]


_BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _imap(tasks, workers, scheduler):
    """Yield (task, result) as tasks finish: inline (one worker), a process pool, or a Dask cluster."""
    if not tasks:
        return
    if scheduler is not None:
        yield from _imap_dask(tasks, scheduler)
        return
    n = min(_workers(workers), len(tasks))
    if n == 1:
        for task in tasks:
            yield task, task[2](*task[3])
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # One BLAS thread per worker: with the default (a thread per core) two workers on two cores oversubscribe
    # and the time engine scaled 1.3x instead of 1.8x from 1 to 2 workers. The variables are read when a fresh
    # interpreter loads OpenBLAS, hence spawned (not forked) workers; the parent's environment is restored.
    saved = {k: os.environ.get(k) for k in _BLAS_THREADS}
    os.environ.update({k: "1" for k in _BLAS_THREADS})
    try:
        pool = ProcessPoolExecutor(n, mp_context=mp.get_context("spawn"))
        futures = {pool.submit(t[2], *t[3]): t for t in tasks}
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    with pool:
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def _imap_dask(tasks, scheduler):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler: dask.distributed is not installed (pip install 'boompump[cluster]')") from None
    try:
        client = Client(scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--scheduler: cannot connect to {scheduler!r}: {exc}") from None
    try:
        futures = {client.submit(t[2], *t[3], pure=False): t for t in tasks}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        client.close()
