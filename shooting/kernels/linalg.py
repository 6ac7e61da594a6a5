"""Small dense linear algebra for the kernels, written as loops.

numba's BLAS-backed ``@`` / ``np.dot`` adds seconds of compile time to every
kernel that uses it; the matrices here are small (tens of rows), where plain
loops are as fast.
"""

import numpy as np

from .._jit import njit, types


@njit(cache=True)
def matmul(X, Y):
    """``X @ Y`` for 2-D arrays, shapes (a, b) and (b, c) -> (a, c)."""
    out = np.zeros((X.shape[0], Y.shape[1]))
    for i in range(X.shape[0]):
        for k in range(X.shape[1]):
            x = X[i, k]
            if x != 0.0:
                for j in range(Y.shape[1]):
                    out[i, j] += x * Y[k, j]
    return out


@njit(types.void(types.float64[:, ::1], types.float64[:, :, ::1]), cache=True)
def matrix_powers(E, out):
    """``out[k] = E^k`` for ``k = 0 .. out.shape[0] - 1``; ``E`` (m, m)."""
    m = E.shape[0]
    for i in range(m):
        for j in range(m):
            out[0, i, j] = 1.0 if i == j else 0.0
    for k in range(1, out.shape[0]):
        for i in range(m):
            for j in range(m):
                acc = 0.0
                for l in range(m):
                    acc += E[i, l] * out[k - 1, l, j]
                out[k, i, j] = acc
