"""Case E: case D with the deflection constraint ``|theta - q| <= phi_max``.

The constraint ``S = s (theta - q) - phi_max <= 0`` has order 2 (the control
appears in ``S''``).  A *contact point* ``t_b`` adds the interior conditions
``S(t_b) = 0``, ``S'(t_b) = 0`` and the adjoint jump
``lam(t_b+) = lam(t_b-) + mu s dS/dx``, i.e. ``lam2 += mu s``, ``lam4 -= mu s``
(the paper's eqs. 17–20 for ``s = +1``), with the constant multiplier
``mu >= 0`` as an unknown parameter (the paper's ``mu0' = 0``).  All of it is
posed through the generic kernels of :mod:`.bang_bang_kernels`.

The solution is found by homotopy from the unconstrained case-D optimum:
``phi_max`` is continued down from the unconstrained maximum deflection.  At
that value a contact point at the time of maximal deflection (``mu = 0``)
solves the constrained problem exactly; continuation then follows it.  When
the deflection reaches the bound elsewhere, a further contact point is
inserted there.  When the structure changes in a way this formulation cannot
follow (the touch point turning into a boundary arc, a multiplier of the
wrong sign, a switching function of the wrong sign), the continuation stops
and the result says so with status ``STRUCTURE_VIOLATED``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Mapping

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize_scalar

import shooting as sh

from .bang_bang import (BangBangStructure, DeflectionConstraint, bang_bang_problem,
                        check_pontryagin)
from .linear_models import LinearModel
from .structure import missing_switches, shooting_method

#: d(theta - q)/dx for the states [theta_d, theta, thetadot, q, qdot].
DEFLECTION_GRADIENT = np.array([0.0, 1.0, 0.0, -1.0, 0.0])
#: Structure repairs (contacts or switches inserted) before giving up.
MAX_REPAIRS = 6
#: Continuation runs (repairs and back-offs together) before giving up.
MAX_ATTEMPTS = 40
#: A rejected step longer than this (relative to phi) is refined before repairing.
REFINE = 1e-5
#: First continuation step, relative to the unconstrained peak deflection.
FIRST_STEP = 0.004


def deflection_extrema(model: LinearModel, result: sh.SolveResult,
                       n_points: int = 8001) -> list[tuple[float, float]]:
    """Interior local extrema ``(t, theta - q)`` of the deflection, refined.

    The refinement maximises ``|theta - q|`` on the dense solution around
    every grid extremum with a bounded Brent search.
    """
    n = model.n_states
    t = np.linspace(result.times[0], result.times[-1], n_points)
    d = DEFLECTION_GRADIENT @ result.sol(t)[:n]
    a = np.abs(d)
    extrema = []
    for i in np.nonzero((a[1:-1] >= a[:-2]) & (a[1:-1] > a[2:]))[0] + 1:
        sign = np.sign(d[i])
        found = minimize_scalar(
            lambda s: -sign * float(DEFLECTION_GRADIENT @ result.sol(s)[:n]),
            bounds=(t[i - 1], t[i + 1]), method="bounded", options={"xatol": 1e-13})
        extrema.append((float(found.x), -float(found.fun) * sign))
    return extrema


def insert_contact(structure: BangBangStructure, times: npt.NDArray[np.float64],
                   t_contact: float, side: int) -> tuple[BangBangStructure, npt.NDArray[np.float64]]:
    """Split the arc containing ``t_contact`` at a contact point of bound ``side``."""
    k = int(np.searchsorted(times, t_contact) - 1)
    signs = list(structure.signs)
    kinds = list(structure.kinds)
    signs.insert(k, signs[k])
    kinds.insert(k, int(side))
    return (BangBangStructure(tuple(signs), tuple(kinds)),
            np.insert(np.asarray(times, dtype=float), k + 1, t_contact))


def _contact_mu(structure: BangBangStructure, result: sh.SolveResult, new_index: int
                ) -> npt.NDArray[np.float64]:
    """Multipliers for a structure with a new contact at interior point ``new_index``."""
    mu = list(result.parameters)
    rank = sum(1 for kind in structure.kinds[:new_index - 1] if kind != 0)
    mu.insert(rank, 0.0)
    return np.array(mu)


def _violation(model: LinearModel, result: sh.SolveResult, phi_max: float,
               contacts: npt.NDArray[np.float64]) -> tuple[float, float, int] | None:
    """Worst deflection extremum beyond ``phi_max`` away from existing contacts."""
    worst = None
    for t, d in deflection_extrema(model, result):
        if abs(d) <= phi_max * (1 + 1e-9) or np.any(np.abs(contacts - t) < 1e-6):
            continue
        if worst is None or abs(d) > abs(worst[1]):
            worst = (t, d, int(np.sign(d)))
    return worst


def split_at_zeros(model: LinearModel, structure: BangBangStructure, result: sh.SolveResult,
                   zeros: list[float]) -> tuple[BangBangStructure, npt.NDArray[np.float64]]:
    """Insert switches at ``zeros`` of sigma, keeping the contact points.

    Every arc takes the sign of the switching function at its midpoint.
    """
    n = model.n_states
    times = list(result.times)
    kinds = [None] + list(structure.kinds) + [None]
    for z in sorted(zeros):
        k = int(np.searchsorted(times, z))
        times.insert(k, z)
        kinds.insert(k, 0)
    times = np.array(times)
    mids = 0.5 * (times[:-1] + times[1:])
    signs = tuple(int(v) for v in np.where(model.b @ result.sol(mids)[n:] >= 0, 1, -1))
    return BangBangStructure(signs, tuple(kinds[1:-1])), times


def solve_deflection_case(params: Mapping[str, Any], unconstrained,
                          progress: bool = False):
    """Solve case E by continuation in ``phi_max`` from the unconstrained optimum.

    Parameters
    ----------
    params : mapping
        Validated case-E parameters (those of D plus ``phi_max``).
    unconstrained : CaseSolution
        The converged case-D solution for the same parameters.
    progress : bool
        Show a progress line for the continuation.

    Returns
    -------
    result : shooting.SolveResult
    structure : BangBangStructure
    check : PontryaginCheck or None
    steps : int
        Accepted continuation steps.
    changes : tuple of str
        The structure changes made (contact points, switches inserted).
    """
    model = unconstrained.model
    umax, tf, phi_max = float(params["umax"]), float(params["tf"]), float(params["phi_max"])
    result = unconstrained.result
    structure = unconstrained.structure
    t_peak, d_peak = max(deflection_extrema(model, result), key=lambda e: abs(e[1]))
    if abs(d_peak) <= phi_max:
        constraint = DeflectionConstraint(DEFLECTION_GRADIENT, phi_max)
        return (result, structure, check_pontryagin(model, umax, structure, result, constraint),
                0, ())
    # At phi = |d_peak| a contact point at t_peak with mu = 0 is exact.
    phi = abs(d_peak)
    structure, times = insert_contact(structure, result.times, t_peak, int(np.sign(d_peak)))
    changes = [f"contact point inserted at t = {t_peak:.6g} s (deflection {d_peak:.6g} rad "
               f"reaches the bound at phi_max = {abs(d_peak):.6g} rad)"]
    guess_sol, guess_times, mu = result.sol, times, np.zeros(1)
    steps = repairs = 0
    last, last_structure, last_phi = result, unconstrained.structure, phi
    initial, step = None, FIRST_STEP * phi
    method = shooting_method(model, guess_times)
    for _ in range(MAX_ATTEMPTS):
        rejected: list[tuple[float, sh.SolveResult, Any]] = []

        def family(value: float, previous: sh.SolveResult | None) -> sh.MPBVP:
            constraint = DeflectionConstraint(DEFLECTION_GRADIENT, value)
            if previous is None:
                return bang_bang_problem(model, umax, tf, structure, guess_times, constraint,
                                         state_guess=lambda t, arc: guess_sol(t), mu_guess=mu)
            return bang_bang_problem(model, umax, tf, structure, previous.times, constraint,
                                     state_guess=previous.node_values,
                                     mu_guess=previous.parameters)

        def accept(value: float, solved: sh.SolveResult) -> bool:
            check = check_pontryagin(model, umax, structure, solved,
                                     DeflectionConstraint(DEFLECTION_GRADIENT, value))
            if not check.ok:
                rejected.append((value, solved, check))
            return check.ok

        run = sh.natural_continuation(family, phi, phi_max, step, method, initial=initial,
                                      callback=accept, progress=progress)
        good = run.results[:-1] if rejected else run.results
        steps += len(good)
        if good:
            last, last_structure = good[-1], structure
            last_phi = float(run.values[len(good) - 1])
        if rejected and last_structure is structure and last_phi - rejected[-1][0] > REFINE * phi:
            # Back off: close in on where the structure stops holding before
            # repairing it there (a repair far below the onset fails).
            phi, initial = last_phi, last
            step = 0.25 * (last_phi - rejected[-1][0])
            continue
        if run.success and not rejected:
            return last, structure, check_pontryagin(
                model, umax, structure, last, DeflectionConstraint(DEFLECTION_GRADIENT, phi_max)
            ), steps, tuple(changes)
        if not rejected:
            why = f"Newton failed below it: {run.message}"
            return (_structure_change(last, last_phi, phi_max, why), last_structure, None, steps,
                    tuple(changes))
        value, failed, check = rejected[-1]
        contacts = failed.switching_times[np.array(structure.kinds) != 0]
        where = _violation(model, failed, value, contacts)
        zeros = missing_switches(model, structure, failed)
        if where is not None:
            # The deflection reaches the bound at another extremum: add a contact there.
            old = structure
            structure, guess_times = insert_contact(structure, failed.times, where[0], where[2])
            changes.append(f"contact point inserted at t = {where[0]:.6g} s at phi_max = "
                           f"{value:.6g} rad")
            mu = _contact_mu(old, failed, int(np.searchsorted(guess_times, where[0])))
        elif zeros:
            # Sigma changed sign inside an arc: a switch the structure lacks.
            structure, guess_times = split_at_zeros(model, structure, failed, zeros)
            changes.append("switches inserted at t = " + ", ".join(f"{z:.6g}" for z in zeros)
                           + f" s at phi_max = {value:.6g} rad")
            mu = failed.parameters
        else:
            return (_structure_change(last, last_phi, phi_max, check.message),
                    last_structure, None, steps, tuple(changes))
        repairs += 1
        if repairs > MAX_REPAIRS:
            break
        guess_sol, phi = failed.sol, value
        initial, step = None, FIRST_STEP * phi
        method = shooting_method(model, guess_times)
    return (_structure_change(last, last_phi, phi_max,
                              f"more than {MAX_REPAIRS} structure repairs"),
            last_structure, None, steps, tuple(changes))


def _structure_change(result: sh.SolveResult, reached: float, target: float,
                      why: str) -> sh.SolveResult:
    message = (f"STRUCTURE_VIOLATED: the contact-point structure was followed down to "
               f"phi_max = {reached:.10g} rad but not to {target:.10g} rad ({why}); the "
               f"returned trajectory is the one at {reached:.10g} rad. Below it the optimal "
               f"structure changes in a way this formulation does not solve: for the default "
               f"parameters a boundary arc of the deflection bound appears (interior control "
               f"with S'' = 0, confirmed by the LP of canonical_systems.lp_check). "
               f"{sh.STATUS_MESSAGES[sh.Status.STRUCTURE_VIOLATED]}")
    return replace(result, status=sh.Status.STRUCTURE_VIOLATED, message=message)
