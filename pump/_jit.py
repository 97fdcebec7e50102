"""Optional numba JIT for the scalar hot loops (the pump's `advance` kernel, the pipe coupling's kernel).

``njit(fn)`` is ``numba.njit(cache=True)(fn)`` when numba imports and the environment variable
``BOOMPUMP_NO_JIT`` is not ``"1"``; otherwise ``fn`` itself, unchanged (the pure-Python fallback is the same
function, not a copy). Compilation is lazy: numba compiles a kernel on its first call (not at import) and, with
``cache=True``, stores the machine code next to the module in ``__pycache__``, so later processes load it in
milliseconds. ``JIT_ACTIVE`` says which of the two is in use (numba's dispatcher keeps the Python original as
``.py_func``).

Install numba with the ``fast`` extra: ``pip install -e ".[fast]"``.
"""

from __future__ import annotations

import os

JIT_ACTIVE = False
_numba = None
if os.environ.get("BOOMPUMP_NO_JIT", "") != "1":
    try:
        import numba as _numba

        JIT_ACTIVE = True
    except ImportError:  # numba is an optional dependency: the pure-Python functions are used as they are
        _numba = None


def njit(fn):
    """``numba.njit(cache=True)(fn)`` when `JIT_ACTIVE`, else ``fn`` (compiled lazily, on the first call)."""
    if not JIT_ACTIVE:
        return fn
    return _numba.njit(cache=True)(fn)
