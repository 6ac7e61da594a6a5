"""Residual and Jacobian of the multiple-shooting system.

Unknowns ``z`` (see :class:`shooting.layout.Layout`): the node values of every
shooting segment, then the unknown arc-boundary times (interior switching
times, and the final time when it is free), then the unknown parameters.

Residual rows: continuity ``y(segment end) - y(next node)`` inside each arc,
the user's interior conditions at each switching point in the left and right
limits, and the user's boundary conditions.  The Jacobian is returned in
coordinate (COO) form; its block structure is fixed by the layout.

Sensitivities of a segment's end value with respect to its node value, the two
times bounding its arc and the parameters are obtained by internal numerical
differentiation: every perturbed trajectory is integrated on the same frozen
grid as the nominal one.  Derivatives of the boundary and interior kernels are
forward differences of those (cheap, low-dimensional) functions.
"""

import numpy as np

from .._jit import njit, types
from ..signatures import BOUNDARY_TYPE, INTERIOR_TYPE, RHS_TYPE
from .codes import NONFINITE, NONPOSITIVE_ARC, OK, USER_ERROR
from .integrate import dense_coefficients, integrate_on_grid, rk_step, select_grid
from .linalg import matmul

_SQRT_EPS = 1.4901161193847656e-08

_i8 = types.int64
_f8 = types.float64
_vi = types.int64[::1]
_vf = types.float64[::1]
_mf = types.float64[:, ::1]
_tf = types.float64[:, :, ::1]


@njit(cache=True)
def arc_times(z, time_col, fixed_times, times):
    """Fill ``times`` (n_arcs + 1,) from ``z``; return ``NONPOSITIVE_ARC`` if unordered."""
    for k in range(times.size):
        times[k] = z[time_col[k]] if time_col[k] >= 0 else fixed_times[k]
    for k in range(times.size - 1):
        if not times[k + 1] > times[k]:
            return NONPOSITIVE_ARC
    return OK


@njit(cache=True)
def _times_and_parameters(z, time_col, fixed_times, p_col, n_p):
    """(code, arc boundaries (n_arcs + 1,), parameters (n_p,)) encoded in ``z``."""
    times = np.empty(time_col.size)
    code = arc_times(z, time_col, fixed_times, times)
    return code, times, z[p_col:p_col + n_p].copy()


@njit(cache=True)
def _workspace(stages, n):
    """Stage matrix (stages, n) and three state vectors (n,) for one RK step."""
    return np.empty((stages, n)), np.empty(n), np.empty(n), np.empty(n)


@njit(cache=True)
def _perturbation(value):
    return _SQRT_EPS * max(1.0, abs(value))


@njit(cache=True)
def propagate_segment(rhs, seg, z, times, n, seg_arc, grid, grid_offsets, p, consts,
                      A, b, nodes, fsal, K, ytmp, y0, y_end, S, with_sens, counter):
    """End value of segment ``seg`` and, with ``with_sens``, its sensitivities.

    ``S`` (n, n + 2 + n_p) receives d y_end / d [node value, t_left, t_right, p],
    each column a forward difference on the same grid.  Column ``-1`` is the
    nominal trajectory.  One call site of :func:`integrate_on_grid` for all
    of them keeps the compiled code (and its compile time) small.
    """
    arc = seg_arc[seg]
    g = grid[grid_offsets[seg]:grid_offsets[seg + 1]]
    node = z[seg * n:(seg + 1) * n]
    n_p = p.size
    pp = p.copy()
    pert = np.empty(n)
    last = n + 2 + n_p if with_sens else 0
    for col in range(-1, last):
        for j in range(n):
            y0[j] = node[j]
        t_a = times[arc]
        length = times[arc + 1] - t_a
        delta = 0.0
        if col >= 0 and col < n:
            delta = _perturbation(node[col])
            y0[col] += delta
        elif col == n:
            # Moving the left end shifts the start and shortens the arc.
            delta = _perturbation(times[arc])
            t_a += delta
            length -= delta
        elif col == n + 1:
            # Moving the right end only lengthens the arc.
            delta = _perturbation(times[arc + 1])
            length += delta
        elif col > n + 1:
            delta = _perturbation(p[col - n - 2])
            pp[col - n - 2] = p[col - n - 2] + delta
        out = y_end if col < 0 else pert
        code = integrate_on_grid(rhs, arc, t_a, length, y0, pp, consts, g, A, b, nodes, fsal,
                                 K, ytmp, out, counter)
        if col > n + 1:
            pp[col - n - 2] = p[col - n - 2]
        if code != OK:
            return code
        if col >= 0:
            for j in range(n):
                S[j, col] = (pert[j] - y_end[j]) / delta
    return OK


