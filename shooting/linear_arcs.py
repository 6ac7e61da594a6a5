"""Exact propagation of affine, autonomous arcs (:class:`shooting.ExactLinear`).

On arc ``k`` the right-hand side is ``f(y) = A_k y + c_k``; both are read off
the compiled ``rhs`` by probing (``c_k = f(0)``, ``A_k e_j = f(e_j) - f(0)``),
which is exact for an affine ``f`` up to rounding.  Every segment of arc ``k``
has the same duration ``h_k = L_k / m_k``, so one matrix exponential of the
augmented matrix ``[[A_k, c_k], [0, 0]] h_k`` (balanced first, see
:func:`expm_balanced`) propagates all of them:
``y_end = Phi y0 + psi`` with ``Phi = exp(A_k h_k)``.  Sensitivities are exact
too: ``d y_end / d y0 = Phi``, ``d y_end / d t_right = f(y_end) / m_k =
-d y_end / d t_left``; those with respect to parameters (which may enter
``A_k`` and ``c_k``) are forward differences of the exact map.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .kernels.codes import NONFINITE, NONPOSITIVE_ARC, OK, USER_ERROR
from .kernels.expm import balancing_scale, expm_small
from .kernels.dense import exact_dense_arc
from .kernels.linalg import matrix_powers as powers_kernel
from .layout import Layout
from .problem import MPBVP
from .solution import DenseSolution

_SQRT_EPS = 1.4901161193847656e-08


def balancing(M: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Diagonal scaling ``d`` with ``diag(d)^-1 M diag(d)`` balanced (rows and
    columns of similar norm).  Shooting matrices mix entries of 1 and 1e6; the
    exponential of the balanced matrix needs far fewer squarings and is
    accurate to rounding (checked in the tests against 50-digit arithmetic)."""
    scale = np.empty(M.shape[0])
    balancing_scale(np.ascontiguousarray(M, dtype=np.float64), scale)
    return scale


def expm_balanced(M: npt.NDArray[np.float64],
                  scale: npt.NDArray[np.float64] | None = None) -> npt.NDArray[np.float64]:
    """``exp(M)`` of a small dense matrix, computed on the balanced matrix.

    Parameters
    ----------
    M : ndarray, shape (m, m)
    scale : ndarray, shape (m,), optional
        Balancing of a matrix with the same pattern (e.g. ``M / h``), reused
        to avoid recomputing it.
    """
    d = balancing(M) if scale is None else scale
    balanced = np.ascontiguousarray(M * (d[None, :] / d[:, None]))
    out = np.empty_like(balanced)
    expm_small(balanced, out)
    return out * (d[:, None] / d[None, :])


def matrix_powers(E: npt.NDArray[np.float64], count: int) -> npt.NDArray[np.float64]:
    """``[I, E, E^2, ..., E^count]``, shape (count + 1, m, m): the states after
    0 .. count equal steps of an exactly propagated affine arc."""
    powers = np.empty((count + 1,) + E.shape)
    powers_kernel(np.ascontiguousarray(E, dtype=np.float64), powers)
    return powers


def _close(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], rtol: float,
           atol: float) -> bool:
    """``np.allclose(a, b, rtol, atol)`` for finite vectors, without its overhead
    (it runs for every arc of every solve)."""
    return bool(np.all(np.abs(a - b) <= atol + rtol * np.abs(b)))


