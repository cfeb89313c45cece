"""Episode metrics on small hand-computed episodes: every value of the summary, and the edges of each definition.

Written for the mutation run (docs/testing.md): each test pins a number a user reads in a report to a value
computed by hand from the definitions in :mod:`shapeservo_gym.metrics`, not from the code.
"""

import math

import numpy as np
import pytest

from shapeservo_gym import metrics
from shapeservo_gym.features import mirror_contour

# An episode of T = 7 steps at dt = 0.1 s: leaves the tolerance 0.03 at k = 5 and comes back at k = 6.
E = [0.5, 0.2, 0.04, 0.02, 0.005, 0.031, 0.001, 0.002]
DT = 0.1
TOL = 0.03


def test_summary_of_a_hand_computed_episode():
    # threshold 0.004 (not the default 0.01), a 3-sample window (0.3 s) and fraction 2/3 (not the defaults)
    row = metrics.summarize_episode(E, DT, TOL, threshold=0.004, window=0.3, fraction=2 / 3)
    assert row["T_max"] == 3  # first k with e <= 0.03 (0.04 at k = 2 is outside)
    assert row["t_d"] == pytest.approx(0.2)  # first e <= 0.1 * 0.5 = 0.05: k = 2
    assert row["t_s"] == pytest.approx(0.4)  # from k = 2 to the first e <= 0.004: k = 6
    assert row["IAE"] == pytest.approx(sum(E) * DT)
    assert row["reached"] is True and row["success"] is True
    assert row["last_entry_time"] == pytest.approx(0.6)  # entries at k = 3 and k = 6: the last one
    # last 3 samples (0.031, 0.001, 0.002): 2 inside >= 2/3 * 3, and the last one inside
    assert row["held"] is True
    assert row["initial_error"] == 0.5 and row["final_error"] == 0.002 and row["min_error"] == 0.001
    assert row["steps"] == 7
    # the same episode under the defaults: window 2 s = all 8 samples, 5 inside < 0.9 * 8; threshold 0.01 at k = 4
    row = metrics.summarize_episode(E, DT, TOL)
    assert row["held"] is False
    assert row["t_s"] == pytest.approx(0.2)
    # fraction alone: the 3-sample window with the default 90 % (2 < 2.7)
    assert metrics.summarize_episode(E, DT, TOL, window=0.3)["held"] is False
    assert metrics.summarize_episode(E, DT, TOL, window=0.3, fraction=2 / 3)["held"] is True


def test_summary_of_a_predicted_trajectory():
    # p = 2 features, n = 1 input, dt = 1: s = (0, 0) -> (1, 0) -> (1, 1) under u = 1, 1
    S = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]
    U = [[1.0], [1.0]]
    J = [[[1.0], [0.0]], [[2.0], [0.0]]]  # J_0 predicts the first step exactly, J_1 = (2, 0) not the second
    J_true = [[2.0], [0.0]]
    row = metrics.summarize_episode(
        [1.0, 0.5, 0.2], 1.0, 0.1, features=S, velocities=U, jacobians=J, true_jacobians=J_true
    )
    # s_hat = (0, 0), (1, 0), (1, 0) + (2, 0) = (3, 0): T1 = 0, 0, |(1, 1) - (3, 0)| = sqrt(5)
    assert row["T1_final"] == pytest.approx(math.sqrt(5))
    assert row["T1_mean"] == pytest.approx(math.sqrt(5) / 3)
    # e2 = (1, 0) - (1, 0) = 0, then (0, 1) - (2, 0): |(-2, 1)| = sqrt(5)
    assert row["e2_mean"] == pytest.approx(math.sqrt(5) / 2)
    # ||J_k - J_true|| / ||J_true|| = 1/2, then 0
    assert row["jacobian_error_final"] == pytest.approx(0.0)
    assert row["jacobian_error_mean"] == pytest.approx(0.25)


def test_zero_step_episode_has_no_prediction_error():
    row = metrics.summarize_episode(
        [0.2], 1.0, 0.1, features=[[0.0, 1.0]], velocities=[[0.0]], jacobians=[[1.0], [0.0]]
    )
    assert row["steps"] == 0
    assert row["T1_final"] == 0.0 and row["T1_mean"] == 0.0
    assert row["e2_mean"] == 0.0  # no step: 0, not the NaN mean of nothing


