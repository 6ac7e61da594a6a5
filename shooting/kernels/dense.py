"""Dense output: its evaluation, and its construction for exactly propagated arcs.

:func:`polynomial_values` evaluates the piecewise polynomials of
:class:`shooting.solution.DenseSolution` (Runge–Kutta continuous extensions
and Hermite quintics alike).

Construction for affine arcs (:func:`exact_dense_arc`), by quintic Hermite
interpolation.
On an affine arc ``y' = A y + c`` the values at equally spaced substeps follow
from one exact substep map ``[y; 1] -> E [y; 1]`` (``E = exp([[A, c], [0, 0]] h)``),
and the first two derivatives from ``f = A y + c`` and ``f' = A f``.  The
quintic that matches value, first and second derivative at both ends of a
substep is written as ``y0 + sum_d Q[:, d] theta^(d+1)`` (the layout of
:class:`shooting.solution.DenseSolution`).
"""

import numpy as np

from .._jit import njit, types
from .codes import NONFINITE, OK

_vf = types.float64[::1]
_mf = types.float64[:, ::1]


@njit(cache=True)
def _derivatives(A, c, y, h, d, s):
    """``d = h (A y + c)`` and ``s = h^2 A (A y + c)``, shapes (n,)."""
    n = y.size
    for i in range(n):
        acc = c[i]
        for j in range(n):
            acc += A[i, j] * y[j]
        d[i] = h * acc
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += A[i, j] * d[j]
        s[i] = h * acc


@njit(types.int64(_mf, _mf, _mf, _vf, types.int64, types.float64, types.float64,
                  _vf, _vf, _mf, types.float64[:, :, ::1], types.int64), cache=True)
def exact_dense_arc(nodes, E, A, c, q, t0, h_seg, t_start, t_step, y_start, Q, offset):
    """Write the substeps of every segment of one affine arc.

    Parameters
    ----------
    nodes : ndarray, shape (m, n)
        Node values of the arc's ``m`` equal segments (segment ``i`` starts at
        ``t0 + i h_seg``).
    E : ndarray, shape (n + 1, n + 1)
        Exact one-substep map of ``[y; 1]`` for the substep ``h_seg / q``.
    A, c : ndarray, shapes (n, n) and (n,)
        The affine right-hand side.
    q : int
        Substeps per segment.
    t0, h_seg : float
        Start of the arc and segment length (s).
    t_start, t_step, y_start, Q : ndarray
        Outputs, shapes (n_steps,), (n_steps,), (n_steps, n), (n_steps, n, 5);
        rows ``offset .. offset + m q`` are written.
    offset : int
        First row to write.

    Returns
    -------
    int
        ``OK``, or ``NONFINITE`` if a value is not finite.
    """
    m, n = nodes.shape
    h = h_seg / q
    y0 = np.empty(n)
    y1 = np.empty(n)
    d0 = np.empty(n)
    d1 = np.empty(n)
    s0 = np.empty(n)
    s1 = np.empty(n)
    row = offset
    for seg in range(m):
        for i in range(n):
            y0[i] = nodes[seg, i]
        _derivatives(A, c, y0, h, d0, s0)
        for k in range(q):
            for i in range(n):
                acc = E[i, n]
                for j in range(n):
                    acc += E[i, j] * y0[j]
                y1[i] = acc
            _derivatives(A, c, y1, h, d1, s1)
            t_start[row] = t0 + seg * h_seg + k * h
            t_step[row] = h
            for i in range(n):
                if not np.isfinite(y1[i]):
                    return NONFINITE
                r0 = y1[i] - y0[i] - d0[i] - 0.5 * s0[i]
                r1 = d1[i] - d0[i] - s0[i]
                r2 = s1[i] - s0[i]
                y_start[row, i] = y0[i]
                Q[row, i, 0] = d0[i]
                Q[row, i, 1] = 0.5 * s0[i]
                Q[row, i, 2] = 10.0 * r0 - 4.0 * r1 + 0.5 * r2
                Q[row, i, 3] = -15.0 * r0 + 7.0 * r1 - r2
                Q[row, i, 4] = 6.0 * r0 - 3.0 * r1 + 0.5 * r2
                y0[i] = y1[i]
                d0[i] = d1[i]
                s0[i] = s1[i]
            row += 1
    return OK


@njit(types.void(types.int64[::1], _vf, _mf, types.float64[:, :, ::1], _mf, types.int64),
      cache=True)
def polynomial_values(step, theta, y_start, Q, out, order):
    """``out[k] = d^order/dtheta^order (y_start[step[k]] + sum_d Q[step[k], :, d] theta_k^(d+1))``.

    Parameters
    ----------
    step : ndarray, shape (m,)
        Step of each evaluation point.
    theta : ndarray, shape (m,)
        Normalised position in that step, in [0, 1].
    y_start, Q : ndarray, shapes (n_steps, n) and (n_steps, n, D)
    out : ndarray, shape (m, n)
        Written.
    order : {0, 1}
        Value or first derivative with respect to ``theta``.
    """
    n_deg = Q.shape[2]
    for k in range(step.size):
        j = step[k]
        x = theta[k]
        for i in range(Q.shape[1]):
            acc = 0.0
            if order == 0:                      # Horner on sum_d Q_d x^(d+1)
                for d in range(n_deg - 1, -1, -1):
                    acc = (acc + Q[j, i, d]) * x
                out[k, i] = y_start[j, i] + acc
            else:                               # sum_d (d+1) Q_d x^d
                for d in range(n_deg - 1, -1, -1):
                    acc = acc * x + (d + 1) * Q[j, i, d]
                out[k, i] = acc
