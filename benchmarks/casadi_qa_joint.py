"""Case H (the DLR QA joint) as a CasADi + IPOPT user would transcribe it.

Direct multiple shooting: piecewise-constant command ``u = theta_dot_d`` on N
uniform intervals, RK4 with substeps of at most ``SUBSTEP`` (the PD motor
poles are near -500 and -1000 1/s), the saturated PD torque written with
``fmin``/``fmax`` as in the model, the deflection bound ``|theta - q| <= sigma``
at every node, IPOPT with ``tol = 1e-10``.  The model is written here from the
paper's equations (36)-(38), sharing no code with the package.
"""

from __future__ import annotations

import math
import time
from typing import Mapping

import numpy as np

#: Largest RK4 substep (s).
SUBSTEP = 2.5e-4


def solve_qa_joint_casadi(params: Mapping[str, float], N: int, u_start: np.ndarray | None = None):
    """Maximise ``qdot(tf)``; return ``(qdot, build s, IPOPT s, iterations, status)``.

    ``u_start`` (N,), optional, is IPOPT's starting command (default ``+umax``
    throughout: the trivial feasible motion is at rest, where the gradient of
    the saturated torque can vanish).
    """
    import casadi as ca

    started = time.perf_counter()
    M, B, KP, KD = (float(params[k]) for k in ("M", "B", "KP", "KD"))
    umax, tau_max, sigma, tf = (float(params[k]) for k in ("umax", "tau_max", "sigma", "tf"))
    h = tf / N
    substeps = max(1, math.ceil(h / SUBSTEP - 1e-9))
    hs = h / substeps
    x, u = ca.SX.sym("x", 5), ca.SX.sym("u")

    def f(s):
        theta_d, theta, thetadot, q, qdot = s[0], s[1], s[2], s[3], s[4]
        phi = theta - q
        tau_j = 40.0 * (ca.exp(15.0 * (phi - sigma)) - ca.exp(15.0 * (-phi - sigma)))
        tau_m = ca.fmin(ca.fmax(KD * (u - thetadot) + KP * (theta_d - theta), -tau_max), tau_max)
        return ca.vertcat(u, thetadot, (tau_m - tau_j) / B, qdot, tau_j / M)

    xe = x
    for _ in range(substeps):
        k1 = f(xe)
        k2 = f(xe + hs / 2 * k1)
        k3 = f(xe + hs / 2 * k2)
        k4 = f(xe + hs * k3)
        xe = xe + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("step", [x, u], [xe]).map(N)
    X = ca.MX.sym("X", 5, N + 1)
    U = ca.MX.sym("U", 1, N)
    g = ca.vertcat(ca.vec(X[:, 0]), ca.vec(step(X[:, :N], U) - X[:, 1:]),
                   ca.vec(X[1, 1:] - X[3, 1:]))
    lbg = np.concatenate([np.zeros(5 * (N + 1)), np.full(N, -sigma)])
    ubg = np.concatenate([np.zeros(5 * (N + 1)), np.full(N, sigma)])
    nlp = {"x": ca.vertcat(ca.vec(X), ca.vec(U)), "f": -X[4, N], "g": g}
    solver = ca.nlpsol("qa_dms", "ipopt", nlp, {
        "print_time": False,
        "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-10, "max_iter": 1000}})
    lbx = np.concatenate([np.full(5 * (N + 1), -np.inf), np.full(N, -umax)])
    ubx = np.concatenate([np.full(5 * (N + 1), np.inf), np.full(N, umax)])
    u0 = np.full(N, umax) if u_start is None else np.asarray(u_start, float)
    built = time.perf_counter()
    out = solver(x0=np.concatenate([np.zeros(5 * (N + 1)), u0]), lbx=lbx, ubx=ubx,
                 lbg=lbg, ubg=ubg)
    done = time.perf_counter()
    stats = solver.stats()
    qdot = -float(out["f"]) if stats["success"] else math.nan
    return qdot, built - started, done - built, stats["iter_count"], stats["return_status"]