class AffineArcPropagator:
    """Segment end values and sensitivities of an MPBVP with affine arcs."""

    def __init__(self, problem: MPBVP, layout: Layout, constants: npt.NDArray[np.float64],
                 counter: npt.NDArray[np.int64]) -> None:
        self.problem, self.layout, self.constants, self.counter = problem, layout, constants, counter
        self._out = np.empty(problem.n_states)
        # (A_k, c_k) depend on the arc, the parameters and the constants only.
        self._cache: dict[tuple[int, bytes, bytes], tuple] = {}
        # Arcs whose (A_k, c_k) do not involve the parameters (e.g. when the
        # parameters are jump multipliers): their matrices survive a Newton
        # step that changes the parameters.
        self._parameter_free: dict[int, bool] = {}

    def _f(self, arc: int, t: float, y: npt.NDArray[np.float64],
           p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64] | None:
        self.counter[0] += 1
        if self.problem.rhs(arc, t, y, p, self.constants, self._out) != 0:
            return None
        return self._out.copy()

    def arc_matrices(self, arc: int, t: float, p: npt.NDArray[np.float64]):
        """``(A_k, c_k)`` of ``arc`` probed at time ``t``, or None on a user error.

        Autonomy is checked once (:meth:`check_affine`), so later calls reuse
        the matrices of the same arc, parameters and constants.
        """
        # Unclassified arcs look up the parameter-free key: only classified
        # arcs have entries, so this cannot hit a wrong one.
        key = self._key(arc, p)
        if key in self._cache:
            return self._cache[key]
        matrices = self._probe(arc, t, p)
        if matrices is None:
            return None
        if p.size and arc not in self._parameter_free:
            free = self._is_parameter_free(arc, t, p, matrices)
            if free is None:
                return None
            self._parameter_free[arc] = free
            key = self._key(arc, p)
        self._cache[key] = matrices
        return matrices

    def _key(self, arc: int, p: npt.NDArray[np.float64]) -> tuple[int, bytes, bytes]:
        free = self._parameter_free.get(arc, True)
        return arc, b"" if free else p.tobytes(), self.constants.tobytes()

    def _is_parameter_free(self, arc: int, t: float, p: npt.NDArray[np.float64],
                           matrices: tuple) -> bool | None:
        """Whether ``(A, c)`` of ``arc`` (``matrices``, probed at ``p``) are
        bitwise the same at two distant parameter vectors (all entries moved by
        about their size, in opposite directions); None on a user error."""
        A, c, _ = matrices
        probes = [self._probe(arc, t, q) for q in (p + 0.5 * (1.0 + np.abs(p)),
                                                   p - 0.7 * (1.0 + np.abs(p)))]
        if any(probe is None for probe in probes):
            return None
        return all(np.array_equal(A, B) and np.array_equal(c, d) for B, d, _ in probes)

    def _probe(self, arc: int, t: float, p: npt.NDArray[np.float64]):
        """``(A, c, scale)``: the affine map and the balancing of ``[[A, c], [0, 0]]``."""
        n = self.problem.n_states
        c = self._f(arc, t, np.zeros(n), p)
        if c is None:
            return None
        A = np.empty((n, n))
        basis = np.zeros(n)
        for j in range(n):
            basis[j] = 1.0
            column = self._f(arc, t, basis, p)
            basis[j] = 0.0
            if column is None:
                return None
            A[:, j] = column - c
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = A
        aug[:n, n] = c
        return A, c, balancing(aug)

    def check_affine(self, z: npt.NDArray[np.float64], tol: float) -> str | None:
        """Why the arcs are not affine and autonomous at ``z``, or None.

        Per arc: the probe ``(A, c)`` at the arc's start, then ``f`` at a
        random state and at zero, at both ends of the arc: ``f(t, y) = A y +
        c`` must hold at both (a time-dependent ``A`` or ``c`` would show at
        the end).
        """
        lay = self.layout
        times = lay.times(z)
        p = lay.parameters(z).copy()
        rng = np.random.default_rng(0)
        zero = np.zeros(lay.n_states)
        for arc in range(times.size - 1):
            probe = self.arc_matrices(arc, times[arc], p)
            if probe is None:
                return f"rhs returned an error code on arc {arc}"
            A, c, _ = probe
            y = rng.standard_normal(lay.n_states) * (1.0 + np.abs(lay.node_values(z)).max())
            expected = A @ y + c
            atol = tol * max(1.0, np.abs(expected).max())
            f_start = self._f(arc, times[arc], y, p)
            if f_start is None or not _close(f_start, expected, tol, atol):
                return f"the rhs of arc {arc} is not affine in y: ExactLinear needs y' = A y + c"
            f_end = self._f(arc, times[arc + 1], y, p)
            c_end = self._f(arc, times[arc + 1], zero, p)
            if (f_end is None or c_end is None
                    or not _close(f_end, expected, tol, atol)
                    or not _close(c_end, c, tol, atol)):
                return f"the rhs of arc {arc} depends on time: ExactLinear needs autonomous arcs"
        return None

    def _propagate(self, z: npt.NDArray[np.float64], p: npt.NDArray[np.float64],
                   y_end: npt.NDArray[np.float64], S: npt.NDArray[np.float64] | None) -> int:
        lay = self.layout
        n = lay.n_states
        times = lay.times(z)
        if np.any(np.diff(times) <= 0):
            return NONPOSITIVE_ARC
        nodes = lay.node_values(z)
        first = 0
        for arc, m in enumerate(lay.segments_per_arc):
            matrices = self.arc_matrices(arc, times[arc], p)
            if matrices is None:
                return USER_ERROR
            A, c, scale = matrices
            h = (times[arc + 1] - times[arc]) / m
            aug = np.zeros((n + 1, n + 1))
            aug[:n, :n] = A * h
            aug[:n, n] = c * h
            E = expm_balanced(aug, scale)
            segs = slice(first, first + m)
            y_end[segs] = nodes[segs] @ E[:n, :n].T + E[:n, n]
            if S is not None:
                S[segs, :, :n] = E[:n, :n]
                rate = (y_end[segs] @ A.T + c) / m
                S[segs, :, n] = -rate
                S[segs, :, n + 1] = rate
            first += m
        return OK if np.all(np.isfinite(y_end)) else NONFINITE

    def propagate(self, z: npt.NDArray[np.float64], with_sens: bool):
        """Return ``(code, y_end (n_seg, n), S (n_seg, n, n + 2 + n_p))``."""
        lay = self.layout
        n, n_p = lay.n_states, lay.n_parameters
        y_end = np.empty((lay.n_segments, n))
        S = np.empty((lay.n_segments, n, n + 2 + n_p)) if with_sens else None
        p = lay.parameters(z).copy()
        code = self._propagate(z, p, y_end, S)
        if code != OK or not with_sens:
            return code, y_end, np.empty((lay.n_segments, n, 0)) if S is None else S
        if all(self._parameter_free.get(arc, False) for arc in range(len(lay.segments_per_arc))):
            S[:, :, n + 2:] = 0.0          # no arc sees the parameters
            return OK, y_end, S
        shifted = np.empty_like(y_end)
        for j in range(n_p):
            delta = _SQRT_EPS * max(1.0, abs(p[j]))
            p_plus = p.copy()
            p_plus[j] += delta
            code = self._propagate(z, p_plus, shifted, None)
            if code != OK:
                return code, y_end, S
            S[:, :, n + 2 + j] = (shifted - y_end) / delta
        return OK, y_end, S

    def dense(self, z: npt.NDArray[np.float64], dense_step: float
              ) -> tuple[int, DenseSolution | None]:
        """Exact dense output: quintic Hermite interpolation between exact values.

        Every segment is split into ``q`` equal substeps with
        ``rho(A_k) * substep <= dense_step``; values come from the exact
        one-substep map, first and second derivatives from ``f = A y + c``
        and ``f' = A f``.  The interpolation error per substep is about
        ``(rho h)^6 / 46080`` of the fastest mode (5e-9 for 0.25).
        """
        lay = self.layout
        n = lay.n_states
        times = lay.times(z)
        if np.any(np.diff(times) <= 0):
            return NONPOSITIVE_ARC, None
        p = lay.parameters(z).copy()
        nodes = lay.node_values(z)
        plan = []                      # (arc, first segment, m, A, c, E, q, h_seg) per arc
        first = 0
        for arc, m in enumerate(lay.segments_per_arc):
            matrices = self.arc_matrices(arc, times[arc], p)
            if matrices is None:
                return USER_ERROR, None
            A, c, scale = matrices
            h_seg = (times[arc + 1] - times[arc]) / m
            rho = float(np.max(np.abs(np.linalg.eigvals(A)))) if n else 0.0
            q = max(1, int(np.ceil(rho * h_seg / dense_step)))
            aug = np.zeros((n + 1, n + 1))
            aug[:n, :n] = A * (h_seg / q)
            aug[:n, n] = c * (h_seg / q)
            plan.append((arc, first, m, A, c, expm_balanced(aug, scale), q, h_seg))
            first += m
        n_steps = sum(m * q for _, _, m, _, _, _, q, _ in plan)
        t_start, t_step = np.empty(n_steps), np.empty(n_steps)
        y_start, Q = np.empty((n_steps, n)), np.empty((n_steps, n, 5))
        row = 0
        for arc, first, m, A, c, E, q, h_seg in plan:
            code = exact_dense_arc(np.ascontiguousarray(nodes[first:first + m]), E,
                                   np.ascontiguousarray(A), c, q, float(times[arc]), h_seg,
                                   t_start, t_step, y_start, Q, row)
            if code != OK:
                return int(code), None
            row += m * q
        return OK, DenseSolution(t_start, t_step, y_start, Q, times)
