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


@njit(types.void(types.float64[:, ::1], types.float64[::1]), cache=True)
def balancing_scale(M, d):
    """Diagonal scaling ``d`` (m,) such that ``diag(d)^-1 M diag(d)`` is balanced.

    The Parlett–Reinsch iteration with powers of two (exact in floating
    point, no permutations): for every index the off-diagonal column and row
    1-norms are brought within a factor of 2, until no scaling reduces
    their sum by 5 %.  Rows or columns that are zero off the diagonal keep
    ``d = 1``.
    """
    m = M.shape[0]
    B = np.empty((m, m))
    for i in range(m):
        d[i] = 1.0
        for j in range(m):
            B[i, j] = M[i, j]
    changed = True
    while changed:
        changed = False
        for i in range(m):
            c = 0.0
            r = 0.0
            for j in range(m):
                if j != i:
                    c += abs(B[j, i])
                    r += abs(B[i, j])
            if c == 0.0 or r == 0.0:
                continue
            total = c + r
            f = 1.0
            while c < r / 2.0:
                f *= 2.0
                c *= 4.0
            while c > r * 2.0:
                f /= 2.0
                c /= 4.0
            if (c + r) / f < 0.95 * total:
                changed = True
                d[i] *= f
                for j in range(m):
                    B[i, j] /= f
                    B[j, i] *= f
