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
from baselines.controllers.base import DEFAULT_CONTROL_DT, DEFAULT_SUCCESS_TOLERANCE

LIMITS = np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2])
SELECT = np.vstack((np.eye(6), np.zeros((4, 6))))
DT = DEFAULT_CONTROL_DT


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


# ---------------------------------------------------------------- the exploration fit (written for the 2026-12-24 run)
def _ols_with_intercept(S, R):
    """Reference: S = c + J R by least squares on the design [1, R]; J, the residuals and inv(A^T A)."""
    A = np.column_stack((np.ones(len(R)), R))
    coef, *_ = np.linalg.lstsq(A, S, rcond=None)
    return coef[1:].T, S - A @ coef, np.linalg.inv(A.T @ A)


def _exploration_samples(m, seed=0):
    rng = np.random.default_rng(seed)
    R = rng.normal(scale=0.01, size=(m, 6))
    J = rng.normal(size=(10, 6))
    return J, 0.3 + R @ J.T + rng.normal(scale=2e-4, size=(m, 10)), R


@pytest.mark.parametrize("m, k", [(9, 0.5), (12, 2.0), (8, 1.0)])
def test_exploration_shrink_is_the_soft_threshold_at_k_standard_errors(m, k):
    # se_ij^2 = sigma_i^2 [inv(A^T A)]_jj with sigma_i^2 = RSS_i / (m - 7) (6 slopes and one intercept);
    # J_ij <- sign(J_ij) max(|J_ij| - k se_ij, 0)
    _, S, R = _exploration_samples(m)
    plain, resid, cov = _ols_with_intercept(S, R)
    se = np.sqrt(np.outer((resid**2).sum(axis=0) / (m - 7), np.diag(cov)[1:]))
    expected = np.sign(plain) * np.maximum(np.abs(plain) - k * se, 0.0)
    assert np.any(expected != plain)  # the case shrinks
    got = RLS(exploration_shrink=k)._fit_exploration(S, R)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("m", [7, 6])
def test_exploration_shrink_needs_a_residual_degree_of_freedom(m):
    # with m <= 7 samples there is no residual variance to threshold with: the plain least-squares fit
    _, S, R = _exploration_samples(m)
    got = RLS(exploration_shrink=1.0)._fit_exploration(S, R)
    np.testing.assert_allclose(got, RLS()._fit_exploration(S, R), rtol=1e-12)
    assert np.isfinite(got).all()
    if m == 7:  # 7 samples, 7 parameters: the fit interpolates them
        np.testing.assert_allclose(got, _ols_with_intercept(S, R)[0], rtol=1e-6)


