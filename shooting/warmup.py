"""Compile (or load from numba's cache) every kernel and time it.

The solver's kernels have fixed signatures and are compiled when
:mod:`shooting.kernels.assemble` is first imported; later processes load them
from the on-disk cache.  The demo problem's own small kernels (a user's
problem compiles its kernels the same way) and one solve complete the warm-up.
"""

from __future__ import annotations

import sys
import time
from importlib import import_module

import numpy as np

from .signatures import boundary_kernel, rhs_kernel

_KERNEL_MODULE = "shooting.kernels.assemble"


@rhs_kernel
def demo_rhs(arc, t, y, p, c, out):
    """y'' = -y: the warm-up problem (with y(0) = 0, y(1) = sin 1)."""
    out[0] = y[1]
    out[1] = -y[0]
    return 0


@boundary_kernel
def demo_boundary(times, ya, yb, p, c, out):
    """y(0) = 0, y(1) = sin 1."""
    out[0] = ya[0]
    out[1] = yb[0] - np.sin(1.0)
    return 0

_KERNELS = ("evaluate", "assemble_segments", "select_grids", "record_dense")


def warmup_kernels() -> dict[str, float]:
    """Compile or load every kernel, then solve a demo problem.

    Returns
    -------
    dict
        Seconds per stage: the solver kernels (keyed with ``compiled`` or
        ``loaded from cache``) and the first solve with each integrator.
    """
    seconds: dict[str, float] = {}
    already = _KERNEL_MODULE in sys.modules
    started = time.perf_counter()
    module = import_module(_KERNEL_MODULE)
    elapsed = time.perf_counter() - started
    hits = sum(sum(getattr(module, name).stats.cache_hits.values()) for name in _KERNELS)
    how = ("already in memory" if already else
           "loaded from cache" if hits == len(_KERNELS) else "compiled")
    seconds[f"solver kernels ({len(_KERNELS)}, {how})"] = elapsed

    from .method import FixedStepRK, MultipleShooting
    from .problem import MPBVP, Guess
    from .solver import solve

    problem = MPBVP(rhs=demo_rhs, boundary=demo_boundary, n_states=2, n_arcs=1, n_boundary=2,
                    t0=0.0, tf=1.0, guess=Guess(times=[0.0, 1.0], y=lambda t, arc: np.zeros(2)))
    for method in (MultipleShooting(nodes=2),
                   MultipleShooting(nodes=2, integrator=FixedStepRK("rk4", 4))):
        started = time.perf_counter()
        result = solve(problem, method)
        if not result.success:
            raise RuntimeError(f"warm-up solve failed: {result.message}")
        seconds[f"first solve ({method.integrator.tableau})"] = time.perf_counter() - started
    return seconds
