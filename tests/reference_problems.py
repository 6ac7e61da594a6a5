"""The published reference problems of ../shared/benchmarks.md, sections 1–4,
posed as MPBVPs.  Used by the tests and the benchmark script."""

from __future__ import annotations

import numpy as np

import shooting as sh

# ---------------------------------------------------------------------------
# 1. Double integrator, minimum time.  State (x1, x2, l1, l2), H = 1 + l1 x2 + l2 u,
#    u = -sign(l2): arc 0 has u = +1, arc 1 has u = -1.


@sh.rhs_kernel
def min_time_rhs(arc, t, y, p, c, out):
    u = 1.0 if arc == 0 else -1.0
    out[0] = y[1]
    out[1] = u
    out[2] = 0.0
    out[3] = -y[2]
    return 0


@sh.boundary_kernel
def min_time_boundary(times, ya, yb, p, c, out):
    out[0] = ya[0] + 1.0
    out[1] = ya[1]
    out[2] = yb[0]
    out[3] = yb[1]
    out[4] = 1.0 + yb[2] * yb[1] - yb[3]  # H(tf) = 0 (free final time), u = -1
    return 0


@sh.interior_kernel
def min_time_interior(k, times, yl, yr, p, c, out):
    for j in range(4):
        out[j] = yr[j] - yl[j]
    out[4] = yl[3]  # switching function l2 vanishes
    return 0


def min_time_problem(switch_guess: float = 0.7, tf_guess: float = 2.6) -> sh.MPBVP:
    return sh.MPBVP(
        rhs=min_time_rhs, boundary=min_time_boundary, interior=min_time_interior,
        n_states=4, n_arcs=2, n_boundary=5, interior_sizes=(5,), t0=0.0, tf=tf_guess,
        free_final_time=True,
        guess=sh.Guess(times=[0.0, switch_guess, tf_guess],
                       y=lambda t, arc: np.array([-1.0 + 0.5 * t, 0.5, 1.0, 1.0 - t])))


# ---------------------------------------------------------------------------
# 2. Double integrator, minimum energy.  u = -l2.


@sh.rhs_kernel
def min_energy_rhs(arc, t, y, p, c, out):
    out[0] = y[1]
    out[1] = -y[3]
    out[2] = 0.0
    out[3] = -y[2]
    return 0


@sh.boundary_kernel
def min_energy_boundary(times, ya, yb, p, c, out):
    out[0] = ya[0] + 1.0
    out[1] = ya[1]
    out[2] = yb[0]
    out[3] = yb[1]
    return 0


def min_energy_problem() -> sh.MPBVP:
    return sh.MPBVP(rhs=min_energy_rhs, boundary=min_energy_boundary, n_states=4, n_arcs=1,
                    n_boundary=4, t0=0.0, tf=1.0,
                    guess=sh.Guess(times=[0.0, 1.0], y=lambda t, arc: np.zeros(4)))


# ---------------------------------------------------------------------------
# 3. Bryson–Denham.  State (x, v, lx, lv) plus the running cost J' = u^2 / 2 as
#    a fifth state, u = -lv on free arcs and u = 0 on the boundary arc x = l.
#    Constants c = [l].


@sh.rhs_kernel
def bryson_rhs(arc, t, y, p, c, out):
    # In the three-arc (boundary-arc) problem, arc 1 is the boundary arc.
    on_boundary = c[1] > 0.5 and arc == 1
    u = 0.0 if on_boundary else -y[3]
    out[0] = y[1]
    out[1] = u
    out[2] = 0.0
    out[3] = 0.0 if on_boundary else -y[2]
    out[4] = 0.5 * u * u
    return 0


@sh.boundary_kernel
def bryson_boundary(times, ya, yb, p, c, out):
    out[0] = ya[0]
    out[1] = ya[1] - 1.0
    out[2] = ya[4]
    out[3] = yb[0]
    out[4] = yb[1] + 1.0
    return 0


