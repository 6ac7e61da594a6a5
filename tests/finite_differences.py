"""Central differences for the gradient checks of the canonical systems."""

from __future__ import annotations

from typing import Callable

import numpy as np


def central_gradient(function: Callable[[np.ndarray], float], x: np.ndarray,
                     step: float = 1e-6) -> np.ndarray:
    """Gradient of a scalar ``function`` at ``x`` (n,), relative steps ``step max(1, |x_i|)``."""
    out = np.empty(x.size)
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = step * max(1.0, abs(x[i]))
        out[i] = (function(x + e) - function(x - e)) / (2 * e[i])
    return out
