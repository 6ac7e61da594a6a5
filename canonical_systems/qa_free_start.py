"""Case H, method (b) with a free first stretch (docs/qa_joint.md, 3.6).

The strong maximum principle leaves, before a first contact of the
deflection bound at ``t1``, only vanishing adjoints (docs/qa_joint.md, 3.5):
any admissible command that brings the joint from rest to the contact state
``x(t1)`` is then optimal, and what follows is fixed by the contact state and
the jump ``lam(t1+) = mu1 (e2 - e4)``.  The MPBVP therefore replaces the
stretch before ``t1`` by the kernels' ``FREE_START`` arc (``y' = 0``: the
contact state is an unknown, the adjoints are zero; boundary conditions
``lam(0) = 0``, ``q(0) = 0``, ``lam1..3(tf) = 0``, ``lam5(tf) = 1``), followed
by the contact and the arcs after it.

:func:`solve_free_start` finds the start by a small direct search (the
paper's Nelder-Mead, here over the contact state ``theta_d - theta``,
``thetadot`` at ``phi = sigma``, ``phi' = 0``, the contact time and one switch
``-umax -> +umax`` after it), reads the arc structure off the simulated
motion after the contact, solves the MPBVP, checks the maximum principle on
every arc after ``t1`` and repairs the structure where it fails.  That the
contact state is reachable from rest within the bound is a separate
certificate (:func:`canonical_systems.switching_time_optimization.steer_to_contact`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

import shooting as sh

from .parameters import validate_parameters
from .qa_joint import (ADJOINT_NAMES, STATE_NAMES, MaximumPrincipleCheck, QAStructure,
                       adjoint_guess, check_maximum_principle, pack_constants,
                       repair_structure, shooting_method, simulate_command,
                       structure_from_simulation)
from .qa_joint_kernels import (CONTACT_LOWER, CONTACT_UPPER, FREE_START, qa_boundary,
                               qa_interior, qa_rhs)
from .switching_time_optimization import penalty

#: Nelder-Mead starts: contact speed ``thetadot(t1)`` [rad/s], contact time
#: ``t1`` as a fraction of ``tf``, PD error ``theta_d - theta`` at ``t1`` [rad]
#: (chosen at the defaults; at 105 and 130 deg/s neither these nor speeds
#: scaled with ``umax`` lead to an extremal, docs/qa_joint.md 3.6).
START_SPEEDS = (0.4, 0.6, 0.8)
START_TIMES = (0.62, 0.67, 0.72)
START_ERRORS = (0.002, 0.004)
#: RK4 steps of the search and of the polish [s] (as method (a)).
SEARCH_DT, POLISH_DT = 2e-4, 2e-5
#: Structure repairs after the first extremal.
MAX_REPAIRS = 3
#: Largest first-order worth [rad/s] of the intervals on which the command
#: fails to maximise ``H`` (:func:`.qa_joint.check_maximum_principle`,
#: ``worth_tol``): 3e-6 of ``qdot(tf)``, ten times below the gap between
#: methods (a) and (b) on the same structure and 1e4 below the gain over (a).
WORTH_TOL = 1e-5


@dataclass(frozen=True)
class ContactStart:
    """The direct search's contact state and command after it.

    Attributes
    ----------
    t1 : float
        Contact time [s].
    x1 : ndarray, shape (5,)
        Contact state (``q = 0``, ``phi = sigma``, ``qdot = thetadot``).
    switch : float
        Switch ``-umax -> +umax`` after the contact [s].
    objective : float
        ``qdot(tf)`` of the simulated motion after ``t1`` [rad/s].
    evaluations : int
        Simulations of the search.
    """

    t1: float
    x1: npt.NDArray[np.float64]
    switch: float
    objective: float
    evaluations: int


@dataclass(frozen=True)
class FreeStartSolution:
    """Outcome of :func:`solve_free_start`.

    Attributes
    ----------
    result : shooting.SolveResult
        The last extremal (``STRUCTURE_VIOLATED`` when it fails the check).
    structure : QAStructure
        Arc 0 is ``FREE_START``.
    check : MaximumPrincipleCheck or None
        On every arc after the first contact.
    start : ContactStart
    repairs : list of str
        Structure changes, in order.
    wall_time : float
        Seconds.
    """

    result: sh.SolveResult
    structure: QAStructure
    check: MaximumPrincipleCheck | None
    start: ContactStart
    repairs: list[str]
    wall_time: float

    @property
    def contact_time(self) -> float:
        """``t1`` [s]."""
        return float(self.result.times[1])

    @property
    def contact_state(self) -> npt.NDArray[np.float64]:
        """``x(t1)``, shape (5,)."""
        return self.result.node_values[0, :5].copy()


def contact_state(sigma: float, error: float, speed: float) -> npt.NDArray[np.float64]:
    """``x`` at a contact of ``phi <= sigma`` with ``phi' = 0``, ``q = 0``, shape (5,)."""
    return np.array([sigma + error, sigma, speed, 0.0, speed])