@sh.interior_kernel
def bryson_touch_interior(k, times, yl, yr, p, c, out):
    # Touch point: S = x - l = 0 and S' = v = 0; states continuous;
    # lx(t+) = lx(t-) - nu (minimisation, nu = p[0] >= 0); lv continuous.
    out[0] = yl[0] - c[0]
    out[1] = yl[1]
    out[2] = yr[0] - yl[0]
    out[3] = yr[1] - yl[1]
    out[4] = yr[2] - yl[2] + p[0]
    out[5] = yr[3] - yl[3]
    out[6] = yr[4] - yl[4]
    return 0


@sh.interior_kernel
def bryson_arc_interior(k, times, yl, yr, p, c, out):
    # Boundary arc [t1, t2] of the order-2 constraint (u = 0 on it).  Entry:
    # tangency x = l, v = 0, the control continuous, u(t1-) = -lv(t1-) = 0
    # (Bryson & Ho 3.11), states continuous.  The adjoints jump at the
    # junctions and do not act on the boundary arc, whose dynamics ignore
    # them: they are pinned to zero there.  Exit: states continuous and the
    # control continuous, lv(t2+) = 0; lx(t2+) is left to the final arc.
    if k == 1:
        out[0] = yl[0] - c[0]
        out[1] = yl[1]
        out[2] = yl[3]
        out[3] = yr[0] - yl[0]
        out[4] = yr[1] - yl[1]
        out[5] = yr[4] - yl[4]
        out[6] = yr[2]
        out[7] = yr[3]
    else:
        out[0] = yr[0] - yl[0]
        out[1] = yr[1] - yl[1]
        out[2] = yr[4] - yl[4]
        out[3] = yr[3]
    return 0


def bryson_touch_problem(limit: float) -> sh.MPBVP:
    """Touch point at the unknown tau, jump nu as unknown parameter."""
    def guess(t, arc):
        return np.array([t - t * t, 1 - 2 * t, 2.0, 2 - 2 * 2 * t, 0.0])
    return sh.MPBVP(
        rhs=bryson_rhs, boundary=bryson_boundary, interior=bryson_touch_interior,
        n_states=5, n_arcs=2, n_boundary=5, interior_sizes=(7,), t0=0.0, tf=1.0,
        n_parameters=1, constants=np.array([limit, 0.0]),
        guess=sh.Guess(times=[0.0, 0.45, 1.0], y=guess, parameters=[1.0]))


def bryson_arc_problem(limit: float) -> sh.MPBVP:
    """Boundary arc with unknown entry and exit times."""
    def guess(t, arc):
        return np.array([min(t - t * t, limit), 1 - 2 * t, 2.0, 2 - 4 * t, 0.0])
    return sh.MPBVP(
        rhs=bryson_rhs, boundary=bryson_boundary, interior=bryson_arc_interior,
        n_states=5, n_arcs=3, n_boundary=5, interior_sizes=(8, 4), t0=0.0, tf=1.0,
        constants=np.array([limit, 1.0]),
        guess=sh.Guess(times=[0.0, 0.3, 0.7, 1.0], y=guess))


# ---------------------------------------------------------------------------
# 4. Troesch: y'' = lam sinh(lam y), y(0) = 0, y(1) = 1.  Constants c = [lam].


@sh.rhs_kernel
def troesch_rhs(arc, t, y, p, c, out):
    out[0] = y[1]
    out[1] = c[0] * np.sinh(c[0] * y[0])
    return 0


@sh.boundary_kernel
def troesch_boundary(times, ya, yb, p, c, out):
    out[0] = ya[0]
    out[1] = yb[0] - 1.0
    return 0


def troesch_problem(lam: float) -> sh.MPBVP:
    """Guess: the solution of the linearisation y'' = lam^2 y."""
    def guess(t, arc):
        return np.array([np.sinh(lam * t), lam * np.cosh(lam * t)]) / np.sinh(lam)
    return sh.MPBVP(rhs=troesch_rhs, boundary=troesch_boundary, n_states=2, n_arcs=1,
                    n_boundary=2, t0=0.0, tf=1.0, constants=np.array([lam]),
                    guess=sh.Guess(times=[0.0, 1.0], y=guess))