@njit(cache=True)
def _propagate_all(rhs, z, n, n_p, p_col, seg_arc, time_col, fixed_times, grid, grid_offsets,
                   consts, A, b, nodes, fsal, times, y_end, S, with_sens, counter):
    """Propagate every segment; fill ``times``, ``y_end`` (n_seg, n) and ``S``."""
    code = arc_times(z, time_col, fixed_times, times)
    if code != OK:
        return code
    p = z[p_col:p_col + n_p].copy()
    stages = b.size
    K = np.empty((stages, n))
    ytmp = np.empty(n)
    y0 = np.empty(n)
    for seg in range(seg_arc.size):
        code = propagate_segment(rhs, seg, z, times, n, seg_arc, grid, grid_offsets, p, consts,
                                 A, b, nodes, fsal, K, ytmp, y0, y_end[seg], S[seg],
                                 with_sens, counter)
        if code != OK:
            return code
    return OK


@njit(cache=True)
def segment_columns(seg, n, n_p, p_col, seg_arc, time_col, out):
    """Columns of z that a segment's sensitivity matrix S (n, n + 2 + n_p) maps to.

    Fixed times get -1 (skipped when scattering).
    """
    for j in range(n):
        out[j] = seg * n + j
    out[n] = time_col[seg_arc[seg]]
    out[n + 1] = time_col[seg_arc[seg] + 1]
    for j in range(n_p):
        out[n + 2 + j] = p_col + j


@njit(cache=True)
def scatter(block, row0, columns, rows, cols, vals, nnz):
    """Append the non-zero entries of ``block`` (r, m) at rows ``row0 ..`` and
    z-columns ``columns`` (m,) to the COO arrays; return the new count."""
    for r in range(block.shape[0]):
        for c in range(block.shape[1]):
            col = columns[c]
            if col >= 0 and block[r, c] != 0.0:
                rows[nnz] = row0 + r
                cols[nnz] = col
                vals[nnz] = block[r, c]
                nnz += 1
    return nnz


@njit(cache=True)
def _point_residual(bc, interior, k, times, a, b, p, consts, out):
    """Boundary residual (k = 0: a = y(t0), b = y(tf)) or interior residual k
    (a = y(tau_k-), b = y(tau_k+))."""
    if k == 0:
        code = bc(times, a, b, p, consts, out)
    else:
        code = interior(k, times, a, b, p, consts, out)
    if code != 0:
        return USER_ERROR
    for r in range(out.size):
        if not np.isfinite(out[r]):
            return NONFINITE
    return OK


@njit(cache=True)
def _difference(bc, interior, k, times, args, p, consts, out, pert, delta, J, column):
    """Write column ``column`` of ``J`` from the residual at the perturbed point."""
    code = _point_residual(bc, interior, k, times, args[0], args[1], p, consts, pert)
    if code != OK:
        return code
    for r in range(out.size):
        J[r, column] = (pert[r] - out[r]) / delta
    return OK