def test_final_contour_distance_is_the_last_value():
    row = metrics.summarize_episode(E, DT, TOL, contour_distances=[9.0, 4.0, 2.5])
    assert row["final_contour_distance"] == 2.5
    assert metrics.summarize_episode(E, DT, TOL, contour_distances=1.5)["final_contour_distance"] == 1.5


def test_settling_is_timed_from_the_decay_and_includes_the_threshold():
    # e0 = 0.05: the decay needs e <= 0.005, but e = 0.008 <= 0.01 comes first, at k = 1
    e = [0.05, 0.008, 0.02, 0.004, 0.003]
    assert metrics.decay_time(e, 0.5) == pytest.approx(1.5)
    assert metrics.settling_time(e, 0.5) == 0.0  # settled at the decay step itself, never negative
    # "until ||e1|| <= threshold": a sample equal to the threshold has settled
    assert metrics.settling_time([1.0, 0.05, 0.01], 1.0, threshold=0.05) == 0.0


def test_hold_window_shorter_than_a_step_is_the_last_sample():
    # round(0.4 / 1) = 0 samples -> at least 1: only the last sample counts, even with fraction 1
    assert metrics.held([1.0, 1.0, 0.0], 0.1, 1.0, window=0.4, fraction=1.0) is True
    assert metrics.held([1.0, 0.0, 1.0], 0.1, 1.0, window=0.4, fraction=1.0) is False


def test_relative_jacobian_error_of_a_batch_and_of_small_matrices():
    B = np.stack([np.eye(2), 0.5 * np.eye(2)])  # norms sqrt(2) and sqrt(0.5): one below 1
    A = B + np.array([[0.1, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(metrics.relative_jacobian_error(A, B), [0.1 / math.sqrt(2), 0.1 / math.sqrt(0.5)])
    # a single pair returns a Python float
    r = metrics.relative_jacobian_error(0.6 * np.eye(2), 0.5 * np.eye(2))
    assert type(r) is float and r == pytest.approx(0.2)
    # J_true = 0: inf for any nonzero J_hat, however small, and 0 for J_hat = 0
    assert metrics.relative_jacobian_error(np.full((2, 2), 0.25), np.zeros((2, 2))) == math.inf
    assert metrics.relative_jacobian_error(np.zeros((2, 2)), np.zeros((2, 2))) == 0.0


@pytest.mark.parametrize("T_jac", [4, 8])  # T + 1 and T + 5 per-step Jacobians for T = 3 features
def test_wrong_number_of_per_step_jacobians_is_refused(T_jac):
    S = np.zeros((3, 2))
    U = np.zeros((2, 1))
    with pytest.raises(ValueError, match="jacobians"):
        metrics.t1_curve(S, U, np.zeros((T_jac, 2, 1)), 1.0)


def _asymmetric_goal():
    t = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)
    r = 60.0 + 15.0 * np.cos(2 * t) + 10.0 * np.sin(3 * t) + 6.0 * np.cos(5 * t + 0.4)
    return np.column_stack((320.0 + r * np.cos(t), 240.0 + r * np.sin(t)))


@pytest.mark.parametrize("shift", [0.0, 2.0, 6.0, 12.0])
def test_mirror_end_is_the_documented_rule(shift):
    goal = _asymmetric_goal()
    contour = mirror_contour(goal) + [shift, 0.0]  # the mirror twin, moved away from itself by `shift` px
    d_goal, d_mirror = metrics.mirror_distances(contour, goal)
    assert d_goal > 3.0  # far from the goal: the rule is decided by the ratio
    assert metrics.mirror_end(contour, goal) is bool(d_mirror < 0.5 * d_goal)
    # at the mirror twin the answer is yes; 12 px off it, the twin is no nearer than half the goal distance
    assert metrics.mirror_end(contour, goal) is (shift <= 6.0)
    # "at least min_px from the goal": the bound itself counts
    if shift == 0.0:
        assert metrics.mirror_end(contour, goal, min_px=d_goal) is True


def test_within_tolerance_returns_a_python_bool_for_scalars():
    # the env's per-step call (floats) and NumPy scalars alike give a bool, the closed predicate
    for error, tol in ((0.5, 0.5), (0.5, np.float64(0.5)), (np.float64(0.5), 0.5), (0.5, 1), (0.6, 0.5)):
        out = metrics.within_tolerance(error, tol)
        assert type(out) is bool and out is bool(error <= tol)
    np.testing.assert_array_equal(metrics.within_tolerance(np.array([0.4, 0.5, 0.6]), 0.5), [True, True, False])
