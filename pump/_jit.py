"""numba for the pump's, the line's and the pipe coupling's kernels, with `boompump.jit`'s conventions.

``njit`` and ``JIT_ACTIVE`` are `boompump.jit`'s (``numba.njit(cache=True)`` unless numba is missing or
``BOOMPUMP_NO_JIT=1``; the pure-Python fallback is the same function); this module adds the kernel folders whose
caches are dropped together when any of their sources changed.
"""

from __future__ import annotations

import os

from boompump.jit import JIT_ACTIVE, njit, purge_stale_caches

__all__ = ["JIT_ACTIVE", "njit"]

# The delivery loop calls the pump's and the line's kernels, the line's the material law's, the coupling's the
# line's: the caches of pump/, pump/line/ and boompump/coupling/ are dropped together when any of their sources
# changed (`boompump.jit.purge_stale_caches`).
_KERNEL_DIRS = ("", "line")  # pump/ and pump/line/, relative to this file


def _kernel_dirs() -> list[str]:
    here = os.path.dirname(os.path.abspath(__file__))
    dirs = [os.path.join(here, d) for d in _KERNEL_DIRS]
    # boompump/coupling (pipe_forces' kernels): beside this folder when installed (boompump/pump), under boompump/
    # in the source tree (pump/ is mapped to boompump.pump by setuptools' package-dir)
    parent = os.path.dirname(here)
    for candidate in (os.path.join(parent, "coupling"), os.path.join(parent, "boompump", "coupling")):
        if os.path.isdir(candidate):
            dirs.append(candidate)
            break
    return dirs


if JIT_ACTIVE:
    purge_stale_caches(_kernel_dirs())