def optimize_contact(params: Mapping[str, Any]) -> ContactStart:
    """Nelder-Mead over ``(theta_d - theta, thetadot, t1, switch)`` from a contact.

    Maximises the simulated ``qdot(tf)`` of ``u = -umax`` on ``[t1, switch]``
    and ``+umax`` after it, from the contact state, minus the exact penalty of
    method (a) for a deflection excess after ``t1``; best of the starts
    ``START_SPEEDS x START_TIMES x START_ERRORS`` at ``SEARCH_DT``, polished at
    ``POLISH_DT``.
    """
    tf, sigma = float(params["tf"]), float(params["sigma"])
    count = [0]

    def cost(z: npt.NDArray[np.float64], dt: float) -> float:
        error, speed, t1, switch = z
        if not 0.0 < t1 < switch < tf:
            return 1e3
        count[0] += 1
        sim = simulate_command(params, [t1, switch, tf], [-1.0, 1.0], dt=dt, adjust=False,
                               x0=contact_state(sigma, error, speed))
        return -sim.final_speed + penalty(sim.violation)

    options = {"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000, "maxfev": 4000}
    best = None
    for speed in START_SPEEDS:
        for fraction in START_TIMES:
            for error in START_ERRORS:
                t1 = fraction * tf
                run = minimize(cost, [error, speed, t1, t1 + 0.003], args=(SEARCH_DT,),
                               method="Nelder-Mead", options=options)
                if best is None or run.fun < best.fun:
                    best = run
    polish = minimize(cost, best.x, args=(POLISH_DT,), method="Nelder-Mead", options=options)
    error, speed, t1, switch = polish.x
    return ContactStart(t1=float(t1), x1=contact_state(sigma, error, speed),
                        switch=float(switch), objective=-float(polish.fun),
                        evaluations=count[0])


def _problem(params: Mapping[str, Any], structure: QAStructure, times: npt.ArrayLike,
             guess, mu: npt.ArrayLike) -> sh.MPBVP:
    return sh.MPBVP(rhs=qa_rhs, boundary=qa_boundary, interior=qa_interior, n_states=10,
                    n_arcs=structure.n_arcs, n_boundary=10,
                    interior_sizes=structure.interior_sizes(), t0=0.0,
                    tf=float(params["tf"]), n_parameters=structure.n_multipliers,
                    constants=pack_constants(params, structure),
                    guess=sh.Guess(times=np.asarray(times, float), y=guess,
                                   parameters=np.asarray(mu, float)),
                    state_names=STATE_NAMES + ADJOINT_NAMES)


def _method(params: Mapping[str, Any], times: npt.ArrayLike) -> sh.MultipleShooting:
    """:func:`.qa_joint.shooting_method` with one segment on the (constant) free stretch."""
    base = shooting_method(params, times)
    return sh.MultipleShooting(nodes=(1,) + tuple(base.nodes[1:]), integrator=base.integrator,
                               newton=base.newton)


def first_problem(params: Mapping[str, Any], start: ContactStart
                  ) -> tuple[sh.MPBVP, QAStructure]:
    """The MPBVP of the structure read off the motion after the contact, with its guess.

    States from the simulation after ``t1`` (the contact state on the free
    stretch), adjoints by the final-value problem (:func:`.qa_joint.adjoint_guess`)
    with the multipliers of the later contacts chosen by least squares so that
    ``lam(t1+)`` is closest to ``mu1 (e2 - e4)`` (the jump from ``lam = 0``).
    """
    tf = float(params["tf"])
    post, bounds = structure_from_simulation(params, [start.t1, start.switch, tf], [-1, 1],
                                             x0=start.x1)
    structure = QAStructure((FREE_START,) + post.signs, (0,) + post.sats,
                            (CONTACT_UPPER,) + post.kinds)
    times = np.concatenate([[0.0], bounds])
    sim = simulate_command(params, [start.t1, start.switch, tf], [-1, 1], dt=1e-6,
                           adjust=False, x0=start.x1)
    later = post.n_contacts
    jump = np.array([0.0, 1.0, 0.0, -1.0, 0.0])

    def lam_after_contact(mu: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return adjoint_guess(params, structure, times, sim, np.concatenate([[0.0], mu]))[:, 0]

    base = lam_after_contact(np.zeros(later))
    columns = [-jump] + [lam_after_contact(np.eye(later)[j]) - base for j in range(later)]
    mu = np.linalg.lstsq(np.column_stack(columns), -base, rcond=None)[0]
    lam = adjoint_guess(params, structure, times, sim, np.concatenate([[0.0], mu[1:]]))
    y_after = np.vstack([sim.x, lam])
    y_free = np.concatenate([start.x1, np.zeros(5)])

    def guess(t: float, arc: int) -> npt.NDArray[np.float64]:
        if arc == 0:
            return y_free
        return np.array([np.interp(t, sim.t, row) for row in y_after])

    return _problem(params, structure, times, guess, mu), structure


def solve_free_start(params: Mapping[str, Any], start: ContactStart | None = None
                     ) -> FreeStartSolution:
    """Method (b) with a free first stretch: search, MPBVP, check, repairs.

    Parameters
    ----------
    params : mapping
        Case-H parameters (fixed preset).
    start : ContactStart, optional
        Skip the direct search (:func:`optimize_contact`).

    Returns
    -------
    FreeStartSolution
        ``result.status`` is ``STRUCTURE_VIOLATED`` (with the check's message)
        when no extremal passed :func:`.qa_joint.check_maximum_principle`.
    """
    started = time.perf_counter()
    params = validate_parameters("H", params)
    if params["adjust_stiffness"]:
        raise ValueError("adjust_stiffness: the free first stretch needs a fixed preset")
    start = optimize_contact(params) if start is None else start
    problem, structure = first_problem(params, start)
    result = sh.solve(problem, _method(params, problem.guess.times))
    check = (check_maximum_principle(params, structure, result, worth_tol=WORTH_TOL)
             if result.success else None)
    repairs: list[str] = []
    while check is not None and not check.ok and len(repairs) < MAX_REPAIRS:
        repaired = repair_structure(structure, result.times, check.gaps)
        if repaired is None:
            break
        new_structure, bounds = repaired
        previous = result
        trial = sh.solve(_problem(params, new_structure, bounds,
                                  lambda t, arc: previous.sol(t), previous.parameters),
                         _method(params, bounds))
        repairs.append(f"{[(round(g[0], 6), round(g[1], 6)) for g in check.gaps]} -> "
                       f"{new_structure.signs}: {trial.status.name}")
        if not trial.success:
            break
        structure, result = new_structure, trial
        check = check_maximum_principle(params, structure, result, worth_tol=WORTH_TOL)
    if check is not None and check.ok:
        result = replace(result, message=f"{result.message} Extremal with a free first stretch "
                                         f"until the contact at {result.times[1]:.9g} s; "
                                         f"maximum principle after it: {check.message}.")
    elif check is not None:
        result = replace(result, status=sh.Status.STRUCTURE_VIOLATED,
                         message=f"STRUCTURE_VIOLATED: the extremal with a free first stretch "
                                 f"fails the maximum principle after the contact: "
                                 f"{check.message}. "
                                 f"{sh.STATUS_MESSAGES[sh.Status.STRUCTURE_VIOLATED]}")
    return FreeStartSolution(result, structure, check, start, repairs,
                             time.perf_counter() - started)
