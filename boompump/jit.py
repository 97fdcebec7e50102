"""The numba conventions every kernel module shares (a foundation module: numba only, optional).

``njit(fn)`` is ``numba.njit(cache=True)(fn)`` when numba imports and the environment variable ``BOOMPUMP_NO_JIT``
is not ``"1"``; otherwise ``fn`` itself, unchanged (the pure-Python fallback is the same function, not a copy).
Compilation is lazy: numba compiles a kernel on its first call (not at import) and, with ``cache=True``, stores the
machine code next to the module in ``__pycache__``, so later processes load it in milliseconds. ``JIT_ACTIVE`` says
which of the two is in use (numba's dispatcher keeps the Python original as ``.py_func``).

Kernels call kernels of other modules, but numba's on-disk cache checks only the calling function's own source
file: an edited callee would run stale inside a cached caller. `purge_stale_caches` drops the cache of a group of
kernel folders whenever any of their sources changed (a fingerprint of sizes and modification times kept beside the
cache); `boompump.pump._jit` and `boompump.boom.chambers` call it for their folders.
"""

from __future__ import annotations

import os

JIT_ACTIVE = False
_numba = None
if os.environ.get("BOOMPUMP_NO_JIT", "") != "1":
    try:
        import numba as _numba

        JIT_ACTIVE = True
    except ImportError:  # without numba the pure-Python functions are used as they are
        _numba = None

_STAMP = "boompump-kernels.stamp"


def purge_stale_caches(dirs, names: tuple[str, ...] | None = None) -> None:
    """Drop numba's cached machine code (``.nbi``/``.nbc``) in every folder of ``dirs`` when the fingerprint of their
    sources changed: every ``.py`` file of the folders, or only ``names`` when given."""
    stamp = []
    for d in dirs:
        try:
            files = sorted(names) if names is not None else sorted(n for n in os.listdir(d) if n.endswith(".py"))
        except OSError:
            continue
        for n in files:
            try:
                st = os.stat(os.path.join(d, n))
            except OSError:
                continue
            stamp.append(f"{os.path.basename(d)}/{n}:{st.st_size}:{st.st_mtime_ns}")
    text = "\n".join(stamp)
    for d in dirs:
        cache = os.path.join(d, "__pycache__")
        marker = os.path.join(cache, _STAMP)
        try:
            with open(marker, encoding="utf-8") as f:
                if f.read() == text:
                    continue
        except OSError:
            pass
        try:
            for n in os.listdir(cache):
                if n.endswith((".nbi", ".nbc")):
                    os.remove(os.path.join(cache, n))
            with open(marker, "w", encoding="utf-8") as f:
                f.write(text)
        except OSError:  # no cache folder yet, or read-only (numba then caches elsewhere): nothing to drop here
            pass


def njit(fn=None, *, ieee_division: bool = False):
    """``numba.njit(cache=True)(fn)`` when `JIT_ACTIVE`, else ``fn`` (compiled lazily, on the first call).

    ``ieee_division=True`` (as ``@njit(ieee_division=True)``) compiles with numba's ``error_model="numpy"``: a float
    division by zero gives inf or nan, as IEEE 754 and numpy do, instead of the check that raises ZeroDivisionError
    as Python (and the uncompiled fallback) would. That check is a branch in every division, which keeps LLVM from
    vectorising a loop that divides (the compressible line's face and cell loops: each element's operations are the
    same, so the numbers are bit for bit those of the scalar loop). Only for kernels whose divisors are never zero in
    a valid run: there the two models give the same numbers."""
    if fn is None:
        return lambda f: njit(f, ieee_division=ieee_division)
    if not JIT_ACTIVE:
        return fn
    return _numba.njit(cache=True, error_model="numpy" if ieee_division else "python")(fn)
