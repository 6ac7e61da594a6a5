"""Explicit Runge–Kutta stepping of one arc in normalised time.

Arc ``k`` runs over physical times ``[t_a, t_a + length]``; the kernels
integrate ``dy/ds = length * f_k(t_a + s * length, y)`` for ``s`` in the
segment's part of ``[0, 1]``, so moving a switching time moves no grid point.
The step sequence is always given explicitly (a *frozen* grid), which makes
the end value a smooth function of the node value, the switching times and
the parameters: sensitivities by internal numerical differentiation on the
same grid are then consistent derivatives of the discrete map.
"""

import numpy as np

from .._jit import njit
from .codes import MAX_STEPS, NONFINITE, OK, STEP_UNDERFLOW, USER_ERROR


@njit(cache=True)
def rk_step(rhs, arc, t_a, length, s, h, y, p, consts, A, b, nodes, K, first_ready, ytmp, ynew, counter):
    """Take one explicit RK step of size ``h`` in normalised time.

    Parameters
    ----------
    rhs : user right-hand side ``rhs(arc, t, y, p, c, out) -> int``
    arc : int
        Arc index passed to ``rhs``.
    t_a, length : float
        Physical start time and length of the arc.
    s, h : float
        Normalised time at the start of the step and normalised step size.
    y : ndarray, shape (n,)
        State at ``s``.
    p, consts : ndarray
        Unknown parameters and fixed constants, passed through to ``rhs``.
    A, b, nodes : ndarray
        Butcher tableau, shapes (stages, stages), (stages,), (stages,).
    K : ndarray, shape (stages, n)
        Stage derivatives (``dy/ds``), written.  With ``first_ready`` the first
        row already holds the derivative at ``(s, y)`` (FSAL reuse).
    ytmp, ynew : ndarray, shape (n,)
        Workspace and result.
    counter : ndarray, shape (1,)
        Incremented by the number of ``rhs`` evaluations.

    Returns
    -------
    int
        ``OK``, ``USER_ERROR`` or ``NONFINITE``.
    """
    n = y.size
    stages = b.size
    if not first_ready:
        if rhs(arc, t_a + s * length, y, p, consts, K[0]) != 0:
            return USER_ERROR
        counter[0] += 1
        for j in range(n):
            K[0, j] *= length
    for i in range(1, stages):
        for j in range(n):
            acc = 0.0
            for m in range(i):
                acc += A[i, m] * K[m, j]
            ytmp[j] = y[j] + h * acc
        if rhs(arc, t_a + (s + nodes[i] * h) * length, ytmp, p, consts, K[i]) != 0:
            return USER_ERROR
        counter[0] += 1
        for j in range(n):
            K[i, j] *= length
    for j in range(n):
        acc = 0.0
        for i in range(stages):
            acc += b[i] * K[i, j]
        value = y[j] + h * acc
        if not np.isfinite(value):
            return NONFINITE
        ynew[j] = value
    return OK


@njit(cache=True)
def integrate_on_grid(rhs, arc, t_a, length, y0, p, consts, grid, A, b, nodes, fsal, K, ytmp, y, counter):
    """Integrate from ``grid[0]`` to ``grid[-1]`` through every grid point.

    ``y0`` (n,) is the initial value; the end value is left in ``y`` (n,).
    Returns a code from :mod:`shooting.kernels.codes`.
    """
    n = y0.size
    stages = b.size
    for j in range(n):
        y[j] = y0[j]
    for step in range(grid.size - 1):
        s = grid[step]
        # ytmp doubles as the result buffer: rk_step has finished with its
        # stage workspace before it writes the new value.  The FSAL flag is
        # an expression, not a variable initialised to False: a literal
        # argument makes numba compile rk_step a second time.
        code = rk_step(rhs, arc, t_a, length, s, grid[step + 1] - s, y, p, consts,
                       A, b, nodes, K, fsal and step > 0, ytmp, ytmp, counter)
        if code != OK:
            return code
        for j in range(n):
            y[j] = ytmp[j]
        if fsal:
            for j in range(n):
                K[0, j] = K[stages - 1, j]
    return OK


@njit(cache=True)
def select_grid(rhs, arc, t_a, length, y0, p, consts, s0, s1, A, b, nodes, fsal, error, error_order,
                rtol, atol, K, ytmp, ynew, y, grid_out, start, counter):
    """Choose an adaptive step sequence from ``s0`` to ``s1`` by the embedded pair.

    Accepted step points (``s0`` first, ``s1`` last) are written to
    ``grid_out[start:]``.  The error of every component is controlled
    (``atol + rtol * max(|y|, |y_new|)``, RMS norm), with the standard
    controller ``h *= clip(0.9 err^(-1/(q+1)), 0.2, 5)``.

    Returns
    -------
    code : int
        ``OK`` or a failure code; ``MAX_STEPS`` when ``grid_out`` is full.
    count : int
        Number of grid points written.
    """
    n = y0.size
    stages = b.size
    capacity = grid_out.size
    for j in range(n):
        y[j] = y0[j]
    if start >= capacity:
        return MAX_STEPS, 0
    grid_out[start] = s0
    count = 1
    span = s1 - s0
    h = span / 8.0
    s = s0
    exponent = 1.0 / (error_order + 1.0)
    # Not initialised with the literal False: see integrate_on_grid.
    first_ready = count < 0
    while s1 - s > 1e-14 * span:
        if h < 1e-13 * span:
            return STEP_UNDERFLOW, count
        if s + h > s1:
            h = s1 - s
        code = rk_step(rhs, arc, t_a, length, s, h, y, p, consts, A, b, nodes, K,
                       first_ready, ytmp, ynew, counter)
        if code == USER_ERROR:
            return code, count
        err = 0.0
        finite = code == OK
        if finite:
            for j in range(n):
                est = 0.0
                for i in range(stages):
                    est += error[i] * K[i, j]
                scale = atol + rtol * max(abs(y[j]), abs(ynew[j]))
                ratio = h * est / scale
                err += ratio * ratio
            err = np.sqrt(err / n)
        if finite and err <= 1.0:
            s = s + h
            if s1 - s <= 1e-14 * span:
                s = s1
            for j in range(n):
                y[j] = ynew[j]
            if start + count >= capacity:
                return MAX_STEPS, count
            grid_out[start + count] = s
            count += 1
            factor = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** (-exponent)))
            h *= factor
            if fsal:
                # The last stage is f(s + h, y_new): reuse it as the next first stage.
                for j in range(n):
                    K[0, j] = K[stages - 1, j]
            first_ready = fsal
        else:
            # Rejected (or non-finite) trial: shrink and retry from the same
            # point, whose first stage K[0] is still valid.
            if finite:
                h *= max(0.2, 0.9 * err ** (-exponent))
            else:
                h *= 0.25
            first_ready = True
    grid_out[start + count - 1] = s1
    return OK, count


@njit(cache=True)
def dense_coefficients(K, P, h, Q):
    """Interpolation coefficients of one step: ``Q[:, j] = h sum_i K[i] P[i, j]``.

    With them ``y(s + theta h) = y0 + sum_j Q[:, j] theta^(j+1)``.
    """
    n = K.shape[1]
    for j in range(n):
        for d in range(P.shape[1]):
            acc = 0.0
            for i in range(K.shape[0]):
                acc += K[i, j] * P[i, d]
            Q[j, d] = h * acc
