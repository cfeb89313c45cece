"""Metrics against closed-form answers."""

from __future__ import annotations

import timeit

import numpy as np
import pytest

from shapeservo_gym.metrics import (
    contour_distance,
    convergence_steps,
    decay_time,
    e2_norm,
    iae,
    relative_jacobian_error,
    settling_time,
    summarize_episode,
    t1_curve,
)

DT = 1 / 30


def exponential(e0=0.5, tau=0.7, steps=600):
    t = np.arange(steps) * DT
    return e0 * np.exp(-t / tau), t


def test_exponential_decay_closed_forms():
    e0, tau = 0.5, 0.7
    e, _ = exponential(e0, tau)
    assert decay_time(e, DT) == pytest.approx(tau * np.log(10), abs=DT)
    # from 0.1 e0 down to 0.01: tau ln(0.1 e0 / 0.01)
    assert settling_time(e, DT, 0.01) == pytest.approx(tau * np.log(0.1 * e0 / 0.01), abs=DT)
    assert iae(e, DT) == pytest.approx(e0 * tau, abs=e0 * DT)
    # the rectangle sum exactly: e0 dt / (1 - exp(-dt / tau)) (minus the tail)
    exact = e0 * DT * (1 - np.exp(-600 * DT / tau)) / (1 - np.exp(-DT / tau))
    assert iae(e, DT) == pytest.approx(exact, rel=1e-12)
    assert convergence_steps(e, 0.02) == int(np.ceil(tau * np.log(e0 / 0.02) / DT))


def test_never_reached():
    e = np.full(50, 0.3)
    assert convergence_steps(e, 0.02) == 50
    assert decay_time(e, DT) is None
    assert settling_time(e, DT) is None
    e_slow = np.linspace(1.0, 0.05, 50)  # decays below 10 % but never to 0.01
    assert decay_time(e_slow, DT) is not None
    assert settling_time(e_slow, DT) is None


def test_vectors_and_norms_agree():
    rng = np.random.default_rng(0)
    E = rng.normal(size=(40, 10)) * np.exp(-np.arange(40) / 5)[:, None]
    n = np.linalg.norm(E, axis=1)
    assert iae(E, DT) == pytest.approx(iae(n, DT))
    assert convergence_steps(E, 0.5) == convergence_steps(n, 0.5)


def test_zero_initial_error():
    assert decay_time(np.zeros(5), DT) == 0.0
    assert settling_time(np.zeros(5), DT) == 0.0
    assert convergence_steps(np.zeros(5), 0.0) == 0


def linear_trajectory(seed=1, T=60):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(10, 6))
    U = rng.normal(0, 0.05, size=(T, 6))
    S = np.zeros((T, 10))
    S[0] = rng.normal(size=10)
    for k in range(T - 1):
        S[k + 1] = S[k] + J @ U[k] * DT
    return S, U, J


def test_t1_and_e2_vanish_for_the_true_jacobian():
    S, U, J = linear_trajectory()
    np.testing.assert_allclose(t1_curve(S, U, J, DT), 0.0, atol=1e-12)
    np.testing.assert_allclose(t1_curve(S, U[:-1], np.broadcast_to(J, (60, 10, 6)), DT), 0.0, atol=1e-12)
    np.testing.assert_allclose(e2_norm(S, U, J, DT), 0.0, atol=1e-10)
    assert t1_curve(S, U, J, DT).shape == (60,)
    assert e2_norm(S, U, J, DT).shape == (59,)


def test_t1_integrates_a_constant_jacobian_error():
    S, U, J = linear_trajectory()
    D = np.zeros_like(J)
    D[0, 0] = 0.5
    t1 = t1_curve(S, U, J + D, DT)
    expected = np.abs(np.concatenate(([0.0], np.cumsum(0.5 * U[:-1, 0] * DT))))
    np.testing.assert_allclose(t1, expected, atol=1e-12)
    np.testing.assert_allclose(e2_norm(S, U, J + D, DT), np.abs(0.5 * U[:-1, 0]), atol=1e-10)


