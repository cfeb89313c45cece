"""Estimators and filters against closed-form answers."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.controllers import (
    KalmanEstimator,
    LevantDifferentiator,
    LowPass,
    LowPassDifferentiator,
    RLSEstimator,
    fit_jacobian_least_squares,
    lowpass_alpha,
)

P, N = 10, 6


def _data(seed: int, steps: int, noise: float = 0.01):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(P, N))
    dR = rng.normal(size=(steps, N))
    dS = dR @ J.T + noise * rng.normal(size=(steps, P))
    return J, dS, dR


@pytest.mark.parametrize("with_prior", [False, True])
def test_rls_equals_weighted_batch_least_squares(with_prior):
    lam, p0, k = 0.97, 100.0, 200
    J_true, dS, dR = _data(0, k)
    J0 = np.random.default_rng(1).normal(size=(P, N)) if with_prior else np.zeros((P, N))
    est = RLSEstimator(P, N, forgetting=lam, p0=p0, trace_max=np.inf, min_step=0.0)
    est.reset(J0)
    for ds, dr in zip(dS, dR, strict=True):
        assert est.update(ds, dr)
    # argmin sum_i lam^(k-i) ||ds_i - J dr_i||^2 + lam^k/p0 ||J - J0||^2, i = 1..k
    w = lam ** np.arange(k - 1, -1, -1)
    reg = lam**k / p0
    info = (dR * w[:, None]).T @ dR + reg * np.eye(N)
    J_batch = np.linalg.solve(info, ((dR * w[:, None]).T @ dS + reg * J0.T)).T
    np.testing.assert_allclose(est.jacobian, J_batch, rtol=0, atol=1e-10)
    np.testing.assert_allclose(est.covariance, np.linalg.inv(info), rtol=1e-8, atol=1e-10)
    assert np.linalg.norm(est.jacobian - J_true) < 0.05 * np.linalg.norm(J_true)


@pytest.mark.parametrize("direction", ["zero", "constant"])
def test_rls_covariance_bounded_without_excitation(direction):
    est = RLSEstimator(P, N, forgetting=0.95, p0=1e4, trace_max=6e5)
    rng = np.random.default_rng(2)
    d = rng.normal(size=N) * 1e-3
    for _ in range(10_000):
        dr = np.zeros(N) if direction == "zero" else d
        est.update(d @ np.ones((N, P)) + 1e-4 * rng.normal(size=P), dr)
        assert np.trace(est.covariance) <= 6e5 * (1 + 1e-12)
    assert np.isfinite(est.covariance).all() and np.isfinite(est.jacobian).all()
    assert np.all(np.linalg.eigvalsh(est.covariance) > -1e-6)
    if direction == "zero":
        assert est.n_updates == 0
        np.testing.assert_array_equal(est.covariance, 1e4 * np.eye(N))
    else:  # unexcited directions wound up 1/lambda per step until the clamp held them
        assert np.trace(est.covariance) == pytest.approx(6e5, rel=1e-9)


def test_rls_skips_tiny_and_nonfinite_steps():
    est = RLSEstimator(P, N, min_step=1e-6)
    assert not est.update(np.ones(P), np.full(N, 1e-8))
    assert not est.update(np.full(P, np.nan), np.ones(N))
    np.testing.assert_array_equal(est.jacobian, np.zeros((P, N)))


def test_fit_jacobian_least_squares_exact_and_rank_deficient():
    J, _, dR = _data(3, 30, noise=0.0)
    np.testing.assert_allclose(fit_jacobian_least_squares(dR @ J.T, dR), J, atol=1e-10)
    dR0 = dR.copy()
    dR0[:, 2] = 0.0  # axis 2 never excited: minimum-norm solution has a zero column
    J_fit = fit_jacobian_least_squares(dR0 @ J.T, dR0)
    np.testing.assert_allclose(J_fit[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.delete(J_fit, 2, axis=1), np.delete(J, 2, axis=1), atol=1e-10)
    ridge = fit_jacobian_least_squares(dR @ J.T, dR, ridge=1e-3)
    np.testing.assert_allclose(ridge, J, atol=1e-3)


def test_fit_jacobian_least_squares_validates():
    with pytest.raises(ValueError, match="dS"):
        fit_jacobian_least_squares(np.ones(3), np.ones((3, 2)))
    with pytest.raises(ValueError, match="dR"):
        fit_jacobian_least_squares(np.ones((3, 2)), np.ones((4, 2)))
    with pytest.raises(ValueError, match="ridge"):
        fit_jacobian_least_squares(np.ones((3, 2)), np.ones((3, 2)), ridge=-1.0)


def test_kalman_scalar_random_walk_reaches_riccati_steady_state():
    q, r = 0.01, 0.04
    kf = KalmanEstimator(1, 1, process_noise=q, measurement_noise=r, p0=5.0)
    rng = np.random.default_rng(4)
    for _ in range(300):
        kf.update(rng.normal(size=1), np.ones(1))
    # P = (P + q) r / (P + q + r)  <=>  P^2 + q P - q r = 0
    p_ss = (-q + np.sqrt(q * q + 4 * q * r)) / 2
    assert kf.block_covariance[0, 0] == pytest.approx(p_ss, rel=1e-12)


def test_kalman_matches_dense_60_state_filter():
    q, r, p0 = 1e-3, 1e-2, 2.0
    kf = KalmanEstimator(P, N, process_noise=q, measurement_noise=r, p0=p0, trace_max=np.inf)
    x = np.zeros(P * N)
    Pd = p0 * np.eye(P * N)
    _, dS, dR = _data(5, 40)
    for ds, dr in zip(dS, dR, strict=True):
        kf.update(ds, dr)
        Pm = Pd + q * np.eye(P * N)
        H = np.kron(np.eye(P), dr[None, :])  # ds = (I_p kron dr^T) vec(J), row-major vec
        S = H @ Pm @ H.T + r * np.eye(P)
        K = Pm @ H.T @ np.linalg.inv(S)
        x = x + K @ (ds - H @ x)
        Pd = (np.eye(P * N) - K @ H) @ Pm
    np.testing.assert_allclose(kf.state, x, atol=1e-9)
    np.testing.assert_allclose(kf.jacobian.reshape(-1), x, atol=1e-9)
    np.testing.assert_allclose(kf.covariance, Pd, atol=1e-9)


def test_kalman_converges_on_linear_plant_with_excitation():
    rng = np.random.default_rng(6)
    J = rng.normal(0, 2.0, size=(P, N))
    kf = KalmanEstimator(P, N, process_noise=1e-6, measurement_noise=1e-8)
    for _ in range(1500):
        dr = rng.normal(0, 2e-3, size=N)
        kf.update(J @ dr + 1e-4 * rng.normal(size=P), dr)
    assert np.linalg.norm(kf.jacobian - J) / np.linalg.norm(J) < 0.02


def test_kalman_covariance_bounded_without_excitation():
    kf = KalmanEstimator(P, N, process_noise=1.0, trace_max=60.0)
    for _ in range(10_000):
        assert not kf.update(np.ones(P), np.zeros(N))
    assert np.trace(kf.block_covariance) <= 60.0 * (1 + 1e-12)


@pytest.mark.parametrize("cls", [RLSEstimator, KalmanEstimator])
def test_estimator_arguments(cls):
    with pytest.raises(TypeError):
        cls(P, N, forgeting=0.9)
    with pytest.raises(ValueError, match="n_features"):
        cls(0, N)
    with pytest.raises(ValueError, match="p0"):
        cls(P, N, p0=-1.0)
    est = cls(P, N)
    with pytest.raises(ValueError, match="ds"):
        est.update(np.ones(P + 1), np.ones(N))
    with pytest.raises(ValueError, match="dr"):
        est.update(np.ones(P), np.ones(N - 1))
    with pytest.raises(ValueError, match="jacobian"):
        est.reset(np.ones((N, P)))
    with pytest.raises(ValueError, match="forgetting"):
        RLSEstimator(P, N, forgetting=1.5)
    with pytest.raises(ValueError, match="measurement_noise"):
        KalmanEstimator(P, N, measurement_noise=0.0)


# ---------------------------------------------------------------- filters
def test_lowpass_differentiator_on_a_ramp_converges_to_the_slope():
    dt, tau = 1 / 30, 0.2
    d = LowPassDifferentiator(dt, tau)
    out = [d.update(np.array([0.7 * k * dt, -2.0])) for k in range(200)]
    np.testing.assert_allclose(out[0], 0.0)
    a = lowpass_alpha(dt, tau)
    # y_k = slope (1 - (1 - a)^k): the first-order step response
    np.testing.assert_allclose(out[10][0], 0.7 * (1 - (1 - a) ** 10), rtol=1e-12)
    np.testing.assert_allclose(out[-1], [0.7, 0.0], atol=1e-10)


def test_lowpass_differentiator_noise_matches_design_formula():
    dt, tau, sigma = 1 / 30, 0.2, 0.0013
    a = lowpass_alpha(dt, tau)
    x = np.random.default_rng(7).normal(0, sigma, size=(20_000, 10))
    d = LowPassDifferentiator(dt, tau)
    y = np.array([d.update(xi) for xi in x])[200:]
    expected = sigma * a / dt * np.sqrt(1 + a / (2 - a))
    assert np.std(y) == pytest.approx(expected, rel=0.05)
    assert np.std(y) < 0.15 * np.sqrt(2) * sigma / dt  # far below the raw difference


def test_lowpass_and_validation():
    lp = LowPass(0.1, 0.0)
    np.testing.assert_allclose(lp.update(np.ones(2)), 1.0)
    np.testing.assert_allclose(lp.update(np.zeros(2)), 0.0)
    with pytest.raises(ValueError, match="tau"):
        LowPassDifferentiator(0.1, -1.0)
    with pytest.raises(ValueError, match="dt"):
        LowPass(0.0, 1.0)
    with pytest.raises(ValueError, match="lipschitz"):
        LevantDifferentiator(0.01, 0.0)


def test_levant_differentiator_tracks_derivatives_of_a_sine():
    dt = 1e-3
    lev = LevantDifferentiator(dt, lipschitz=2.0)
    t = np.arange(0, 6, dt)
    est = np.array([lev.update(np.array([np.sin(tk)])) for tk in t])
    late = t > 3
    assert np.max(np.abs(est[late, 0, 0] - np.cos(t[late]))) < 0.02
    assert np.max(np.abs(est[late, 1, 0] + np.sin(t[late]))) < 0.2


# ---------------------------------------------------------------- arguments (shapeservo_gym.validation's rule)
NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("cls", [RLSEstimator, KalmanEstimator])
@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"n_features": True}, TypeError, "n_features"),
        ({"n_inputs": 6.0}, TypeError, "n_inputs"),
        ({"n_inputs": 0}, ValueError, "n_inputs"),
        ({"p0": True}, TypeError, "p0"),
        ({"p0": NAN}, ValueError, "p0"),
        ({"p0": INF}, ValueError, "p0"),
        ({"trace_max": "1e5"}, TypeError, "trace_max"),
        ({"trace_max": 0.0}, ValueError, "trace_max"),
        ({"trace_max": NAN}, ValueError, "trace_max"),
        ({"min_step": True}, TypeError, "min_step"),
        ({"min_step": -1e-6}, ValueError, "min_step"),
        ({"min_step": INF}, ValueError, "min_step"),
    ],
)
def test_estimator_arguments_follow_the_rule(cls, kwargs, error, name):
    with pytest.raises(error, match=f"^{name} "):
        cls(**{"n_features": P, "n_inputs": N, **kwargs})


@pytest.mark.parametrize(
    ("call", "error", "name"),
    [
        (lambda: RLSEstimator(P, N, forgetting=True), TypeError, "forgetting"),
        (lambda: RLSEstimator(P, N, forgetting=NAN), ValueError, "forgetting"),
        (lambda: RLSEstimator(P, N, forgetting=0.0), ValueError, "forgetting"),
        (lambda: KalmanEstimator(P, N, process_noise=True), TypeError, "process_noise"),
        (lambda: KalmanEstimator(P, N, process_noise=-1.0), ValueError, "process_noise"),
        (lambda: KalmanEstimator(P, N, measurement_noise="4e-6"), TypeError, "measurement_noise"),
        (lambda: RLSEstimator(P, N).update(np.ones(P, complex), np.ones(N)), TypeError, "ds"),
        (lambda: KalmanEstimator(P, N).update(np.ones(P), np.ones(N, bool)), TypeError, "dr"),
        (lambda: RLSEstimator(P, N).reset(np.zeros((P, N), complex)), TypeError, "jacobian"),
        (lambda: KalmanEstimator(P, N).reset(np.full((P, N), NAN)), ValueError, "jacobian"),
        (lambda: RLSEstimator(P, N).reset(None, np.eye(N + 1)), ValueError, "covariance"),
        (lambda: fit_jacobian_least_squares(np.ones((3, 2), complex), np.ones((3, 2))), TypeError, "dS"),
        (lambda: fit_jacobian_least_squares(np.ones((3, 2)), np.ones((3, 2), bool)), TypeError, "dR"),
        (lambda: fit_jacobian_least_squares(np.full((3, 2), NAN), np.ones((3, 2))), ValueError, "dS"),
        (lambda: fit_jacobian_least_squares(np.ones((3, 2)), np.ones((3, 2)), ridge=True), TypeError, "ridge"),
        (lambda: fit_jacobian_least_squares(np.ones((3, 2)), np.ones((3, 2)), ridge=NAN), ValueError, "ridge"),
        (lambda: lowpass_alpha(True, 0.1), TypeError, "dt"),
        (lambda: lowpass_alpha(0.1, "0"), TypeError, "tau"),
        (lambda: lowpass_alpha(NAN, 0.1), ValueError, "dt"),
        (lambda: LowPass(0.1, INF), ValueError, "tau"),
        (lambda: LowPassDifferentiator(True, 0.1), TypeError, "dt"),
        (lambda: LevantDifferentiator(0.01, True), TypeError, "lipschitz"),
        (lambda: LevantDifferentiator(NAN, 1.0), ValueError, "dt"),
        (lambda: LowPass(0.1, 0.0).update(np.ones(2, complex)), TypeError, "x"),
        (lambda: LevantDifferentiator(0.01, 1.0).update(["1"]), TypeError, "x"),
    ],
)
def test_estimator_and_filter_arguments_follow_the_rule(call, error, name):
    with pytest.raises(error, match=f"^{name} "):
        call()


def test_nonfinite_samples_are_still_skipped_not_rejected():
    """ds, dr and a filter's input are checked for type and shape only: a NaN sample is skipped, not an error."""
    for est in (RLSEstimator(P, N), KalmanEstimator(P, N)):
        assert est.update(np.full(P, np.nan), np.ones(N)) is False
    assert np.isnan(LowPass(0.1, 0.0).update(np.array([np.nan]))).all()  # the filters pass NaN through