def test_trend_fit_is_exact_for_an_intercept_and_a_drift_per_direction_the_closing_sample_included():
    # S = J R + c_j + d_j (t - mean t of direction j); the closing sample (after the last stroke) is direction 5's.
    # R starts away from zero, as in a retried exploration, so the closing sample's row is not zero
    ctrl = RLS(exploration_fit="trend", exploration_steps=2)
    L = len(ctrl._schedule)
    R = 0.01 * np.arange(1, 7) + np.vstack((np.zeros(6), np.cumsum(ctrl._schedule * DT, axis=0)))  # L + 1 samples
    which = np.minimum(np.arange(L + 1) // (L // 6), 5)
    assert which[-1] == 5 and np.sum(which == 5) == L // 6 + 1
    rng = np.random.default_rng(2)
    J, c, d = rng.normal(size=(10, 6)), rng.normal(size=(6, 10)), rng.normal(scale=0.01, size=(6, 10))
    t = np.arange(L + 1, dtype=float)
    t_mean = np.array([t[which == j].mean() for j in range(6)])
    S = R @ J.T + c[which] + d[which] * (t - t_mean[which])[:, None]
    np.testing.assert_allclose(ctrl._fit_exploration(S, R), J, rtol=1e-7, atol=1e-9)


# ---------------------------------------------------------------- the exploration retry
def _explorations(policy, J, base, snap):
    """Exploration passes of ``policy`` on ``s = base + J r``, plus ``snap`` added once per pass, mid-pass."""
    r, offset, L = np.zeros(6), np.zeros(10), len(policy._schedule)
    for steps in range(20 * L):
        if steps % L == L // 2:
            offset = offset + snap
        a, _ = policy.predict(obs(base + offset + J @ r))
        if not policy.is_exploring:
            return steps / L
        r = r + a.astype(np.float64) * LIMITS * DT
    return float("inf")


@pytest.mark.parametrize("retries", [0, 1, 2])
def test_exploration_retries_repeat_the_exploration_exactly_that_often(retries):
    # a snap in every pass: the features never come back, so every retry is used, and no more
    J = np.eye(10, 6)
    snap = np.r_[0.05, np.zeros(9)]  # 0.05 > the 0.02 return tolerance
    policy = RLS(exploration_retries=retries)
    assert _explorations(policy, J, np.full(10, 0.3), snap) == retries + 1


def test_exploration_returning_to_its_start_features_is_not_retried():
    # an elastic plant away from the origin whose one exploratory step moves s by more than the tolerance:
    # the end is compared with the first sample of the pass, and it matches
    J = np.eye(10, 6) * 20.0  # one step at the x limit: 20 * 0.06 / 30 = 0.04 > 0.02
    policy = RLS(exploration_retries=2)
    assert _explorations(policy, J, np.full(10, 0.3), np.zeros(10)) == 1


# ---------------------------------------------------------------- the stall rule (tau = 0: the error is e1_f)
def _stall_flags(norms, **kwargs):
    kw = {"initial_jacobian": SELECT, "hold_band": 0.5, "release_band": 1.0, "stall_band": 0.75, "hold_lead": 0.0,
          "derivative_tau": 0.0, "velocity_limits": np.full(6, 10.0), "control_dt": 0.1, **kwargs}  # fmt: skip
    ctrl = RLS(**kw)
    flags = []
    for norm in norms:
        ctrl.predict(obs(np.r_[0.6 * norm, 0.8 * norm, np.zeros(8)]))
        flags.append(ctrl.holding)
    return flags


def test_stall_rule_holds_after_stall_hold_seconds_without_progress():
    # stall_hold 0.3 s = 3 steps: progress is falling below 98 % of the best error since the law started
    flags = _stall_flags([0.9, 0.7, 0.69, 0.7, 0.695, 0.7], stall_hold=0.3)
    # 0.9 best (k0); 0.7 best (k1); 0.69 > 0.98 * 0.7 = 0.686: no progress; k4 - k1 = 3 steps: stalled, hold
    assert flags == [False, False, False, False, True, True]


def test_stall_rule_needs_the_error_inside_the_stall_band_and_counts_one_step_holds():
    # a step of 0.1 s and stall_hold 0.1 s: one step without progress is enough, but only inside the band
    assert _stall_flags([0.9, 0.9, 0.7, 0.7], stall_hold=0.1) == [False, False, False, True]
    # an error that keeps falling by more than 2 % a step never stalls
    assert not any(_stall_flags([0.74 * 0.97**k for k in range(6)], stall_hold=0.1))


def test_stall_rule_restarts_its_clock_when_the_law_resumes():
    # hold (band) at 0.4, release at 1.2 (> 1.0), then 0.74 is progress from 1.2: no hold until 3 steps without
    flags = _stall_flags([0.9, 0.4, 1.2, 0.74, 0.74, 0.74, 0.74], stall_hold=0.3)
    assert flags == [False, True, False, False, False, False, True]


# ---------------------------------------------------------------- the hold's lead (tau = 0: sdot is the difference)
def _lead_flags(points, **kwargs):
    kw = {"initial_jacobian": SELECT, "hold_band": 0.5, "release_band": 1.0, "stall_hold": 0.0,
          "derivative_tau": 0.0, "velocity_limits": np.full(6, 10.0), "control_dt": 0.1, **kwargs}  # fmt: skip
    ctrl = RLS(**kw)
    flags = []
    for point in points:
        ctrl.predict(obs(np.r_[point, np.zeros(8)]))
        flags.append(ctrl.holding)
    return flags


def test_hold_lead_enters_once_the_extrapolated_error_is_in_the_band():
    # falling 0.2 a step along s1 (sdot = -2 /s), lead 0.2 s: the extrapolation is e1 - 0.4
    # 1.4 (no rate yet) -> 1.2 (0.8) -> 1.0 (0.6) -> 0.8 (0.4 <= 0.5 and 0.8 <= 1.0: hold) -> 0.8 (kept)
    falling = [(1.4, 0.0), (1.2, 0.0), (1.0, 0.0), (0.8, 0.0), (0.8, 0.0)]
    assert _lead_flags(falling, hold_lead=0.2) == [False, False, False, True, True]
    assert not any(_lead_flags(falling, hold_lead=0.0))  # the band alone: 0.8 > 0.5
    assert not any(_lead_flags(falling, hold_lead=0.1))  # 0.8 - 0.2 = 0.6 > 0.5


def test_hold_lead_needs_the_error_inside_the_release_band_and_a_falling_error():
    # 1.5 -> 1.1 (sdot -4: extrapolated 0.3, but 1.1 > 1.0) -> 0.7 (extrapolated |-0.1| = 0.1: hold)
    assert _lead_flags([(1.5, 0.0), (1.1, 0.0), (0.7, 0.0)], hold_lead=0.2) == [False, False, True]
    # a rising error extrapolates away from the band; across it, the norm of the extrapolation counts
    assert not any(_lead_flags([(0.6, 0.0), (0.7, 0.0), (0.8, 0.0)], hold_lead=0.2))
    assert _lead_flags([(0.0, 0.9), (0.0, 0.6)], hold_lead=0.2) == [False, True]  # 0.6 - 0.6 = 0
    assert not any(_lead_flags([(0.0, 0.9), (0.0, 0.6)], hold_lead=0.4))  # 0.6 - 1.2: |-0.6| > 0.5


def test_hold_lead_bounds_are_inclusive():
    # exact binary values (dt = 0.125): 1.5 -> 1.0 is sdot = -4 /s, a 0.125 s lead extrapolates to 0.5
    exact = {"control_dt": 0.125, "hold_lead": 0.125}
    # the extrapolation exactly on hold_band holds (release 2.0, far above the error)
    assert _lead_flags([(1.5, 0.0), (1.0, 0.0)], release_band=2.0, **exact) == [False, True]
    # the error exactly on release_band still may (a 0.25 s lead: extrapolated to 0)
    assert _lead_flags([(1.5, 0.0), (1.0, 0.0)], control_dt=0.125, hold_lead=0.25) == [False, True]


# ---------------------------------------------------------------- the return rule
def test_return_rule_at_ratio_one_goes_home_and_holds_there_if_home_was_inside_the_release_band():
    # the error rises above max(return_band, 1 x its smallest value): the grippers go back to where it was
    # smallest (here one step back, inside the speed limit), then hold, as home's error is inside the release band
    ctrl = RLS(initial_jacobian=SELECT, return_ratio=1.0, return_band=0.5, hold_band=0.0, release_band=0.8,
               stall_hold=0.0, derivative_tau=0.0, gain=1.0)  # fmt: skip
    e = lambda norm: np.r_[0.6 * norm, 0.8 * norm, np.zeros(8)]  # noqa: E731
    ctrl.predict(obs(e(0.7)))
    a2, _ = ctrl.predict(obs(e(0.6)))  # the smallest error: home is the displacement before this command
    assert ctrl.returning is False and not ctrl.holding and np.any(a2 != 0.0)
    a3, _ = ctrl.predict(obs(e(0.65)))  # 0.65 > max(0.5, 1.0 x 0.6): back by the last command, home at once
    np.testing.assert_allclose(a3, -a2, rtol=1e-6)
    assert ctrl.returns_left == 1 and ctrl.returning is False and ctrl.holding is True
    a4, _ = ctrl.predict(obs(e(0.65)))
    np.testing.assert_array_equal(a4, np.zeros(6))
    # a home outside the release band: back home, then the law resumes
    ctrl = RLS(initial_jacobian=SELECT, return_ratio=1.0, return_band=0.5, hold_band=0.0, release_band=0.55,
               stall_hold=0.0, derivative_tau=0.0, gain=1.0)  # fmt: skip
    ctrl.predict(obs(e(0.7)))
    ctrl.predict(obs(e(0.6)))
    ctrl.predict(obs(e(0.65)))
    assert ctrl.returns_left == 1 and ctrl.returning is False and ctrl.holding is False


# ---------------------------------------------------------------- the goal ramp
def _ramp_policy(**kwargs):
    kw = {"initial_jacobian": SELECT, "hold_band": 0.5, "release_band": 1.0, "stall_hold": 0.0, "hold_lead": 0.0,
          "derivative_tau": 0.0, "velocity_limits": np.full(6, 10.0), "control_dt": 0.1, "goal_ramp": 0.4,
          **kwargs}  # fmt: skip
    return RLS(**kw)


def test_goal_ramp_servos_on_a_reference_that_moves_to_the_goal_in_goal_ramp_seconds():
    # s held at s0 (||s0 - s_d|| = 1): the law starts at k0 = 0, then e1 = s - s_ref with s_ref = s_d + share (s0 - s_d)
    # and share = 1 - k dt / goal_ramp = 0.75, 0.5, 0.25 at k = 1, 2, 3; from k = 4 the goal itself
    ctrl = _ramp_policy()
    s0 = np.r_[0.6, 0.8, np.zeros(8)]
    norms, flags, moving = [], [], []
    for _ in range(6):
        a, _ = ctrl.predict(obs(s0))
        norms.append(float(np.linalg.norm(ctrl.e1)))
        flags.append(ctrl.holding)
        moving.append(bool(np.any(a != 0.0)))
    np.testing.assert_allclose(norms, [1.0, 0.25, 0.5, 0.75, 1.0, 1.0], rtol=1e-6)
    # 0.25 and 0.5 lie inside the 0.5 hold band: no hold while the reference moves, and none at the goal's 1.0
    assert flags == [False] * 6 and all(moving)
    # off (the default): e1 is s - s_d at every step
    ctrl = _ramp_policy(goal_ramp=0.0)
    for _ in range(3):
        ctrl.predict(obs(s0))
        assert float(np.linalg.norm(ctrl.e1)) == pytest.approx(1.0)


def test_goal_ramp_keeps_the_return_rule_off_until_the_reference_arrives():
    # held still, the error on the ramp rises 0.25 -> 0.5 -> 0.75, which would send a return rule at ratio 1 home
    ctrl = _ramp_policy(return_ratio=1.0, return_band=0.0, goal_ramp=0.4)
    s0 = np.r_[0.6, 0.8, np.zeros(8)]
    for _ in range(4):
        ctrl.predict(obs(s0))
        assert not ctrl.returning and ctrl.returns_left == ctrl.return_limit
    # on arrival home is forgotten: the rule measures from the goal's own error from there (1.2 here, above the
    # 1.0 of the law's first step, which would otherwise send it back at once)
    ctrl.predict(obs(1.2 * s0))
    assert not ctrl.returning and ctrl.returns_left == ctrl.return_limit
    assert ctrl._home_err == pytest.approx(1.2)


def test_goal_ramp_restarts_with_the_episode():
    ctrl = _ramp_policy()
    s0 = np.r_[0.6, 0.8, np.zeros(8)]
    for _ in range(5):
        ctrl.predict(obs(s0))
    ctrl.predict(obs(s0), episode_start=True)  # a new episode: k0 = 0 again, the ramp starts from here
    ctrl.predict(obs(s0))
    assert float(np.linalg.norm(ctrl.e1)) == pytest.approx(0.25)


# ---------------------------------------------------------------- the median window's displacement change
def test_median_window_dr_is_the_change_of_the_median_displacement():
    # with w = 3 the estimator's dr is median(r_{k-2..k}) - median(r_{k-3..k-1}) (fewer samples at the start),
    # not the last command times dt; with w = 1 it is the last command times dt (zero at the first step)
    for w in (3, 1):
        ctrl = RLS(initial_jacobian=SELECT, median_window=w, response_lag=0.0, hold_band=0.0, release_band=0.0,
                   stall_hold=0.0, return_ratio=0.0)  # fmt: skip
        rng = np.random.default_rng(3)
        r, history, previous, u_last = np.zeros(6), [], None, np.zeros(6)
        for k in range(8):
            history.append(r.copy())
            med = np.median(np.asarray(history[-w:]), axis=0)
            a, _ = ctrl.predict(obs(rng.uniform(-0.5, 0.5, 10)))
            first = previous is None
            expected = u_last * DT if w == 1 else (np.zeros(6) if first else med - previous)
            np.testing.assert_allclose(ctrl.dr, expected, rtol=1e-12, atol=1e-15, err_msg=f"w={w} k={k}")
            previous, u_last = med, a.astype(np.float64) * LIMITS
            r = r + u_last * DT