def test_relative_jacobian_error():
    J = np.arange(60.0).reshape(10, 6)
    assert relative_jacobian_error(J, J) == 0.0
    assert relative_jacobian_error(2 * J, J) == pytest.approx(1.0)
    assert relative_jacobian_error(np.zeros((10, 6)), np.zeros((10, 6))) == 0.0
    assert relative_jacobian_error(J, np.zeros((10, 6))) == np.inf
    batch = relative_jacobian_error(np.stack([J, 2 * J, 3 * J]), J)
    np.testing.assert_allclose(batch, [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="J_hat"):
        relative_jacobian_error(np.ones((6, 10)), J)


def circle(radius, n=300, center=(320.0, 240.0)):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack((center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)))


def test_contour_distance_closed_forms():
    a = circle(100.0)
    assert contour_distance(a, a) == 0.0
    assert contour_distance(a, a[::-1]) == 0.0  # order does not matter
    # concentric circles sampled at the same angles: every nearest point is radial
    assert contour_distance(a, circle(103.0)) == pytest.approx(3.0, abs=1e-9)
    # a shift smaller than half the sample spacing (2.1 px) pairs each point with its copy
    assert contour_distance(a, a + [0.6, -0.8]) == pytest.approx(1.0, abs=1e-9)


def test_contour_distance_symmetric_and_matches_brute_force():
    rng = np.random.default_rng(3)
    a = rng.uniform(0, 640, size=(300, 2))
    b = rng.uniform(0, 640, size=(250, 2))
    d = np.linalg.norm(a[:, None] - b[None], axis=2)
    brute = 0.5 * (d.min(axis=1).mean() + d.min(axis=0).mean())
    assert contour_distance(a, b) == pytest.approx(brute, rel=1e-6)
    assert contour_distance(a, b) == pytest.approx(contour_distance(b, a), rel=1e-12)


def test_contour_distance_is_fast_enough_to_run_every_step():
    a, b = circle(100.0), circle(90.0, center=(300.0, 250.0))
    best = min(timeit.repeat(lambda: contour_distance(a, b), number=20, repeat=5)) / 20
    assert best < 2e-3  # generous bound for a shared machine; the design target is ~0.1 ms


def test_summarize_episode():
    e, _ = exponential()
    S, U, J = linear_trajectory(T=len(e))
    out = summarize_episode(
        e,
        DT,
        0.02,
        contour_distances=np.linspace(9, 1, len(e)),
        features=S,
        velocities=U,
        jacobians=J,
        true_jacobians=J,
    )
    assert out["T_max"] == convergence_steps(e, 0.02)
    assert out["success"] is True
    assert out["t_d"] == decay_time(e, DT)
    assert out["t_s"] == settling_time(e, DT)
    assert out["IAE"] == iae(e, DT)
    assert out["final_contour_distance"] == 1.0
    assert out["T1_final"] == pytest.approx(0.0, abs=1e-10)
    assert out["jacobian_error_final"] == 0.0
    short = summarize_episode(np.full(10, 0.5), DT, 0.02)
    assert short["success"] is False and short["T_max"] == 10 and "T1_mean" not in short


def test_validation_names_the_argument():
    with pytest.raises(ValueError, match="errors"):
        iae([], DT)
    with pytest.raises(ValueError, match="errors"):
        iae([0.1, np.nan], DT)
    with pytest.raises(ValueError, match="dt"):
        decay_time([1.0, 0.1], 0.0)
    with pytest.raises(ValueError, match="tolerance"):
        convergence_steps([1.0], -1.0)
    with pytest.raises(ValueError, match="threshold"):
        settling_time([1.0], DT, threshold=np.inf)
    with pytest.raises(ValueError, match="velocities"):
        t1_curve(np.zeros((5, 10)), np.zeros((3, 6)), np.zeros((10, 6)), DT)
    with pytest.raises(ValueError, match="jacobians"):
        t1_curve(np.zeros((5, 10)), np.zeros((5, 6)), np.zeros((6, 10)), DT)
    with pytest.raises(ValueError, match="features"):
        e2_norm(np.zeros(5), np.zeros((5, 6)), np.zeros((10, 6)), DT)
    with pytest.raises(ValueError, match="a must"):
        contour_distance(np.zeros((5, 3)), np.zeros((5, 2)))
    with pytest.raises(ValueError, match="b must"):
        contour_distance(np.zeros((5, 2)), np.full((5, 2), np.inf))
    with pytest.raises(ValueError, match="together"):
        summarize_episode([1.0, 0.5], DT, 0.1, features=np.zeros((2, 10)))
