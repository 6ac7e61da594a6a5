"""Matrix exponential for small dense matrices (exact propagation of affine arcs).

Scaling and squaring with a degree-18 Taylor polynomial: the matrix is scaled
by ``2^-s`` until its 1-norm is at most 1/2, where the Taylor remainder is
below ``0.5^19 / 19! < 2e-23`` relative, then squared ``s`` times.  SciPy's
``expm`` is accurate too but costs milliseconds per call for some small
matrices; this kernel costs microseconds.
"""

import numpy as np

from .._jit import njit, types
from .linalg import matmul

_TAYLOR_DEGREE = 18


@njit(types.void(types.float64[:, ::1], types.float64[:, ::1]), cache=True)
def expm_small(M, out):
    """``out = exp(M)`` for a square matrix ``M`` (m, m).  Never raises."""
    m = M.shape[0]
    norm = 0.0
    for j in range(m):
        col = 0.0
        for i in range(m):
            col += abs(M[i, j])
        norm = max(norm, col)
    squarings = 0
    if norm > 0.5:
        squarings = int(np.ceil(np.log2(norm / 0.5)))
    scale = 0.5 ** squarings
    # Element loops only: numba's array expressions (M * scale, np.eye + ...,
    # out[:, :] = P) cost seconds of compile time for this small kernel.
    X = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            X[i, j] = M[i, j] * scale
    # Horner: exp(X) ~ I + X (I + X/2 (I + X/3 (...))).
    P = np.zeros((m, m))
    for i in range(m):
        P[i, i] = 1.0
    for k in range(_TAYLOR_DEGREE, 0, -1):
        XP = matmul(X, P)
        for i in range(m):
            for j in range(m):
                P[i, j] = XP[i, j] / k
            P[i, i] += 1.0
    for _ in range(squarings):
        P = matmul(P, P)
    for i in range(m):
        for j in range(m):
            out[i, j] = P[i, j]