@njit(cache=True)
def _local_jacobian(bc, interior, k, times, args, p, consts, out, J):
    """Forward differences of a point residual with respect to its arguments.

    ``args`` (2, n) holds (a, b); ``J`` (size, n_times + 2 n + n_p) receives
    the derivatives with respect to [times, a, b, p] in that order.  Each
    argument is perturbed in place and restored.
    """
    n_times = times.size
    n = args.shape[1]
    pert = np.empty(out.size)
    for t_index in range(n_times):
        saved = times[t_index]
        delta = _perturbation(saved)
        times[t_index] = saved + delta
        code = _difference(bc, interior, k, times, args, p, consts, out, pert, delta, J, t_index)
        times[t_index] = saved
        if code != OK:
            return code
    for which in range(2):
        for j in range(n):
            saved = args[which, j]
            delta = _perturbation(saved)
            args[which, j] = saved + delta
            code = _difference(bc, interior, k, times, args, p, consts, out, pert, delta, J,
                               n_times + which * n + j)
            args[which, j] = saved
            if code != OK:
                return code
    for j in range(p.size):
        saved = p[j]
        delta = _perturbation(saved)
        p[j] = saved + delta
        code = _difference(bc, interior, k, times, args, p, consts, out, pert, delta, J,
                           n_times + 2 * n + j)
        p[j] = saved
        if code != OK:
            return code
    return OK


@njit(cache=True)
def _assemble_rows(bc, interior, z, n, n_p, p_col, seg_arc, time_col, times, point_row,
                   point_size, consts, y_end, S, F, with_jac, rows, cols, vals):
    """Residual rows (and COO Jacobian) from propagated segment end values.

    ``y_end`` (n_seg, n) and, with ``with_jac``, ``S`` (n_seg, n, n + 2 + n_p)
    come from any propagator.  Returns (code, nnz).
    """
    n_seg = seg_arc.size
    n_arcs = time_col.size - 1
    m = n + 2 + n_p
    p = z[p_col:p_col + n_p].copy()
    nnz = 0
    columns = np.empty(m, dtype=np.int64)
    # Continuity inside arcs: rows seg * n .. (seg + 1) * n for every segment
    # that is followed by another segment of the same arc.
    row = 0
    for seg in range(n_seg - 1):
        if seg_arc[seg + 1] != seg_arc[seg]:
            continue
        for j in range(n):
            F[row + j] = y_end[seg, j] - z[(seg + 1) * n + j]
        if with_jac:
            segment_columns(seg, n, n_p, p_col, seg_arc, time_col, columns)
            nnz = scatter(S[seg], row, columns, rows, cols, vals, nnz)
            for j in range(n):                      # d/d(next node) = -I
                rows[nnz] = row + j
                cols[nnz] = (seg + 1) * n + j
                vals[nnz] = -1.0
                nnz += 1
        row += n
    # Boundary (point 0) and interior points 1 .. n_arcs - 1.
    args = np.empty((2, n))
    local_columns = np.empty(n_arcs + 1 + 2 * n + n_p, dtype=np.int64)
    for k in range(n_arcs):
        size = point_size[k]
        row0 = point_row[k]
        if k == 0:
            prop_seg = n_seg - 1
            node_seg = 0
            prop_slot = 1
        else:
            node_seg = 0
            while seg_arc[node_seg] != k:
                node_seg += 1
            prop_seg = node_seg - 1
            prop_slot = 0
        node_slot = 1 - prop_slot
        for j in range(n):
            args[prop_slot, j] = y_end[prop_seg, j]
            args[node_slot, j] = z[node_seg * n + j]
        out = F[row0:row0 + size]
        code = _point_residual(bc, interior, k, times, args[0], args[1], p, consts, out)
        if code != OK:
            return code, nnz
        if not with_jac:
            continue
        J = np.empty((size, local_columns.size))
        code = _local_jacobian(bc, interior, k, times, args, p, consts, out, J)
        if code != OK:
            return code, nnz
        # Explicit dependence on times, the node argument and the parameters.
        for t_index in range(n_arcs + 1):
            local_columns[t_index] = time_col[t_index]
        for j in range(n):
            local_columns[n_arcs + 1 + prop_slot * n + j] = -1
            local_columns[n_arcs + 1 + node_slot * n + j] = node_seg * n + j
        for j in range(n_p):
            local_columns[n_arcs + 1 + 2 * n + j] = p_col + j
        nnz = scatter(J, row0, local_columns, rows, cols, vals, nnz)
        # Dependence through the propagated argument: chain with S.
        first = n_arcs + 1 + prop_slot * n
        chained = matmul(J[:, first:first + n], S[prop_seg])
        segment_columns(prop_seg, n, n_p, p_col, seg_arc, time_col, columns)
        nnz = scatter(chained, row0, columns, rows, cols, vals, nnz)
    return OK, nnz


