"""RLS and Kalman Jacobian estimators: documented defaults, one-step closed forms, the skip and reject rules.

Written for the mutation run (docs/testing.md). The values are computed by hand from the update formulas in the
docstrings of :class:`~baselines.controllers.RLSEstimator` and :class:`~baselines.controllers.KalmanEstimator`.
"""

from __future__ import annotations

import numpy as np
import pytest

from baselines.controllers import KalmanEstimator, RLSEstimator, fit_jacobian_least_squares


def test_rls_documented_defaults():
    est = RLSEstimator()
    assert est.jacobian.shape == (10, 6) and not est.jacobian.any()
    np.testing.assert_array_equal(est.covariance, 1e4 * np.eye(6))  # P_0 = p0 I, not clamped (trace 6e4 < 6e5)
    assert est.forgetting == 0.99 and est.min_step == 1e-6
    assert est.trace_max == 6e5  # n_inputs * 1e5
    assert RLSEstimator(3, 2).trace_max == 2e5
    assert RLSEstimator(3, 2, trace_max=50.0).trace_max == 50.0
    assert est.n_updates == 0


def test_kalman_documented_defaults_and_one_prediction():
    est = KalmanEstimator()
    assert est.jacobian.shape == (10, 6) and not est.jacobian.any()
    np.testing.assert_array_equal(est.block_covariance, 1e2 * np.eye(6))
    assert est.trace_max == 6e3 and est.min_step == 1e-6 and est.n_updates == 0
    assert est.measurement_noise == 4e-6 and est.process_noise == 1e-3
    # no excitation: only the prediction Pb <- Pb + q I
    assert not est.update(np.zeros(10), np.zeros(6))
    np.testing.assert_allclose(est.block_covariance, (1e2 + 1e-3) * np.eye(6), rtol=0, atol=1e-12)
    assert KalmanEstimator(3, 2).trace_max == 2e3


@pytest.mark.parametrize("cls", [RLSEstimator, KalmanEstimator])
def test_reset_symmetrises_the_given_covariance(cls):
    est = cls(2, 2)
    est.reset(covariance=[[2.0, 1.0], [0.0, 4.0]])
    P = est.covariance if cls is RLSEstimator else est.block_covariance
    np.testing.assert_array_equal(P, [[2.0, 0.5], [0.5, 4.0]])
    assert est.n_updates == 0


def test_rls_one_update_closed_form():
    # p = 1, n = 2, lambda = 0.5, P = I, J = 0; dr = (1, 0), ds = 3:
    # g = P dr / (lambda + dr^T P dr) = (1, 0) / 1.5;  J = 3 g^T = (2, 0);  P = (P - g dr^T P) / lambda
    est = RLSEstimator(1, 2, forgetting=0.5, p0=1.0, min_step=0.0)
    assert est.update([3.0], [1.0, 0.0]) is True
    np.testing.assert_allclose(est.jacobian, [[2.0, 0.0]])
    np.testing.assert_allclose(est.covariance, [[(1 - 1 / 1.5) / 0.5, 0.0], [0.0, 2.0]])
    assert est.n_updates == 1


def test_kalman_one_update_closed_form():
    # p = 1, n = 2, q = 1, r = 1, Pb = I, J = 0; dr = (1, 0), ds = 3:
    # Pb^- = 2 I, S = 2 + 1 = 3, k = (2, 0) / 3, J = 3 k^T = (2, 0), Pb = Pb^- - k dr^T Pb^- = diag(2 - 4/3, 2)
    est = KalmanEstimator(1, 2, process_noise=1.0, measurement_noise=1.0, p0=1.0, min_step=0.0)
    assert est.update([3.0], [1.0, 0.0]) is True
    np.testing.assert_allclose(est.jacobian, [[2.0, 0.0]])
    np.testing.assert_allclose(est.block_covariance, [[2.0 / 3.0, 0.0], [0.0, 2.0]])
    assert est.n_updates == 1


@pytest.mark.parametrize("cls", [RLSEstimator, KalmanEstimator])
def test_update_counter_counts_accepted_updates_only(cls):
    est = cls(2, 2, min_step=0.1)
    rng = np.random.default_rng(0)
    for _ in range(3):
        assert est.update(rng.normal(size=2), [1.0, 0.5]) is True
    assert not est.update([1.0, 1.0], [0.01, 0.0])  # ||dr|| < min_step: skipped
    assert est.n_updates == 3
    est.reset()
    assert est.n_updates == 0


@pytest.mark.parametrize("cls", [RLSEstimator, KalmanEstimator])
def test_a_step_of_exactly_min_step_is_used(cls):
    # "skipped when ||dr|| < min_step": ||(0.5, 0)|| = 0.5 exactly is not skipped
    est = cls(1, 2, min_step=0.5)
    assert est.update([1.0], [0.5, 0.0]) is True
    assert est.n_updates == 1


@pytest.mark.parametrize("cls", [RLSEstimator, KalmanEstimator])
@pytest.mark.parametrize("bad", [np.inf, np.nan])
def test_a_non_finite_feature_change_is_skipped_silently(cls, bad):
    # dr along one axis makes the gain vector sparse: computing with inf would warn (0 * inf) under the
    # suite's error::RuntimeWarning; the pair must be refused before any arithmetic, with J unchanged
    est = cls(2, 3)
    before = est.jacobian.copy()
    assert not est.update([bad, 0.0], [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(est.jacobian, before)
    assert est.n_updates == 0


@pytest.mark.parametrize("cls", [RLSEstimator, KalmanEstimator])
def test_an_update_that_overflows_is_rejected(cls):
    # finite inputs whose update overflows to inf: rejected (False), J kept
    est = cls(2, 2, p0=1e300, trace_max=np.inf)
    J0 = est.jacobian.copy()
    with np.errstate(all="ignore"):
        ok = est.update([1e308, -1e308], [1e-3, 2e-3])
    assert not ok
    np.testing.assert_array_equal(est.jacobian, J0)
    assert np.isfinite(est.jacobian).all() and est.n_updates == 0


@pytest.mark.parametrize("ridge", [0.5, 2.0])  # below and above 1: any ridge > 0 is the Tikhonov solve
def test_ridge_fit_closed_form(ridge):
    # dR = I (two samples), dS = (1, 2): J = dS^T dR (dR^T dR + ridge I)^-1 = (1, 2) / (1 + ridge)
    J = fit_jacobian_least_squares(np.array([[1.0], [2.0]]), np.eye(2), ridge=ridge)
    np.testing.assert_allclose(J, [[1.0 / (1 + ridge), 2.0 / (1 + ridge)]])
    np.testing.assert_allclose(fit_jacobian_least_squares(np.array([[1.0], [2.0]]), np.eye(2)), [[1.0, 2.0]])
