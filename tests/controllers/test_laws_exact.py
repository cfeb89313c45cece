"""The four laws step by step against the paper's equations, with every signal computed by hand.

Written for the mutation run (docs/testing.md). With ``derivative_tau = 0`` the derivative filter is a raw
difference (``alpha = 1``), so every signal of :mod:`baselines.controllers.base` follows from the observed
features and the applied velocities alone: ``sdot_k = (s_k - s_{k-1}) / dt``, ``sddot_k = (sdot_k - sdot_{k-1})
/ dt``, ``u_f = u_{k-1}``, ``udot = (u_{k-1} - u_{k-2}) / dt`` (zeros before the first sample). The tests
rebuild them from the inputs and check the law's output (eq10, eq25, ``-k J^+ e1``) and one step of the Jacobian
laws (eq15, eq31, eq49) against the formulas, not against the code's intermediate values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.controllers import FTSMC, LKF, LSMC, RLS, sig
from baselines.controllers.sliding_mode import _switch

DT = 0.5
LIMITS = np.full(6, 1e3)  # far above every command here: no saturation
SELECT = np.vstack((np.eye(6), np.zeros((4, 6))))  # J = [I; 0]: J^+ b = b[:6]
S_D = np.zeros(10)
# three observed feature vectors (exact in float32), e1 = s - s_d = s
S0 = np.array([0.5, -0.25, 0.375, -0.5, 0.125, 0.25, -0.375, 0.0625, 0.1875, -0.125])
S1 = S0 + np.array([0.125, 0.0625, -0.125, 0.25, -0.0625, 0.125, 0.0, 0.03125, -0.0625, 0.125])
S2 = S1 + np.array([0.25, -0.125, 0.0625, 0.0625, 0.125, -0.25, 0.125, 0.0, 0.0625, -0.03125])


def obs(s):
    return {"achieved_goal": np.asarray(s, np.float32), "desired_goal": S_D.astype(np.float32)}


def make(cls, **kwargs):
    base = {
        "control_dt": DT,
        "velocity_limits": LIMITS,
        "initial_jacobian": SELECT,
        "derivative_tau": 0.0,
        "hold_band": 0.0,
        "release_band": 0.0,
        "damping": 0.0,
    }
    base.update(kwargs)
    return cls(**base)


def run(ctrl, states):
    """Feed the observations; return the applied velocities (the env's u_k)."""
    applied = []
    for s in states:
        ctrl.predict(obs(s))
        applied.append(ctrl.last_velocity)
    return applied


def raw_signals(states):
    """sdot and sddot of the last state by raw differences (zeros before the first sample)."""
    sdot = [np.zeros(10)] + [(b - a) / DT for a, b in zip(states[:-1], states[1:])]
    sddot = [np.zeros(10)] + [(b - a) / DT for a, b in zip(sdot[:-1], sdot[1:])]
    return sdot[-1], sddot[-1]


# ------------------------------------------------------------------------------------------------ control laws
@pytest.mark.parametrize("cls", [RLS, LKF])
def test_visual_servo_first_command_is_minus_gain_pinv_e1(cls):
    u0 = run(make(cls), [S0])[0]
    np.testing.assert_allclose(u0, -2.0 * S0[:6], rtol=1e-6)  # default gain k = 2 (1/s)
    u0 = run(make(cls, gain=0.5), [S0])[0]
    np.testing.assert_allclose(u0, -0.5 * S0[:6], rtol=1e-6)


def test_lsmc_law_eq10_with_rates():
    K1 = np.arange(1.0, 11.0)  # a diagonal gain, different per feature
    ctrl = make(LSMC, k1=K1, u_min=1e9)  # u_min: the J law never runs, J stays [I; 0]
    u = run(ctrl, [S0, S1, S2])[-1]
    sdot, sddot = raw_signals([S0, S1, S2])
    sigma1 = K1 * S2 + sdot  # eq8 with e1dot = sdot
    b = (-sigma1 - sddot) / K1  # eq10: J^+ K1^{-1} (-sigma1 + K1 sd_dot - e1ddot), sd_dot = 0
    np.testing.assert_allclose(ctrl.sigma1, sigma1, rtol=1e-6)
    np.testing.assert_allclose(u, b[:6], rtol=1e-5)


@pytest.mark.parametrize("phi1", [0.2, 0.0])  # tanh boundary layer, and the exact sign
def test_ftsmc_law_eq25_with_rates(phi1):
    par = {"a1": 0.3, "b1": 0.7, "p1": 1.3, "q1": 2.5, "eps1": 0.4, "phi1": phi1}
    ctrl = make(FTSMC, u_min=1e9, **par)
    u = run(ctrl, [S0, S1, S2])[-1]
    sdot, sddot = raw_signals([S0, S1, S2])
    e1 = S2
    sigma1 = e1 + 0.3 * np.abs(sdot) ** 1.3 * np.sign(sdot) + 0.7 * np.abs(e1) ** 2.5 * np.sign(e1)  # eq23a
    switch = np.tanh(sigma1 / phi1) if phi1 else np.sign(sigma1)
    b = (
        -0.3 * 1.3 * np.abs(sdot) ** 0.3 * sddot - 0.4 * switch - 0.7 * 2.5 * np.abs(e1) ** 1.5 * sdot
    )  # eq25 with sd_dot = 0
    np.testing.assert_allclose(ctrl.sigma1, sigma1, rtol=1e-6)
    np.testing.assert_allclose(u, b[:6], rtol=1e-5, atol=1e-9)


def test_ftsmc_first_command_uses_this_steps_surface():
    # at the first control step the J law does not run: the law must still compute sigma1 from e1 itself
    ctrl = make(FTSMC, phi1=0.0)
    u0 = run(ctrl, [S0])[0]
    sigma1 = S0 + FTSMC().b1 * np.abs(S0) ** 2 * np.sign(S0)  # sdot = 0
    np.testing.assert_allclose(u0, -0.4 * np.sign(sigma1[:6]), rtol=1e-6)


@pytest.mark.parametrize("k", [3.0, 2.5, 0.75])  # next to the fast paths 2, 1.5, 1 and 0.5
def test_sig_general_powers(k):
    x = np.array([-2.0, -0.5, 0.0, 0.5, 2.0])
    np.testing.assert_allclose(sig(x, k), np.sign(x) * np.abs(x) ** k, rtol=1e-12)


def test_switch_with_zero_layer_is_the_sign():
    x = np.array([-3.0, -1e-9, 0.0, 1e-9, 3.0])
    np.testing.assert_array_equal(_switch(x, 0.0), [-1.0, -1.0, 0.0, 1.0, 1.0])
    np.testing.assert_allclose(_switch(x, 2.0), np.tanh(x / 2.0))


# ------------------------------------------------------------------------------------------------ documented defaults
def test_documented_defaults_of_the_laws():
    lsmc = LSMC()
    np.testing.assert_array_equal(lsmc.K1, 10.0 * np.eye(10))
    np.testing.assert_array_equal(lsmc.K2, 10.0 * np.eye(10))
    ftsmc = FTSMC()
    assert (ftsmc.a1, ftsmc.b1, ftsmc.a2, ftsmc.b2) == (0.02, 0.5, 0.02, 0.5)
    assert (ftsmc.p1, ftsmc.p2, ftsmc.q1, ftsmc.q2) == (1.5, 1.5, 2.0, 2.0)
    assert (ftsmc.eps1, ftsmc.eps2, ftsmc.phi1, ftsmc.phi2) == (0.4, 0.05, 0.2, 0.02)
    for law in (lsmc, ftsmc):
        assert (law.chi, law.gamma, law.beta0) == (1e-3, 1.0, 1e-3)
        assert (law.u_min, law.u_reg, law.sigma2_min, law.sigma2_damping) == (1e-3, 0.06, 1e-6, 0.2)
        assert law.max_jacobian_step == 0.05
    for cls in (RLS, LKF, LSMC, FTSMC):  # the hold band of SPEC section 8 (from_env: 0.6 and 0.9 x tolerance)
        assert (cls().hold_band, cls().release_band) == (0.018, 0.027)
    for cls in (RLS, LKF):
        assert cls().gain == 2.0
    rls, lkf = RLS(), LKF()
    assert (rls.estimator.forgetting, rls.estimator.p0, rls.estimator.min_step) == (0.99, 1e4, 1e-6)
    assert rls.estimator.trace_max == 6e5
    assert (lkf.estimator.process_noise, lkf.estimator.measurement_noise, lkf.estimator.p0) == (1e-3, 4e-6, 1e2)
    assert lkf.estimator.min_step == 1e-6 and lkf.estimator.trace_max == 6e3


def test_estimator_options_reach_the_estimator():
    rls = RLS(forgetting=0.9, p0=5.0, trace_max=40.0, min_step=0.01)
    assert (rls.estimator.forgetting, rls.estimator.p0, rls.estimator.trace_max) == (0.9, 5.0, 40.0)
    assert rls.estimator.min_step == 0.01 and rls.estimator.jacobian.shape == (10, 6)
    lkf = LKF(process_noise=0.1, measurement_noise=0.2, p0=3.0, trace_max=30.0, min_step=0.02)
    est = lkf.estimator
    assert (est.process_noise, est.measurement_noise, est.p0, est.trace_max, est.min_step) == (
        0.1,
        0.2,
        3.0,
        30.0,
        0.02,
    )
    assert est.jacobian.shape == (10, 6)


# ------------------------------------------------------------------------------------------------ Jacobian laws
def _first_adaptation(ctrl):
    """Run steps 0 and 1; return (u0 applied, J0, J1) and the step-1 signals rebuilt by hand."""
    u0 = run(ctrl, [S0])[0]
    J0 = ctrl.jacobian
    run(ctrl, [S1])
    sdot = (S1 - S0) / DT
    sig_ = {
        "sdot": sdot,
        "sddot": sdot / DT,
        "u": u0,  # u_f = u_0
        "udot": u0 / DT,
        "e2": sdot - J0 @ u0,  # e2_0 = 0 (no motion yet)
    }
    sig_["e2dot"] = sig_["e2"] / DT
    sig_["e2ddot"] = sig_["e2dot"] / DT
    return u0, J0, ctrl.jacobian, sig_


def _pinv_times(sigma2, c, damping):
    return sigma2 * c / max(sigma2 @ sigma2, damping**2, DT * c)


LAW_KW = {"u_min": 0.0, "sigma2_min": 0.0, "max_jacobian_step": 1e9, "chi": 0.5, "gamma": 0.5, "beta0": 0.25}


@pytest.mark.parametrize("u_reg", [0.0, 5.0])  # u^+ = u / ||u||^2, and regularised below u_reg
@pytest.mark.parametrize("damping", [0.2, 50.0])  # sigma2^{T+}: ||sigma2||^2 dominates, then the damping
def test_lsmc_jacobian_law_eq15_one_step(u_reg, damping):
    K2 = np.linspace(2.0, 4.0, 10)
    ctrl = make(LSMC, k2=K2, u_reg=u_reg, sigma2_damping=damping, **LAW_KW)
    u, J0, J1, g = _first_adaptation(ctrl)
    nu2 = u @ u
    tnu = math.tanh(nu2 / 0.5) * nu2
    beta = 0.25 + DT * (tnu - 0.5 * 0.25)  # eq49, one Euler step
    assert ctrl.beta_hat == pytest.approx(beta, rel=1e-9)
    sigma2 = K2 * g["e2"] + g["e2dot"]  # eq8
    np.testing.assert_allclose(ctrl.sigma2, sigma2, rtol=1e-9)
    varpi = -sigma2 - g["e2ddot"] - _pinv_times(sigma2, tnu * beta, damping)
    v = g["sddot"] - J0 @ g["udot"] - varpi / K2  # eq15
    expected = J0 + DT * np.outer(v, u / max(nu2, u_reg**2))
    np.testing.assert_allclose(J1, expected, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("phi2", [0.02, 0.0])
def test_ftsmc_jacobian_law_eq31_one_step(phi2):
    par = {"a1": 0.3, "b1": 0.7, "a2": 0.2, "b2": 0.6, "p2": 1.4, "q2": 2.5, "eps2": 0.3, "phi2": phi2}
    ctrl = make(FTSMC, sigma2_damping=0.2, **par, **LAW_KW)
    u, J0, J1, g = _first_adaptation(ctrl)
    nu2 = u @ u
    tnu = math.tanh(nu2 / 0.5) * nu2
    beta = 0.25 + DT * (tnu - 0.5 * 0.25)
    e2, e2dot, e2ddot = g["e2"], g["e2dot"], g["e2ddot"]
    sigma2 = e2 + 0.2 * sig(e2dot, 1.4) + 0.6 * sig(e2, 2.5)  # eq23a
    np.testing.assert_allclose(ctrl.sigma2, sigma2, rtol=1e-9)
    sigma1 = S1 + 0.3 * sig(g["sdot"], 1.5) + 0.7 * sig(S1, 2.0)
    varpi = _pinv_times(sigma2, tnu * beta + 0.25 * (sigma1 @ sigma1), 0.2)
    switch = np.tanh(sigma2 / phi2) if phi2 else np.sign(sigma2)
    v = (
        g["sddot"]
        - J0 @ g["udot"]
        + 0.3 * switch
        + varpi
        + 0.2 * 1.4 * np.abs(e2dot) ** 0.4 * e2ddot
        + 0.6 * 2.5 * np.abs(e2) ** 1.5 * e2dot
    )  # eq31
    expected = J0 + DT * np.outer(v, u / (u @ u))
    np.testing.assert_allclose(J1, expected, rtol=1e-6, atol=1e-9)


def test_sigma2_pseudo_inverse_regimes():
    ctrl = make(LSMC, sigma2_damping=0.5)
    ctrl.sigma2 = np.full(10, 1.0)  # ||sigma2||^2 = 10 > d^2 = 0.25
    x = ctrl._sigma2_pinv_times(2.0, 10.0)
    assert ctrl.sigma2 @ x == pytest.approx(2.0)  # the pseudo-inverse of the row sigma2^T: sigma2^T x = c
    ctrl.sigma2 = np.full(10, 0.01)  # ||sigma2||^2 = 1e-3 < dt c = 0.05 < d^2 = 0.25: damped, sigma2 c / d^2
    np.testing.assert_allclose(ctrl._sigma2_pinv_times(0.1, 1e-3), ctrl.sigma2 * 0.1 / 0.25)
    # a huge c: one step dt * x never overshoots sigma2 = 0 (x = sigma2 / dt)
    np.testing.assert_allclose(DT * ctrl._sigma2_pinv_times(1e6, 1e-3), ctrl.sigma2)
    ctrl.sigma2_damping = 0.0
    ctrl.sigma2 = np.zeros(10)
    np.testing.assert_array_equal(ctrl._sigma2_pinv_times(0.0, 0.0), np.zeros(10))  # 0 / 0 guarded: 0


@pytest.mark.parametrize("cls", [LSMC, FTSMC])
def test_jacobian_step_is_clamped_relative_to_the_estimate(cls):
    kw = dict(LAW_KW, max_jacobian_step=0.01)
    ctrl = make(cls, **kw)
    _, J0, J1, _ = _first_adaptation(ctrl)
    assert np.linalg.norm(J1 - J0) == pytest.approx(0.01 * np.linalg.norm(J0), rel=1e-9)


@pytest.mark.parametrize("cls", [LSMC, FTSMC])
def test_jacobian_law_skips_small_motions(cls):
    u0 = run(make(cls, **LAW_KW), [S0])[0]
    speed = float(np.linalg.norm(u0))
    for u_min, moves in ((1.01 * speed, False), (0.99 * speed, True)):
        ctrl = make(cls, **dict(LAW_KW, u_min=u_min))
        _, J0, J1, _ = _first_adaptation(ctrl)
        assert bool(np.any(J1 != J0)) is moves


@pytest.mark.parametrize("cls", [LSMC, FTSMC])
def test_jacobian_law_skips_a_small_sliding_variable(cls):
    ctrl = make(cls, **LAW_KW)
    run(ctrl, [S0, S1])
    size = float(np.linalg.norm(ctrl.sigma2))  # ||sigma2|| of the first adaptation
    for sigma2_min, moves in ((1.01 * size, False), (0.99 * size, True)):
        ctrl = make(cls, **dict(LAW_KW, sigma2_min=sigma2_min))
        _, J0, J1, _ = _first_adaptation(ctrl)
        assert bool(np.any(J1 != J0)) is moves


# ------------------------------------------------------------------------------------------------ visual servo start
def _explore(cls, velocities, **kwargs):
    """Impose the exploratory velocities (open loop, observe) on the linear plant s = S0 + J r."""
    J = np.vstack((np.diag([2.0, -1.0, 0.5, 1.5, -0.5, 1.0]), np.full((4, 6), 0.1)))
    ctrl = cls(control_dt=DT, velocity_limits=LIMITS, exploration_steps=1, hold_band=0.0, release_band=0.0, **kwargs)
    r = np.zeros(6)
    for u in velocities:
        ctrl.observe(obs(S0 + J @ r), u)
        r = r + ctrl.last_velocity * DT
    return ctrl, J, r


@pytest.mark.parametrize("cls", [RLS, LKF])
def test_estimator_starts_from_the_exploration_fit_with_its_information(cls):
    rng = np.random.default_rng(3)
    V = rng.normal(scale=0.5, size=(24, 6))  # one exploration (24 steps of 1), imposed
    ctrl, J, r = _explore(cls, V)
    ctrl.observe(obs(S0 + J @ r), np.zeros(6))  # the first control step: J(0), then P0
    est = ctrl.estimator
    np.testing.assert_allclose(est.jacobian, J, atol=1e-4)  # the fit, not zeros
    dR = V * DT  # the applied per-step displacements between the 25 samples
    info = dR.T @ dR
    P0 = np.linalg.inv(info) * (1.0 if cls is RLS else est.measurement_noise)
    cov = est.covariance if cls is RLS else est.block_covariance
    np.testing.assert_allclose(cov, P0, rtol=1e-3)
    assert np.trace(P0) < min(est.trace_max, 6 * est.p0)  # below the cap: not scaled


@pytest.mark.parametrize("cls", [RLS, LKF])
def test_initial_covariance_is_capped_at_n_p0(cls):
    rng = np.random.default_rng(4)
    V = rng.normal(scale=0.5, size=(24, 6))
    p0 = 1e-3 if cls is RLS else 1e-9  # 6 p0 far below trace(scale (sum dr dr^T)^-1)
    ctrl, J, r = _explore(cls, V, p0=p0)
    ctrl.observe(obs(S0 + J @ r), np.zeros(6))
    est = ctrl.estimator
    cov = est.covariance if cls is RLS else est.block_covariance
    assert np.trace(cov) == pytest.approx(6 * p0, rel=1e-9)
    assert np.linalg.eigvalsh(cov).min() > 0.0


@pytest.mark.parametrize("cls", [RLS, LKF])
def test_unexcited_exploration_gives_a_positive_bounded_covariance(cls):
    V = np.zeros((24, 6))
    V[:, 0] = np.tile([1.0, -1.0], 12)  # only the first axis moves
    ctrl, J, r = _explore(cls, V)
    ctrl.observe(obs(S0 + J @ r), np.zeros(6))
    est = ctrl.estimator
    cov = est.covariance if cls is RLS else est.block_covariance
    assert np.linalg.eigvalsh(cov).min() > 0.0  # the unexcited directions get the largest variance, not a negative one
    assert np.trace(cov) == pytest.approx(min(est.trace_max, 6 * est.p0), rel=1e-9)


def test_visual_servo_e2_vanishes_with_the_true_jacobian_on_a_linear_plant():
    # e2 = sdot - J u_f, the prediction error of J: zero on s = s_0 + J r with the matched filters
    J = np.vstack((np.diag([2.0, -1.0, 0.5, 1.5, -0.5, 1.0]), np.full((4, 6), 0.1)))
    ctrl = RLS(control_dt=DT, velocity_limits=LIMITS, initial_jacobian=J, hold_band=0.0, release_band=0.0,
               response_lag=0.0)  # the plain model: this plant has no lag
    r = np.zeros(6)
    s0 = np.full(10, 0.5)
    for _ in range(6):
        ctrl.predict(obs(s0 + J @ r))
        r = r + ctrl.last_velocity * DT
    assert np.linalg.norm(ctrl.sdot) > 1e-2
    assert np.linalg.norm(ctrl.e2) < 1e-4 * np.linalg.norm(ctrl.sdot)


@pytest.mark.parametrize("cls", [RLS, LKF])
def test_without_exploration_the_estimator_starts_from_the_given_jacobian(cls):
    # no exploratory pairs: J(0) = initial_jacobian and P0 = p0 I (even for a tiny measurement noise)
    J = np.vstack((np.diag([2.0, -1.0, 0.5, 1.5, -0.5, 1.0]), np.full((4, 6), 0.1)))
    kw = {} if cls is RLS else {"measurement_noise": 1e-15}
    kw["response_lag"] = 0.0  # the plain model ds = J dr: this plant has no lag
    ctrl = cls(control_dt=DT, velocity_limits=LIMITS, initial_jacobian=J, hold_band=0.0, release_band=0.0, **kw)
    r = np.zeros(6)
    for _ in range(2):  # the first control step, then one estimator update on the exact linear plant
        ctrl.predict(obs(np.full(10, 0.5) + J @ r))
        r = r + ctrl.last_velocity * DT
        if ctrl.estimator.n_updates == 0:
            cov = ctrl.estimator.covariance if cls is RLS else ctrl.estimator.block_covariance
            np.testing.assert_allclose(cov, ctrl.estimator.p0 * np.eye(6))
    ctrl.predict(obs(np.full(10, 0.5) + J @ r))
    assert ctrl.estimator.n_updates >= 1
    np.testing.assert_allclose(ctrl.jacobian, J, atol=1e-3)  # an exact pair keeps the exact J
