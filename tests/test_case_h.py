"""Case H, the DLR QA joint: model, adjoints, method (a) vs method (b), adjuster.

Accuracy budget.  Method (a) simulates by RK4 (search step 2e-4 s, final and
polish step 2e-5 s); its objective is accurate to about 1e-8 rad/s (measured
by halving the step) and its deflection excess is below 1e-12 rad after the
polish.  Method (b) converges to a shooting residual 1e-9 with DOPRI5 at rtol
1e-10; the two objectives agree to 1e-7 rad/s (measured 1.1e-8 at 65 deg/s,
1.2e-7 at 130 deg/s), so (b) >= (a) - 1e-6 rad/s leaves a margin of 10 while
failing for any other extremal (a wrong structure changes qdot(tf) by > 1e-3).
"""

from __future__ import annotations

import numpy as np
import pytest

import shooting as sh
from canonical_systems.parameters import resolve_parameters
from canonical_systems.qa_joint import (
    DEG, QAStructure, canonical_rhs_numpy, hamiltonian_numpy, joint_stiffness, joint_torque,
    simulate_command, solve_qa_case, stiffness_switching_function, stored_energy)
from canonical_systems.qa_joint_kernels import CONTACT_UPPER, SATURATION, SWITCH
from canonical_systems.switching_time_optimization import optimize_switching_times, penalty

#: (b) may fall below (a) by at most this [rad/s] (see the module docstring).
B_VS_A_TOL = 1e-6


@pytest.fixture(scope="module")
def params():
    return resolve_parameters("H")


@pytest.fixture(scope="module")
def default_solution(params):
    return solve_qa_case(params)


def test_joint_torque_and_stiffness_match_eq36_and_its_derivative():
    phi = np.linspace(-0.2, 0.2, 9)
    sigma = 9 * DEG
    h = 1e-6
    fd = (joint_torque(phi + h, sigma) - joint_torque(phi - h, sigma)) / (2 * h)
    np.testing.assert_allclose(joint_stiffness(phi, sigma), fd, rtol=1e-8)
    assert joint_torque(sigma, sigma) == pytest.approx(40 * (1 - np.exp(-30 * sigma)), rel=1e-14)
    # stored energy at the bound = int_0^sigma tau_J dphi
    grid = np.linspace(0, sigma, 20001)
    assert stored_energy(sigma) == pytest.approx(np.trapezoid(joint_torque(grid, sigma), grid),
                                                 rel=1e-7)


@pytest.mark.parametrize("sat", [0, 1, -1])
def test_adjoint_rhs_is_minus_dH_dx_and_state_rhs_is_dH_dlam(params, sat):
    rng = np.random.default_rng(3 + sat)
    for _ in range(5):
        y = np.concatenate([rng.normal(scale=[0.3, 0.3, 2.0, 0.3, 2.0]), rng.normal(size=5)])
        y[3] = y[1] - rng.uniform(-0.15, 0.15)
        if sat:
            # make the PD demand lie beyond the limit with the right sign
            y[0] = y[1] + sat * 0.01
        sign = 1
        u = params["umax"]
        tau_md = params["KD"] * (u - y[2]) + params["KP"] * (y[0] - y[1])
        mode = int(np.sign(tau_md)) if abs(tau_md) >= params["tau_max"] else 0
        f = canonical_rhs_numpy(y, sign, mode, params)
        grad = np.empty(10)
        for i in range(10):
            e = np.zeros(10)
            step = 1e-6 * max(1.0, abs(y[i]))
            e[i] = step
            grad[i] = (hamiltonian_numpy(y + e, u, params)
                       - hamiltonian_numpy(y - e, u, params)) / (2 * step)
        scale = np.max(np.abs(f)) + 1.0
        np.testing.assert_allclose(f[5:], -grad[:5], atol=1e-6 * scale)
        np.testing.assert_allclose(f[:5], grad[5:], atol=1e-6 * scale)


def test_printed_appendix_a_adjoints_differ_from_minus_dH_dx(params):
    """Errata 15-17: (A.2)-(A.4) as printed (with b_S etc. read as eq. 36) are wrong."""
    y = np.array([0.1, 0.12, 1.0, 0.02, 1.5, 0.3, -0.2, 0.05, 0.4, 1.0])
    f = canonical_rhs_numpy(y, 1, 0, params)
    M, B, KP, KD = params["M"], params["B"], params["KP"], params["KD"]
    dtau = float(joint_stiffness(y[1] - y[3], params["sigma"]))
    printed_l3 = -y[6] + y[7] * KP / B
    printed_l4 = (y[9] / M + y[7] / B) * dtau
    printed_l2 = y[7] * (KP + dtau) / B
    assert f[7] == pytest.approx(-y[6] + y[7] * KD / B, rel=1e-14)
    assert abs(printed_l3 - f[7]) > 1.0
    assert abs(printed_l4 - f[8]) > 1.0
    assert abs(printed_l2 - f[6]) > 1.0


def test_structure_rejects_inconsistent_kinds():
    with pytest.raises(ValueError, match="switch without a sign change"):
        QAStructure((1, 1), (0, 1), (SWITCH,))
    with pytest.raises(ValueError, match="saturation"):
        QAStructure((1, -1), (0, 1), (SATURATION,))