@njit(types.UniTuple(types.int64, 2)(RHS_TYPE, BOUNDARY_TYPE, INTERIOR_TYPE, _vf, _i8, _i8, _i8,
                                     _vi, _vi, _vf, _vf, _vi, _vi, _vi, _vf, _mf, _vf, _vf,
                                     types.boolean, _vf, types.boolean, _vi, _vi, _vf, _vi),
      cache=True)
def evaluate(rhs, bc, interior, z, n, n_p, p_col, seg_arc, time_col, fixed_times, grid,
             grid_offsets, point_row, point_size, consts, A, b, nodes, fsal, F, with_jac,
             rows, cols, vals, counter):
    """Residual ``F(z)`` (n_z,) of the shooting system on a frozen grid and,
    with ``with_jac``, its Jacobian in COO form (``rows``, ``cols``, ``vals``,
    at least :meth:`shooting.layout.Layout.nnz_bound` entries; empty arrays
    otherwise).  One kernel for both keeps the compile time down.

    Returns ``(code, nnz)``; ``counter[0]`` is incremented by the number of
    right-hand-side evaluations.
    """
    n_seg = seg_arc.size
    n_arcs = time_col.size - 1
    m = n + 2 + n_p
    times = np.empty(n_arcs + 1)
    y_end = np.empty((n_seg, n))
    S = np.empty((n_seg, n, m)) if with_jac else np.empty((n_seg, n, 0))
    code = _propagate_all(rhs, z, n, n_p, p_col, seg_arc, time_col, fixed_times, grid,
                          grid_offsets, consts, A, b, nodes, fsal, times, y_end, S,
                          with_jac, counter)
    if code != OK:
        return code, 0
    return _assemble_rows(bc, interior, z, n, n_p, p_col, seg_arc, time_col, times,
                          point_row, point_size, consts, y_end, S, F, with_jac,
                          rows, cols, vals)


@njit(types.int64(RHS_TYPE, _vf, _i8, _i8, _i8, _vi, _vi, _vf, _vf, _vf, _vf, _mf, _vf, _vf,
                  types.boolean, _vf, _i8, _f8, _f8, _vf, _vi, _vi),
      cache=True)
def select_grids(rhs, z, n, n_p, p_col, seg_arc, time_col, fixed_times, seg_s0, seg_s1,
                 consts, A, b, nodes, fsal, error, error_order, rtol, atol,
                 grid_out, grid_offsets, counter):
    """Adaptive step sequences of all segments, started from the node values in ``z``.

    Writes the points of segment ``i`` to ``grid_out[grid_offsets[i]:grid_offsets[i + 1]]``
    (``grid_offsets`` has shape (n_seg + 1,)).  Returns a code; ``MAX_STEPS``
    when ``grid_out`` is too small.
    """
    code, times, p = _times_and_parameters(z, time_col, fixed_times, p_col, n_p)
    if code != OK:
        return code
    K, y, ynew, ytmp = _workspace(b.size, n)
    grid_offsets[0] = 0
    for seg in range(seg_arc.size):
        arc = seg_arc[seg]
        t_a = times[arc]
        code, count = select_grid(rhs, arc, t_a, times[arc + 1] - t_a, z[seg * n:(seg + 1) * n],
                                  p, consts, seg_s0[seg], seg_s1[seg], A, b, nodes, fsal, error,
                                  error_order, rtol, atol, K, ytmp, ynew, y, grid_out,
                                  grid_offsets[seg], counter)
        if code != OK:
            return code
        grid_offsets[seg + 1] = grid_offsets[seg] + count
    return OK


