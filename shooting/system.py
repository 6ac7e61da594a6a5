"""The discretised shooting system: residual, Jacobian, grids, dense output.

:class:`ShootingSystem` owns the arrays the compiled kernels work on and turns
their integer codes into Python values; it is the only place that calls the
kernels of :mod:`shooting.kernels.assemble`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from .kernels import assemble
from .kernels.codes import OK
from .layout import Layout
from .linear_arcs import AffineArcPropagator
from .method import AdaptiveRK, ExactLinear, Integrator
from .problem import MPBVP
from .signatures import BOUNDARY_SIGNATURE, INTERIOR_SIGNATURE, RHS_SIGNATURE, first_class
from .solution import DenseSolution


class ShootingSystem:
    """Residual map ``F(z)`` of an MPBVP under a layout and an integrator.

    Parameters
    ----------
    problem : MPBVP
    layout : Layout
    integrator : FixedStepRK, AdaptiveRK or ExactLinear
    """

    def __init__(self, problem: MPBVP, layout: Layout, integrator: Integrator) -> None:
        self.problem = problem
        self.layout = layout
        self._rhs = first_class(problem.rhs, RHS_SIGNATURE)
        self._boundary = first_class(problem.boundary, BOUNDARY_SIGNATURE)
        self._interior = first_class(problem.interior, INTERIOR_SIGNATURE)
        self.integrator = integrator
        #: Problem constants passed to the kernels; continuation changes them in place.
        self.constants = problem.constants.copy()
        self.counter = np.zeros(1, dtype=np.int64)
        self._nnz = layout.nnz_bound()
        self.exact = None
        if isinstance(integrator, ExactLinear):
            # No Runge-Kutta tableau or step grid: every evaluation goes
            # through the exact propagator.
            self.exact = AffineArcPropagator(problem, layout, self.constants, self.counter)
            return
        tab = integrator.butcher
        self._tableau = (np.ascontiguousarray(tab.A), tab.b, tab.c, bool(tab.fsal))
        self._error = tab.error
        self._error_order = int(tab.error_order)
        self._dense = np.ascontiguousarray(tab.dense)
        self.grid, self.grid_offsets = self._uniform_grid(getattr(integrator, "steps", 1))

    @property
    def adaptive(self) -> bool:
        """Whether the step sequence is chosen by error control."""
        return isinstance(self.integrator, AdaptiveRK)

    def _uniform_grid(self, steps: int) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
        lay = self.layout
        fractions = np.arange(steps + 1) / steps
        grid = (lay.seg_s0[:, None] + (lay.seg_s1 - lay.seg_s0)[:, None] * fractions).ravel()
        offsets = np.arange(lay.n_segments + 1, dtype=np.int64) * (steps + 1)
        return grid, offsets

    def _common(self, z: npt.NDArray[np.float64]) -> tuple:
        lay = self.layout
        return (self._rhs, self._boundary, self._interior, z,
                lay.n_states, lay.n_parameters, lay.p_col, lay.seg_arc, lay.time_col,
                lay.fixed_times, self.grid, self.grid_offsets, lay.point_row, lay.point_size,
                self.constants, *self._tableau)

    def _exact(self, z, F, with_jac, rows, cols, vals) -> tuple[int, int]:
        """Residual (and COO Jacobian) by exact propagation of affine arcs."""
        lay = self.layout
        code, y_end, S = self.exact.propagate(z, with_jac)
        if code != OK:
            return code, 0
        code, nnz = assemble.assemble_segments(
            self._boundary, self._interior, z, lay.n_states, lay.n_parameters,
            lay.p_col, lay.seg_arc, lay.time_col, lay.fixed_times, lay.point_row,
            lay.point_size, self.constants, y_end, S, F, with_jac, rows, cols, vals)
        return int(code), int(nnz)

    def residual(self, z: npt.NDArray[np.float64]) -> tuple[int, npt.NDArray[np.float64]]:
        """Kernel code and residual ``F(z)`` (n_z,) on the current frozen grid."""
        F = np.empty(self.layout.n_z)
        if self.exact is not None:
            empty_i = np.empty(0, dtype=np.int64)
            code, _ = self._exact(z, F, False, empty_i, empty_i, np.empty(0))
        else:
            empty_i = np.empty(0, dtype=np.int64)
            code, _ = assemble.evaluate(*self._common(z), F, False, empty_i, empty_i,
                                        np.empty(0), self.counter)
            code = int(code)
        if code != OK:
            F.fill(np.nan)  # partly written: never report it as a residual
        return code, F

    def jacobian(self, z: npt.NDArray[np.float64]
                 ) -> tuple[int, npt.NDArray[np.float64], sp.csc_matrix | None]:
        """Kernel code, residual and sparse Jacobian (n_z, n_z) at ``z``."""
        n_z = self.layout.n_z
        F = np.empty(n_z)
        rows = np.empty(self._nnz, dtype=np.int64)
        cols = np.empty(self._nnz, dtype=np.int64)
        vals = np.empty(self._nnz)
        if self.exact is not None:
            code, nnz = self._exact(z, F, True, rows, cols, vals)
        else:
            code, nnz = assemble.evaluate(*self._common(z), F, True, rows, cols, vals,
                                          self.counter)
        if code != OK:
            F.fill(np.nan)
            return int(code), F, None
        J = sp.csc_matrix((vals[:nnz], (rows[:nnz], cols[:nnz])), shape=(n_z, n_z))
        return OK, F, J

    def refresh_grid(self, z: npt.NDArray[np.float64]) -> int:
        """Choose new adaptive step sequences from the node values in ``z``.

        Does nothing for a fixed-step integrator or exact propagation.
        Returns a kernel code; on failure the previous grid is kept.
        """
        if not self.adaptive:
            return OK
        options = self.integrator
        lay = self.layout
        tab = self._tableau
        grid = np.empty(options.max_steps + lay.n_segments)
        offsets = np.empty(lay.n_segments + 1, dtype=np.int64)
        code = assemble.select_grids(
            self._rhs, z, lay.n_states, lay.n_parameters, lay.p_col, lay.seg_arc,
            lay.time_col, lay.fixed_times, lay.seg_s0, lay.seg_s1, self.constants,
            tab[0], tab[1], tab[2], tab[3], self._error, self._error_order,
            float(options.rtol), float(options.atol), grid, offsets,
            self.counter)
        if code == OK:
            self.grid = grid[:offsets[-1]].copy()
            self.grid_offsets = offsets
        return int(code)

    def dense_solution(self, z: npt.NDArray[np.float64]) -> tuple[int, DenseSolution | None]:
        """Dense output of the trajectory encoded in ``z`` on the current grid."""
        if self.exact is not None:
            return self.exact.dense(z, self.integrator.dense_step)
        lay = self.layout
        n_steps = self.grid.size - lay.n_segments
        t_start = np.empty(n_steps)
        t_step = np.empty(n_steps)
        y_start = np.empty((n_steps, lay.n_states))
        Q = np.empty((n_steps, lay.n_states, self._dense.shape[1]))
        code = assemble.record_dense(
            self._rhs, z, lay.n_states, lay.n_parameters, lay.p_col, lay.seg_arc,
            lay.time_col, lay.fixed_times, self.grid, self.grid_offsets, self.constants,
            *self._tableau, self._dense, t_start, t_step, y_start, Q, self.counter)
        if code != OK:
            return int(code), None
        return OK, DenseSolution(t_start, t_step, y_start, Q, lay.times(z))