def test_printed_penalty_does_not_enforce_the_bound(params):
    """Eq. (43) as printed lets Nelder-Mead trade deflection excess for speed."""
    assert penalty(-1e-3) == 0.0 and penalty(1e-9, "paper") == pytest.approx(1.0)
    paper = optimize_switching_times(params, penalty_kind="paper", grid=12, n_starts=1)
    exact = optimize_switching_times(params, grid=12, n_starts=1)
    assert exact.violation < 1e-9
    assert paper.violation > 1e-2 and paper.objective > exact.objective + 0.1


def test_calibration_reproduces_the_headline_gain(default_solution, params):
    """Docs/qa_joint.md: gain 2.69 at 65 deg/s and 9 deg; the bound is reached."""
    direct = default_solution.direct
    assert direct.reaches_bound and direct.violation < 1e-9
    assert direct.objective / params["umax"] == pytest.approx(2.685, abs=0.01)


def test_method_b_converges_on_the_structure_of_method_a(default_solution, params):
    sol = default_solution
    result = sol.result
    # Newton converged; the only failed check is the maximisation of H before the contact
    assert result.residual_norm <= 1e-9
    assert result.sol is not None
    check = sol.check
    assert check.hamiltonian_spread < 1e-9
    assert check.max_violation < 1e-8
    assert check.min_multiplier > 0
    assert sol.structure.kinds[-1] == CONTACT_UPPER
    assert len(sol.switching_times) == 2 and len(sol.contact_points) == 1
    assert SATURATION in sol.structure.kinds
    # (b) is never worse than (a)
    assert sol.objective >= sol.direct.objective - B_VS_A_TOL
    assert abs(sol.objective - sol.direct.objective) < 1e-5
    np.testing.assert_allclose(sol.switching_times, sol.direct.switching_times, atol=1e-4)


def test_touch_point_extremal_fails_the_maximum_principle_just_before_contact(default_solution):
    """Documented limitation: before t_b the command +umax does not maximise H."""
    sol = default_solution
    assert sol.result.status == sh.Status.STRUCTURE_VIOLATED
    assert "does not maximise H" in sol.result.message
    tr = sol.trajectory(3001)
    t_b = sol.contact_points[0]
    before = (tr["t"] > t_b - 0.03) & (tr["t"] < t_b - 1e-3)
    # unsaturated u = +umax with dH/du < 0: a wrong sign on a short interval
    assert np.any(tr["sigma"][before] < 0)
    early = tr["t"] < t_b - 0.1
    # all adjoints vanish to rounding before the contact (mu absorbs them)
    assert np.max(np.abs(tr["lambda1"][early])) < 1e-9


def test_trajectory_interface(default_solution):
    tr = default_solution.trajectory(101)
    for name in ("t", "theta_d", "theta", "thetadot", "q", "qdot", "lambda1", "lambda5",
                 "u", "sigma"):
        assert name in tr and tr[name].shape == tr["t"].shape
    assert tr["lambda5"][-1] == pytest.approx(1.0)
    assert tr["qdot"][-1] == pytest.approx(default_solution.objective, rel=1e-9)


def test_b_not_worse_than_a_at_a_faster_motor(params):
    p = {**params, "umax": 130 * DEG}
    sol = solve_qa_case(p)
    assert sol.result.residual_norm <= 1e-9
    assert sol.objective >= sol.direct.objective - B_VS_A_TOL
    # qdot(tf) - umax is the same at 65 deg/s: the link speed is linear in the motor speed
    assert sol.objective - p["umax"] == pytest.approx(109.5255 * DEG, abs=1e-4)


def test_stiffness_adjustment_gains_about_20_percent_and_lam_star_is_nonnegative(params):
    p = {**params, "umax": 105 * DEG}
    fixed = optimize_switching_times(p, grid=14, n_starts=2)
    adjusted = solve_qa_case({**p, "adjust_stiffness": True})
    assert adjusted.result.success, adjusted.result.message
    assert adjusted.objective / DEG == pytest.approx(266.0, abs=1.0)   # paper: 266 deg/s
    assert 1.15 < adjusted.objective / fixed.objective < 1.30
    sim = adjusted.direct.simulation
    t, lam_star, _ = stiffness_switching_function(p | {"adjust_stiffness": True}, sim)
    assert lam_star[-1] == pytest.approx(1 / p["M"], rel=1e-9)
    assert lam_star.min() >= -1e-4 * np.abs(lam_star).max()
    # With Appendix A's adjoints (no multiplier of sigma >= phi) lam* < 0 at t_b.
    _, paper, _ = stiffness_switching_function(p | {"adjust_stiffness": True}, sim, "paper")
    assert paper.min() < -0.1
    # the adjuster holds sigma = phi on [t_b, tf] (while phi > sigma_min)
    after = (sim.t > sim.t_b + 1e-3) & (sim.deflection > p["sigma_min"])
    np.testing.assert_allclose(sim.sigma[after], sim.deflection[after], atol=1e-12)


def test_simulation_is_fourth_order(params):
    times, signs = (0.0, 0.0347, 0.1576, 0.45), (1, -1, 1)
    ref = simulate_command(params, times, signs, dt=2.5e-6).final_speed
    errs = [abs(simulate_command(params, times, signs, dt=dt).final_speed - ref)
            for dt in (4e-4, 2e-4)]
    # saturation kinks inside steps limit the order; still well above first order
    assert errs[1] < errs[0] / 3
