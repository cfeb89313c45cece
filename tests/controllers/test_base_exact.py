"""The machinery the four laws share (baselines.controllers.base), on cases computed by hand.

Written for the mutation run (docs/testing.md): the damped pseudo-inverse in closed form, the limit-weighted
``J^+``, saturation and the slew-rate limit, the hold band's hysteresis on the low-passed error, the
derivative filters, ``from_env`` and the episode bookkeeping.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

from baselines.controllers import LSMC, RLS, damped_pinv_solve
from baselines.controllers.base import DEFAULT_SUCCESS_TOLERANCE

LIMITS = np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2])
SELECT = np.vstack((np.eye(6), np.zeros((4, 6))))


def obs(s):
    return {"achieved_goal": np.asarray(s, np.float32), "desired_goal": np.zeros(10, np.float32)}


@pytest.mark.parametrize("rcond", [0.0, 1e-3])  # normal equations, and the SVD path (no triplet cut)
def test_damped_pinv_closed_form(rcond):
    # J = diag(3, 1) stacked on a zero row: x_i = s_i b_i / (s_i^2 + mu^2), mu^2 = d^2 (9 + 1) / 2 + 1e-12
    J = np.array([[3.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    b = np.array([2.0, -1.0, 7.0])
    mu2 = 0.5**2 * 10.0 / 2 + 1e-12
    x = damped_pinv_solve(J, b, 0.5, rcond)
    np.testing.assert_allclose(x, [3 * 2 / (9 + mu2), -1 / (1 + mu2)], rtol=1e-12)


def test_damped_pinv_truncation_cuts_below_rcond_times_the_largest():
    J = np.diag([4.0, 1.0, 0.5])
    b = np.ones(3)
    # rcond 0.2: 0.5 < 0.2 * 4 is cut, 1.0 is kept (no damping: plain inverse of the kept part)
    np.testing.assert_allclose(damped_pinv_solve(J, b, 0.0, 0.2), [0.25, 1.0, 0.0], rtol=1e-9)
    # rcond 0.125: 0.5 = 0.125 * 4 is not below the cut: kept
    np.testing.assert_allclose(damped_pinv_solve(J, b, 0.0, 0.125), [0.25, 1.0, 2.0], rtol=1e-9)


@pytest.mark.parametrize("rcond", [0.0, 0.1])
def test_damped_pinv_gives_zeros_when_the_solve_fails(rcond):
    # "Returns zeros if the solve fails or the result is not finite"
    with np.errstate(all="ignore"):
        overflow = damped_pinv_solve(np.array([[1e200, 0.0], [0.0, 1.0]]), np.array([1e200, 1.0]), 0.0, rcond)
        nan = damped_pinv_solve(np.full((3, 2), np.nan), np.ones(3), 0.05, rcond)  # the SVD does not converge
    np.testing.assert_array_equal(overflow, np.zeros(2))
    np.testing.assert_array_equal(nan, np.zeros(2))


def test_damped_pinv_gives_zeros_for_a_numerically_singular_system():
    # J^T J = 1e20 [[1, 1], [1, 1]]: the 1e-12 regularisation is lost in rounding, the solve fails
    np.testing.assert_array_equal(damped_pinv_solve(np.array([[1e10, 1e10]]), np.ones(1), 0.0), np.zeros(2))


def test_pinv_is_weighted_by_the_limits():
    # J = [1 1] on two inputs with limits 1 and 3: the minimum-norm solution in action units (u / L) puts
    # the motion on the input with the larger limit: u = L (J L)^+ b = (1, 9) b / 10
    ctrl = RLS(initial_jacobian=SELECT, velocity_limits=[1.0, 3.0, 1.0, 1.0, 1.0, 1.0], damping=1e-4)
    ctrl._J = np.zeros((10, 6))
    ctrl._J[0, :2] = 1.0
    u = ctrl._pinv(np.eye(10)[0])
    np.testing.assert_allclose(u[:2], [0.1, 0.9], rtol=1e-6)
    np.testing.assert_allclose(u[2:], 0.0, atol=1e-12)


def test_saturation_scales_uniformly_into_the_limits():
    ctrl = RLS(initial_jacobian=SELECT, velocity_limits=LIMITS, gain=1.0, damping=0.0, hold_band=0.0, release_band=0.0)
    e1 = np.r_[0.12, -0.03, 0.1, 0.0, 0.0, 0.0, np.zeros(4)]  # u = -e1[:6]: 2 x the first limit
    a, _ = ctrl.predict(obs(e1))
    np.testing.assert_allclose(a, [-1.0, 0.25, -0.25, 0.0, 0.0, 0.0], rtol=1e-6)
    np.testing.assert_allclose(ctrl.last_velocity, a * LIMITS, rtol=1e-6)
    # inside the limits: no scaling
    ctrl.reset()
    a, _ = ctrl.predict(obs(0.25 * e1))
    np.testing.assert_allclose(a, -0.25 * e1[:6] / LIMITS, rtol=1e-6)


def test_slew_rate_moves_each_component_by_at_most_its_step():
    kw = {"initial_jacobian": SELECT, "velocity_limits": LIMITS, "damping": 0.0, "k1": 1.0, "u_min": 1e9}
    ctrl = LSMC(slew_rate=3.0, control_dt=0.1, hold_band=0.0, release_band=0.0, **kw)  # J frozen: u = -e1[:6]
    # the target action is (-1, 0.5, 0, ...): from rest each step moves by at most 3 * 0.1 = 0.3 of the limit
    e1 = np.r_[0.06, -0.03, 0.0, 0.0, 0.0, 0.0, np.zeros(4)]
    actions = np.array([ctrl.predict(obs(e1))[0][:2] for _ in range(5)])
    np.testing.assert_allclose(actions, [[-0.3, 0.3], [-0.6, 0.5], [-0.9, 0.5], [-1.0, 0.5], [-1.0, 0.5]], rtol=1e-5)
    # a slow slew: 0.5 / s of the limit, 0.05 per step
    ctrl = LSMC(slew_rate=0.5, control_dt=0.1, hold_band=0.0, release_band=0.0, **kw)
    actions = np.array([ctrl.predict(obs(e1))[0][:2] for _ in range(3)])
    np.testing.assert_allclose(actions, [[-0.05, 0.05], [-0.1, 0.1], [-0.15, 0.15]], rtol=1e-5)


def test_hold_band_hysteresis_on_the_error():
    # tau = 0: the low-passed error is the error; hold at ||e1|| <= 0.625, resume only above 1.25
    ctrl = RLS(
        initial_jacobian=SELECT,
        hold_band=0.625,
        release_band=1.25,
        derivative_tau=0.0,
        velocity_limits=np.full(6, 10.0),
    )
    e = lambda norm: np.r_[0.6 * norm, 0.8 * norm, np.zeros(8)]  # noqa: E731
    seq = [(2.0, False), (0.625, True), (1.0, True), (1.25, True), (1.5, False), (1.0, False), (0.5, True)]
    for norm, holding in seq:
        a, _ = ctrl.predict(obs(e(norm)))
        assert ctrl.holding is holding, norm
        assert (not np.any(a)) is holding, norm  # holding commands zero


def test_hold_decision_reads_the_low_passed_error():
    # tau = dt: alpha = 1/2, e1_f = e1_f + (e1 - e1_f) / 2 from e1_f = e1 at the first control step
    kw = {"initial_jacobian": SELECT, "hold_band": 1.0, "release_band": 1.0, "control_dt": 0.1, "derivative_tau": 0.1}
    ctrl = RLS(**kw)
    for norm, e1_f in ((4.0, 4.0), (0.0, 2.0), (0.0, 1.0), (0.0, 0.5)):
        ctrl.predict(obs(np.r_[norm, np.zeros(9)]))
        assert ctrl.holding is (e1_f <= 1.0), (norm, e1_f)


def test_matched_derivative_filters_on_a_ramp():
    # s = s_0 + c k dt with a constant command: sdot -> c, and the filter on r gives u_f -> u
    ctrl = LSMC(
        initial_jacobian=SELECT,
        velocity_limits=np.full(6, 10.0),
        derivative_tau=0.1,
        control_dt=0.1,
        hold_band=0.0,
        release_band=0.0,
    )
    c = np.linspace(-1.0, 1.0, 10)
    for k in range(80):
        ctrl.observe(obs(0.5 * c * k * 0.1), np.full(6, 0.25))
    np.testing.assert_allclose(ctrl.sdot, 0.5 * c, atol=1e-6)
    np.testing.assert_allclose(ctrl.u_f, np.full(6, 0.25), atol=1e-6)
    np.testing.assert_allclose(ctrl.sddot, 0.0, atol=1e-5)
    np.testing.assert_allclose(ctrl.udot, 0.0, atol=1e-5)
    np.testing.assert_allclose(ctrl.ds, 0.5 * c * 0.1, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(ctrl.dr, np.full(6, 0.025), rtol=1e-6)


def test_from_env_sets_the_bands_from_the_tolerance():
    env = types.SimpleNamespace(
        unwrapped=types.SimpleNamespace(control_dt=0.05, velocity_limits=LIMITS, success_tolerance=0.1)
    )
    ctrl = RLS.from_env(env)
    assert ctrl.hold_band == pytest.approx(0.06) and ctrl.release_band == pytest.approx(0.09)
    ctrl = RLS.from_env(env, hold_band=0.01, release_band=0.02)  # explicit bands win
    assert (ctrl.hold_band, ctrl.release_band) == (0.01, 0.02)
    bare = types.SimpleNamespace(unwrapped=types.SimpleNamespace(control_dt=0.05, velocity_limits=LIMITS))
    ctrl = RLS.from_env(bare)
    assert ctrl.hold_band == pytest.approx(0.6 * DEFAULT_SUCCESS_TOLERANCE)
    assert ctrl.release_band == pytest.approx(0.9 * DEFAULT_SUCCESS_TOLERANCE)


def test_a_non_finite_estimate_is_refused():
    ctrl = RLS(initial_jacobian=SELECT)
    ctrl.predict(obs(np.full(10, 0.1)))
    J = ctrl.jacobian
    ctrl._set_jacobian(np.full((10, 6), np.nan))
    np.testing.assert_array_equal(ctrl.jacobian, J)
    ctrl._set_jacobian(2.0 * J)
    np.testing.assert_array_equal(ctrl.jacobian, 2.0 * J)


def test_imposed_motion_is_followed_in_open_loop():
    # observe(): the given velocity is applied even inside the hold band, and the estimator keeps learning
    ctrl = RLS(initial_jacobian=SELECT, hold_band=1.0, release_band=2.0, response_lag=0.0)  # one pair per step
    u = np.array([0.01, 0.0, 0.0, 0.0, 0.0, -0.05])
    for k in range(3):
        a = ctrl.observe(obs(np.full(10, 1e-3 * k)), u)
        np.testing.assert_allclose(a, u / LIMITS, rtol=1e-6)
    assert ctrl.estimator.n_updates == 2


def test_the_controllers_pinv_uses_its_cutoff():
    # J L = diag(1, ..., 1, 0.05) on the first six features: pinv_rcond 0.1 drops the weak direction
    J = SELECT.copy()
    J[5, 5] = 0.05
    b = np.ones(10)
    for rcond, expected in ((0.1, [1, 1, 1, 1, 1, 0]), (0.0, [1, 1, 1, 1, 1, 20])):
        ctrl = RLS(initial_jacobian=J, velocity_limits=np.ones(6), damping=0.0, pinv_rcond=rcond)
        ctrl.predict(obs(np.zeros(10)))  # the first step sets J = J(0)
        np.testing.assert_allclose(ctrl._pinv(b), expected, rtol=1e-6, atol=1e-9)


def test_observe_starts_a_new_episode_when_told():
    ctrl = RLS(initial_jacobian=SELECT)
    for _ in range(3):
        ctrl.observe(obs(np.full(10, 0.1)), np.zeros(6))
    assert ctrl.step_count == 3
    ctrl.observe(obs(np.full(10, 0.1)), np.zeros(6), episode_start=np.array([True]))
    assert ctrl.step_count == 1


def test_jump_detection_reads_the_change_of_s():
    ctrl = RLS(initial_jacobian=SELECT, jump_threshold=0.5)
    for _ in range(3):  # far from zero, but not moving: no jump
        ctrl.predict(obs(np.full(10, 0.3)))
    assert ctrl.step_count == 3
    ctrl.predict(obs(np.full(10, 0.3) + np.r_[0.6, np.zeros(9)]))  # a step of 0.6 > 0.5: a new episode
    assert ctrl.step_count == 1


@pytest.mark.parametrize("cls", [RLS, LSMC])
def test_absurd_but_finite_inputs_do_not_warn(cls):
    # the suite turns RuntimeWarnings into errors: an overflow inside a law must be silent and rejected
    ctrl = cls(initial_jacobian=SELECT)
    big = {"achieved_goal": np.full(10, 1e300), "desired_goal": np.full(10, -1e300)}
    for _ in range(3):
        a, _ = ctrl.predict(big)
        assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)


def test_env_feature_dim_reads_the_goal_space_of_the_env_or_its_unwrapped():
    import gymnasium as gym

    from baselines.controllers.base import N_FEATURES, env_feature_dim

    goals = gym.spaces.Dict({"achieved_goal": gym.spaces.Box(-1.0, 1.0, (7,))})
    flat = gym.spaces.Box(-1.0, 1.0, (3,))  # no "achieved_goal" entry
    assert env_feature_dim(types.SimpleNamespace(observation_space=goals)) == 7
    # a wrapper without a (usable) space: the unwrapped env's
    assert env_feature_dim(types.SimpleNamespace(unwrapped=types.SimpleNamespace(observation_space=goals))) == 7
    flat_wrapper = types.SimpleNamespace(
        observation_space=flat, unwrapped=types.SimpleNamespace(observation_space=goals)
    )
    assert env_feature_dim(flat_wrapper) == 7
    # neither: the paper's 10, also for an object without `unwrapped`
    assert env_feature_dim(types.SimpleNamespace(observation_space=flat)) == N_FEATURES == 10
    assert env_feature_dim(object()) == 10


@pytest.mark.parametrize("bad", [np.full(6, np.nan), np.array([np.inf, 0, 0, 0, 0, 0]), np.ones(5)])
def test_a_law_output_that_is_not_a_finite_6_vector_gives_zero_velocity(bad):
    from baselines.controllers import ShapeServoController

    class Broken(ShapeServoController):
        def _control(self):
            return bad

    ctrl = Broken(initial_jacobian=SELECT, hold_band=0.0, release_band=0.0)
    a, _ = ctrl.predict(obs(np.full(10, 0.5)))
    np.testing.assert_array_equal(a, np.zeros(6))
    np.testing.assert_array_equal(ctrl.last_velocity, np.zeros(6))


@pytest.mark.parametrize("basis", ["dual", "axes"])
def test_exploration_strokes_at_a_fraction_of_the_limits(basis):
    ctrl = RLS(exploration_amplitude=0.5, exploration_steps=1, exploration_basis=basis)
    actions = np.array([ctrl.predict(obs(np.zeros(10)))[0] for _ in range(24)])
    # each direction: +a, -a, -a, +a at half the limits; the dual basis moves both grippers (common, differential)
    first = np.zeros(6)
    first[[0, 3] if basis == "dual" else [0]] = 0.5
    np.testing.assert_allclose(actions[:4], np.outer([1, -1, -1, 1], first), rtol=1e-6)
    assert np.abs(actions).max() == pytest.approx(0.5)
    np.testing.assert_allclose(ctrl.last_velocity, actions[-1] * LIMITS, rtol=1e-6)


def test_an_episode_starting_between_the_bands_moves():
    # hold needs ||e1_f|| <= hold_band; an episode is not on hold before its first control step
    ctrl = RLS(initial_jacobian=SELECT, hold_band=0.625, release_band=1.25, derivative_tau=0.0)
    a, _ = ctrl.predict(obs(np.r_[0.6, 0.8, np.zeros(8)]))  # ||e1|| = 1.0, between the bands
    assert ctrl.holding is False and np.any(a != 0.0)
