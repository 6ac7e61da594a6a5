"""Homotopy (continuation) drivers built on :func:`shooting.solve`.

* :func:`natural_continuation` steps a scalar parameter of a *family* of
  problems, warm-starting every solve from the previous solution, halving the
  step on failure (the first step included) and growing it after successes.
  The family callback may change anything, including the arc structure.
* :func:`arclength_continuation` follows a solution branch of one problem
  through a constant ``c[index]`` by pseudo-arclength steps, which pass
  turning points where natural continuation must fail.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from .kernels.codes import OK
from .layout import Layout
from .method import MultipleShooting
from .newton import kernel_status
from .problem import MPBVP, Guess
from .progress import Progress
from .result import SolveResult, Status
from .solver import arc_step_limit, build_result, converge, solve
from .system import ShootingSystem

#: ``family(value, previous)`` returns the problem at ``value``; ``previous``
#: is the last converged result (None for the first solve), to warm-start from.
Family = Callable[[float, "SolveResult | None"], MPBVP]
#: ``callback(value, result)`` after every accepted step; return False to stop.
Callback = Callable[[float, SolveResult], "bool | None"]


@dataclass(frozen=True)
class ContinuationResult:
    """Accepted steps of a continuation run.

    Attributes
    ----------
    success : bool
        True when the run reached its end point (or step count).
    message : str
        Why the run ended.
    values : ndarray, shape (n_accepted,)
        Continuation parameter at each accepted step.
    results : list of SolveResult
        The converged solution at each value.
    halvings : int
        Number of step-size reductions.
    """

    success: bool
    message: str
    values: npt.NDArray[np.float64]
    results: list[SolveResult] = field(repr=False)
    halvings: int = 0

    @property
    def last(self) -> SolveResult | None:
        """The last converged solution, if any."""
        return self.results[-1] if self.results else None


def natural_continuation(family: Family, start: float, stop: float, first_step: float,
                         method: MultipleShooting | None = None, *,
                         initial: SolveResult | None = None, min_step: float | None = None,
                         max_step: float | None = None, growth: float = 1.5,
                         callback: Callback | None = None,
                         progress: bool = False) -> ContinuationResult:
    """Natural-parameter continuation from ``start`` to ``stop``.

    Parameters
    ----------
    family : callable
        ``family(value, previous) -> MPBVP`` (see :data:`Family`).
    start, stop : float
        Parameter range; ``start`` is solved first (warm-started from
        ``initial`` when given).
    first_step : float
        Magnitude of the first step (its sign is taken from ``stop - start``).
    method : MultipleShooting, optional
        Solver options for every step.
    min_step, max_step : float, optional
        Bounds on the step magnitude; defaults ``1e-6 |first_step|`` and
        ``|stop - start|``.
    growth : float
        Step growth factor after a successful step.
    callback : callable, optional
        Called after each accepted step; returning False stops the run.
    progress : bool
        Show a progress line on stderr.
    """
    if not (np.isfinite(start) and np.isfinite(stop) and np.isfinite(first_step)
            and first_step != 0):
        raise ValueError("start, stop and first_step must be finite, first_step non-zero")
    direction = 1.0 if stop >= start else -1.0
    step = abs(first_step)
    min_step = 1e-6 * step if min_step is None else min_step
    max_step = abs(stop - start) if max_step is None else max_step
    bar = Progress(None, "continuation", progress)
    values: list[float] = []
    results: list[SolveResult] = []
    halvings = 0
    value, previous = start, initial
    target = start
    while True:
        result = solve(family(target, previous), method)
        bar.update(result.success, f"value={target:.6g}")
        if result.success:
            value, previous = target, result
            values.append(value)
            results.append(result)
            if callback is not None and callback(value, result) is False:
                message = f"stopped by the callback at {value:.10g}"
                break
            if value == stop:
                message = f"reached {stop:.10g} in {len(values)} steps"
                break
            step = min(step * growth, max_step) if len(values) > 1 else step
        elif not results:
            message = f"the start point {start:.10g} did not converge: {result.message}"
            break
        else:
            halvings += 1
            step /= 2.0
            if step < min_step:
                message = (f"step fell below {min_step:g} at {value:.10g} "
                           f"(last failure: {result.message})")
                break
        target = value + direction * step
        if (stop - target) * direction <= 0:
            target = stop
    bar.close()
    return ContinuationResult(success=bool(values) and values[-1] == stop, message=message,
                              values=np.array(values), results=results, halvings=halvings)


class _ArclengthSystem:
    """Shooting system augmented by the constant ``c[index]`` and the
    pseudo-arclength condition ``tangent . (w - w_pred) = 0``."""

    def __init__(self, base: ShootingSystem, index: int) -> None:
        self.base, self.index = base, index
        self.w_pred = np.zeros(base.layout.n_z + 1)
        self.tangent = np.zeros(base.layout.n_z + 1)

    @property
    def adaptive(self) -> bool:
        return self.base.adaptive

    def refresh_grid(self, w: npt.NDArray[np.float64]) -> int:
        self.base.constants[self.index] = w[-1]
        return self.base.refresh_grid(w[:-1])

    def residual(self, w: npt.NDArray[np.float64]) -> tuple[int, npt.NDArray[np.float64]]:
        self.base.constants[self.index] = w[-1]
        code, F = self.base.residual(w[:-1])
        return code, np.append(F, self.tangent @ (w - self.w_pred))

    def parameter_derivative(self, w: npt.NDArray[np.float64], F: npt.NDArray[np.float64]
                             ) -> tuple[int, npt.NDArray[np.float64]]:
        """dF/dc[index] by a forward difference on the frozen grid."""
        delta = 1.4901161193847656e-08 * max(1.0, abs(w[-1]))
        self.base.constants[self.index] = w[-1] + delta
        code, F_plus = self.base.residual(w[:-1])
        self.base.constants[self.index] = w[-1]
        return code, (F_plus - F) / delta

    def jacobian(self, w: npt.NDArray[np.float64]):
        self.base.constants[self.index] = w[-1]
        code, F, J = self.base.jacobian(w[:-1])
        if code != OK:
            return code, np.append(F, 0.0), None
        code, F_c = self.parameter_derivative(w, F)
        if code != OK:
            return code, np.append(F, 0.0), None
        J_aug = sp.bmat([[J, sp.csc_matrix(F_c[:, None])],
                         [sp.csc_matrix(self.tangent[None, :-1]), sp.csc_matrix([[self.tangent[-1]]])]],
                        format="csc")
        return OK, np.append(F, self.tangent @ (w - self.w_pred)), J_aug


def arclength_continuation(problem: MPBVP, index: int, step: float, n_steps: int,
                           method: MultipleShooting | None = None, *,
                           bounds: tuple[float, float] = (-np.inf, np.inf),
                           min_step: float | None = None, max_step: float | None = None,
                           callback: Callback | None = None,
                           progress: bool = False) -> ContinuationResult:
    """Pseudo-arclength continuation in the constant ``problem.constants[index]``.

    The branch is parametrised by arclength in ``(z, c[index])``; the first
    tangent comes from the linearised system and points towards increasing
    ``c[index]`` when ``step > 0``.  Each step predicts along the tangent
    and corrects with the damped Newton method on the system augmented by
    the arclength condition; a failed corrector halves the step.

    Parameters
    ----------
    problem : MPBVP
        Problem at the start value (its guess is solved first).
    index : int
        Which constant to continue in.
    step : float
        Initial arclength step (sign gives the direction).
    n_steps : int
        Number of accepted steps to take.
    method : MultipleShooting, optional
    bounds : (float, float)
        Stop when ``c[index]`` leaves this interval.
    min_step, max_step : float, optional
        Bounds on the step magnitude (defaults ``1e-6 |step|`` and ``8 |step|``).
    callback, progress
        As in :func:`natural_continuation`.
    """
    if not 0 <= index < problem.constants.size:
        raise ValueError(f"index must address problem.constants (size "
                         f"{problem.constants.size}), got {index}")
    method = method or MultipleShooting()
    first = solve(problem, method)
    if not first.success:
        return ContinuationResult(False, f"the start point did not converge: {first.message}",
                                  np.zeros(0), [])
    layout = Layout.build(problem, first.segments_per_arc)
    base = ShootingSystem(problem, layout, method.integrator)
    system = _ArclengthSystem(base, index)
    limit_z = arc_step_limit(layout)

    def step_limit(w, dw):
        return limit_z(w[:-1], dw[:-1])

    w = np.append(layout.pack(Guess.from_result(first)), problem.constants[index])
    # Initial tangent: J dz + F_c dc = 0 with dc = 1.
    base.refresh_grid(w[:-1])
    code, F, J = base.jacobian(w[:-1])
    code_c, F_c = system.parameter_derivative(w, F) if code == OK else (code, None)
    if code != OK or code_c != OK:
        return ContinuationResult(False, f"tangent: {kernel_status(code or code_c).name}",
                                  np.array([w[-1]]), [first])
    tangent = np.append(-sp.linalg.spsolve(sp.csc_matrix(J), F_c), 1.0)
    tangent *= np.sign(step) / np.linalg.norm(tangent)
    ds = abs(step)
    min_step = 1e-6 * ds if min_step is None else min_step
    max_step = 8 * ds if max_step is None else max_step
    values, results, halvings = [float(w[-1])], [first], 0
    bar = Progress(n_steps, "arclength", progress)
    message = f"took {n_steps} steps"
    while len(values) <= n_steps:
        started = time.perf_counter()
        system.tangent = tangent
        system.w_pred = w + ds * tangent
        outcome = converge(system, system.w_pred.copy(), method.newton, step_limit,
                           method.verbose)
        bar.update(outcome.status == Status.CONVERGED, f"c={outcome.z[-1]:.6g}")
        if outcome.status != Status.CONVERGED:
            halvings += 1
            ds /= 2.0
            if ds < min_step:
                message = f"step fell below {min_step:g}: {outcome.message}"
                break
            continue
        w_new = outcome.z
        secant = w_new - w
        tangent = secant / np.linalg.norm(secant)
        w = w_new
        base.constants[index] = w[-1]
        outcome.z, outcome.F = w[:-1], outcome.F[:-1]
        result = build_result(base, outcome, started)
        values.append(float(w[-1]))
        results.append(result)
        if callback is not None and callback(float(w[-1]), result) is False:
            message = f"stopped by the callback at {w[-1]:.10g}"
            break
        if not bounds[0] <= w[-1] <= bounds[1]:
            message = f"left the bounds {bounds} at {w[-1]:.10g}"
            break
        ds = min(1.5 * ds, max_step)
    bar.close()
    # As for natural continuation: success means the run went as far as it
    # was asked (all steps, or out of the bounds), not stopped early.
    return ContinuationResult(success=len(values) > n_steps or "bounds" in message,
                              message=message, values=np.array(values), results=results,
                              halvings=halvings)


def with_constants(problem: MPBVP, constants: npt.ArrayLike,
                   previous: SolveResult | None = None) -> MPBVP:
    """``problem`` with new constants, warm-started from ``previous`` if given."""
    guess = problem.guess if previous is None else Guess.from_result(previous)
    return replace(problem, constants=np.asarray(constants, dtype=np.float64), guess=guess)