@njit(types.int64(RHS_TYPE, _vf, _i8, _i8, _i8, _vi, _vi, _vf, _vf, _vi, _vf, _mf, _vf, _vf,
                  types.boolean, _mf, _vf, _vf, _mf, _tf, _vi),
      cache=True)
def record_dense(rhs, z, n, n_p, p_col, seg_arc, time_col, fixed_times, grid, grid_offsets,
                 consts, A, b, nodes, fsal, P, t_start, t_step, y_start, Q, counter):
    """Dense output of the whole trajectory, step by step, in physical time.

    For step ``j`` (all segments in order, ``grid.size - n_seg`` steps) writes
    its start time ``t_start[j]``, length ``t_step[j]``, start value
    ``y_start[j]`` (n,) and interpolation coefficients ``Q[j]`` (n, 4):
    ``y(t_start + theta t_step) = y_start + sum_d Q[j, :, d] theta^(d+1)``.
    """
    code, times, p = _times_and_parameters(z, time_col, fixed_times, p_col, n_p)
    if code != OK:
        return code
    K, y, ynew, ytmp = _workspace(b.size, n)
    step = 0
    for seg in range(seg_arc.size):
        arc = seg_arc[seg]
        t_a = times[arc]
        length = times[arc + 1] - t_a
        for j in range(n):
            y[j] = z[seg * n + j]
        for g in range(grid_offsets[seg], grid_offsets[seg + 1] - 1):
            h = grid[g + 1] - grid[g]
            code = rk_step(rhs, arc, t_a, length, grid[g], h, y, p, consts, A, b, nodes, K,
                           fsal and g > grid_offsets[seg], ytmp, ynew, counter)
            if code != OK:
                return code
            t_start[step] = t_a + grid[g] * length
            t_step[step] = h * length
            # Element loops, not slice assignments: numba's broadcasting
            # setitem costs seconds of compile time (its error paths format strings).
            for j in range(n):
                y_start[step, j] = y[j]
            dense_coefficients(K, P, h, Q[step])
            for j in range(n):
                y[j] = ynew[j]
            if fsal:                    # reuse the last stage as the next first one
                for j in range(n):
                    K[0, j] = K[b.size - 1, j]
            step += 1
    return OK


@njit(types.UniTuple(types.int64, 2)(BOUNDARY_TYPE, INTERIOR_TYPE, _vf, _i8, _i8, _i8, _vi, _vi,
                                     _vf, _vi, _vi, _vf, _mf, _tf, _vf, types.boolean, _vi, _vi,
                                     _vf),
      cache=True)
def assemble_segments(bc, interior, z, n, n_p, p_col, seg_arc, time_col, fixed_times,
                      point_row, point_size, consts, y_end, S, F, with_jac, rows, cols, vals):
    """Residual and Jacobian from segment end values computed outside the kernels.

    Used by propagators that do not integrate (exact propagation of affine
    arcs).  ``S`` must have shape (n_seg, n, n + 2 + n_p) when ``with_jac``.
    Returns ``(code, nnz)``.
    """
    times = np.empty(time_col.size)
    code = arc_times(z, time_col, fixed_times, times)
    if code != OK:
        return code, 0
    return _assemble_rows(bc, interior, z, n, n_p, p_col, seg_arc, time_col, times,
                          point_row, point_size, consts, y_end, S, F, with_jac,
                          rows, cols, vals)
