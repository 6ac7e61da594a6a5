"""Butcher tableaux of the explicit Runge–Kutta methods used by the kernels.

Each tableau carries its continuous extension (dense output) as a matrix ``P``
of shape ``(stages, 4)``: over a step ``[t0, t0 + h]`` with stage derivatives
``K_i`` the interpolant is ``y(t0 + theta h) = y0 + h sum_i K_i (P_i . [theta,
theta^2, theta^3, theta^4])``.  The consistency of every tableau (row sums,
order conditions up to order 4, dense output reproducing the step at theta = 1)
is checked when this module is imported, so a typo in a coefficient can never
reach a kernel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class ButcherTableau:
    """An explicit Runge–Kutta method.

    Attributes
    ----------
    name : str
        Short name used in options and reports.
    order : int
        Classical order of the propagating formula ``b``.
    A : ndarray, shape (s, s)
        Strictly lower-triangular stage coefficients.
    b : ndarray, shape (s,)
        Weights of the propagating formula.
    c : ndarray, shape (s,)
        Stage nodes.
    error : ndarray, shape (s,)
        Weights ``b - b_hat`` of the embedded error estimate; zeros when the
        method has no embedded pair (then it cannot choose its own steps).
    error_order : int
        Order of the embedded formula (0 without a pair); the step-size
        controller uses exponent ``1 / (error_order + 1)``.
    fsal : bool
        First-same-as-last: the last stage equals f at the new point, so it is
        reused as the first stage of the next step.
    dense : ndarray, shape (s, 4)
        Continuous-extension coefficients ``P`` (see module docstring).
    """

    name: str
    order: int
    A: npt.NDArray[np.float64]
    b: npt.NDArray[np.float64]
    c: npt.NDArray[np.float64]
    error: npt.NDArray[np.float64]
    error_order: int
    fsal: bool
    dense: npt.NDArray[np.float64]

    @property
    def stages(self) -> int:
        """Number of stages ``s``."""
        return self.b.size

    @property
    def adaptive(self) -> bool:
        """True when the tableau has an embedded error estimate."""
        return self.error_order > 0


def _check_tableau(tab: ButcherTableau) -> None:
    """Raise ``AssertionError`` when ``tab`` violates a consistency condition."""
    A, b, c = tab.A, tab.b, tab.c
    tol = 1e-14
    if np.any(np.triu(A) != 0.0):
        raise AssertionError(f"{tab.name}: A is not strictly lower triangular")
    if not np.allclose(A.sum(axis=1), c, atol=tol, rtol=0):
        raise AssertionError(f"{tab.name}: row sums of A differ from c")
    # Order conditions up to order min(order, 4).
    conditions = [
        (1, b.sum(), 1.0),
        (2, b @ c, 1 / 2),
        (3, b @ c**2, 1 / 3),
        (3, b @ (A @ c), 1 / 6),
        (4, b @ c**3, 1 / 4),
        (4, (b * c) @ (A @ c), 1 / 8),
        (4, b @ (A @ c**2), 1 / 12),
        (4, b @ (A @ (A @ c)), 1 / 24),
    ]
    for order, value, exact in conditions:
        if order <= tab.order and abs(value - exact) > tol:
            raise AssertionError(f"{tab.name}: order-{order} condition fails ({value} != {exact})")
    if tab.adaptive and abs(tab.error.sum()) > tol:
        raise AssertionError(f"{tab.name}: embedded weights do not sum to 1")
    if not np.allclose(tab.dense.sum(axis=1), b, atol=1e-14, rtol=0):
        raise AssertionError(f"{tab.name}: dense output does not reproduce the step at theta = 1")
    if tab.fsal and not (np.allclose(A[-1], b, atol=tol, rtol=0) and c[-1] == 1.0):
        raise AssertionError(f"{tab.name}: FSAL requires the last row of A to equal b")


def _tableau(**fields) -> ButcherTableau:
    arrays = {key: np.ascontiguousarray(value, dtype=np.float64)
              for key, value in fields.items() if key in ("A", "b", "c", "error", "dense")}
    tab = ButcherTableau(**{**fields, **arrays})
    _check_tableau(tab)
    return tab


#: Classical fourth-order Runge–Kutta method with its third-order
#: continuous extension.  Fixed steps only.
RK4 = _tableau(
    name="rk4",
    order=4,
    A=[[0, 0, 0, 0], [1 / 2, 0, 0, 0], [0, 1 / 2, 0, 0], [0, 0, 1, 0]],
    b=[1 / 6, 1 / 3, 1 / 3, 1 / 6],
    c=[0, 1 / 2, 1 / 2, 1],
    error=[0, 0, 0, 0],
    error_order=0,
    fsal=False,
    dense=[[1, -3 / 2, 2 / 3, 0], [0, 1, -2 / 3, 0], [0, 1, -2 / 3, 0], [0, -1 / 2, 2 / 3, 0]],
)

_DP_B = [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0]
_DP_B_HAT = [5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40]

#: Dormand–Prince 5(4) pair with local extrapolation, FSAL, and Shampine's
#: fourth-order continuous extension (Dormand & Prince 1980; Shampine 1986).
DOPRI5 = _tableau(
    name="dopri5",
    order=5,
    A=[
        [0, 0, 0, 0, 0, 0, 0],
        [1 / 5, 0, 0, 0, 0, 0, 0],
        [3 / 40, 9 / 40, 0, 0, 0, 0, 0],
        [44 / 45, -56 / 15, 32 / 9, 0, 0, 0, 0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0, 0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0, 0],
        _DP_B,
    ],
    b=_DP_B,
    c=[0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1],
    error=np.subtract(_DP_B, _DP_B_HAT),
    error_order=4,
    fsal=True,
    dense=[
        [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0, 0, 0, 0],
        [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
        [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ],
)

TABLEAUS: dict[str, ButcherTableau] = {tab.name: tab for tab in (RK4, DOPRI5)}
