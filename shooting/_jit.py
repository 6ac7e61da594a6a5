"""The single import point for numba.

Every compiled kernel in the package imports ``njit`` and ``types`` from here,
so that ``NUMBA_DISABLE_JIT=1`` turns the whole package into plain Python with
readable tracebacks and nothing else needs to know whether numba is active.
"""

from numba import config, njit, types

__all__ = ["njit", "types", "JIT_ENABLED"]

#: False when numba compilation is disabled (``NUMBA_DISABLE_JIT=1``).
JIT_ENABLED: bool = not config.DISABLE_JIT
