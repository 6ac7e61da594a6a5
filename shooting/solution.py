"""Dense piecewise-polynomial solution returned by a converged solve."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .kernels.dense import polynomial_values


@dataclass(frozen=True)
class DenseSolution:
    """Continuous extension of the Runge–Kutta steps of every segment.

    Over step ``j`` with start ``t_start[j]`` and length ``t_step[j]`` the
    solution is ``y_start[j] + sum_d Q[j, :, d] theta^(d+1)`` with
    ``theta = (t - t_start[j]) / t_step[j]``.

    Attributes
    ----------
    t_start, t_step : ndarray, shape (n_steps,)
    y_start : ndarray, shape (n_steps, n_states)
    Q : ndarray, shape (n_steps, n_states, 4)
    times : ndarray, shape (n_arcs + 1,)
        Arc boundaries; at an interior boundary ``sol(t)`` returns the right
        limit (``side="left"`` gives the left one).
    """

    t_start: npt.NDArray[np.float64]
    t_step: npt.NDArray[np.float64]
    y_start: npt.NDArray[np.float64]
    Q: npt.NDArray[np.float64]
    times: npt.NDArray[np.float64]

    def _locate(self, t: npt.NDArray[np.float64], side: str):
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        t0, tf = self.times[0], self.times[-1]
        slack = 1e-12 * max(1.0, abs(tf - t0))
        if not np.all((t >= t0 - slack) & (t <= tf + slack)):
            raise ValueError(f"t must lie in [t0, tf] = [{t0}, {tf}] (no extrapolation)")
        search = "left" if side == "left" else "right"
        step = np.searchsorted(self.t_start, t, side=search) - 1
        step = np.clip(step, 0, self.t_start.size - 1)
        theta = (t - self.t_start[step]) / self.t_step[step]
        return step, theta

    def __call__(self, t: npt.ArrayLike, side: str = "right") -> npt.NDArray[np.float64]:
        """Evaluate the solution.

        Parameters
        ----------
        t : float or array_like, shape (m,)
            Times in ``[t0, tf]``.
        side : {"right", "left"}
            Which limit to return at an arc boundary.

        Returns
        -------
        ndarray, shape (n_states,) for scalar ``t``, else (n_states, m)
            Like :func:`scipy.integrate.solve_bvp`'s ``sol``.
        """
        return self._evaluate(t, side, 0)

    def derivative(self, t: npt.ArrayLike, side: str = "right") -> npt.NDArray[np.float64]:
        """Time derivative of the interpolant, same shapes as :meth:`__call__`."""
        return self._evaluate(t, side, 1)

    def _evaluate(self, t: npt.ArrayLike, side: str, order: int) -> npt.NDArray[np.float64]:
        t_arr = np.atleast_1d(np.asarray(t, dtype=np.float64))
        step, theta = self._locate(t_arr, side)
        values = np.empty((t_arr.size, self.y_start.shape[1]))
        polynomial_values(step, theta, self.y_start, self.Q, values, order)
        if order == 1:
            values /= self.t_step[step][:, None]
        return values[0] if np.ndim(t) == 0 else values.T
