"""Success, reward and termination of the task on hand-computed errors (3-4-5 triangles: exact norms).

Written for the mutation run (docs/testing.md): the GoalEnv methods of
:class:`~shapeservo_gym.envs.task.ShapeServoTask`, for single transitions and for the batches HER relabels,
against the definitions (success ``||s - s_d|| <= tolerance`` and no failure; dense ``-||s - s_d||``, sparse
``0 / -1``; termination on failure, and on success when asked; never truncated by the task).
"""

from __future__ import annotations

import numpy as np
import pytest

from shapeservo_gym.envs.task import ShapeServoTask
from shapeservo_gym.tasks import GoalConfig

D = np.zeros(10)
INSIDE = np.r_[3.0, 4.0, np.zeros(8)]  # ||e|| = 5 = tolerance: inside (the closed predicate)
OUTSIDE = np.r_[6.0, 8.0, np.zeros(8)]  # ||e|| = 10


def task(reward_type="dense", terminate_on_success=True, tolerance=5.0):
    # the observers and the limits are only used to draw starts and goals, not here
    return ShapeServoTask(GoalConfig(), None, None, np.ones(6), False, tolerance, reward_type, terminate_on_success)


@pytest.mark.parametrize(
    ("reward_type", "terminate", "achieved", "failure", "expected"),
    [
        ("dense", True, INSIDE, None, (5.0, True, -5.0, True)),
        ("dense", True, OUTSIDE, None, (10.0, False, -10.0, False)),
        ("dense", False, INSIDE, None, (5.0, True, -5.0, False)),  # success does not end the episode
        ("dense", False, INSIDE, "slipped", (5.0, False, -5.0, True)),  # a failure always does, and is no success
        ("sparse", True, INSIDE, None, (5.0, True, 0.0, True)),
        ("sparse", True, OUTSIDE, "out_of_view", (10.0, False, -1.0, True)),
        ("sparse", False, OUTSIDE, None, (10.0, False, -1.0, False)),
    ],
)
def test_outcome_of_one_transition(reward_type, terminate, achieved, failure, expected):
    out = task(reward_type, terminate).outcome(achieved, D, failure)
    assert out == expected
    assert [type(x) for x in out] == [float, bool, float, bool]


def test_goal_env_methods_on_a_batch_with_per_transition_infos():
    t = task("sparse", terminate_on_success=True)
    ag = np.stack([INSIDE, OUTSIDE, INSIDE, OUTSIDE])
    dg = np.zeros((4, 10))
    infos = [{"failure": None}, {"failure": None}, {"failure": "slipped"}, {"failure": "out_of_view"}]
    np.testing.assert_array_equal(t.is_success(ag, dg, infos), [True, False, False, False])
    np.testing.assert_array_equal(t.is_success(ag, dg), [True, False, True, False])  # no info: no failure
    np.testing.assert_array_equal(t.compute_terminated(ag, dg, infos), [True, False, True, True])
    # a (2, 2) batch of transitions with a (2, 2) array of infos
    grid = np.array(infos, dtype=object).reshape(2, 2)
    np.testing.assert_array_equal(
        t.compute_terminated(ag.reshape(2, 2, 10), np.zeros((2, 2, 10)), grid), [[True, False], [True, True]]
    )
    reward = t.compute_reward(ag, dg, infos)
    assert reward.dtype == np.float32
    np.testing.assert_array_equal(reward, [0.0, -1.0, 0.0, -1.0])  # a failure does not change the reward
    truncated = t.compute_truncated(ag, dg, infos)
    assert truncated.dtype == bool and truncated.shape == (4,) and not truncated.any()
    # no info at all: no failure; without terminate_on_success nothing terminates (a bool array, not floats)
    never = task("dense", terminate_on_success=False).compute_terminated(ag, dg, None)
    assert never.dtype == bool and never.shape == (4,) and not never.any()
    dense = task("dense").compute_reward(ag, dg, None)
    assert dense.dtype == np.float32
    np.testing.assert_array_equal(dense, [-5.0, -10.0, -5.0, -10.0])


def test_goal_env_methods_on_one_transition():
    t = task("dense", terminate_on_success=False)
    assert t.is_success(INSIDE, D, {"failure": None}) is True
    assert t.is_success(INSIDE, D, {"failure": "slipped"}) is False
    assert t.compute_terminated(INSIDE, D, {"failure": None}) is False
    assert t.compute_terminated(OUTSIDE, D, {"failure": "slipped"}) is True
    assert t.compute_truncated(INSIDE, D, {}) is False
    reward = t.compute_reward(OUTSIDE, D, {})
    assert type(reward) is float and reward == -10.0
    # a vector env's info: one dict of per-env arrays
    vec_info = {"failure": np.array([None, "slipped"], dtype=object)}
    both = np.stack([INSIDE, INSIDE])
    np.testing.assert_array_equal(t.is_success(both, np.zeros((2, 10)), vec_info), [True, False])


def test_start_and_goal_gripper_poses_options():
    import gymnasium as gym

    env = gym.make("ShapeServo/RigidBox-v1")
    base = env.unwrapped
    env.reset(seed=0)
    start, goal = base.scene.gripper_poses(), base.task.goal.gripper_poses
    # the same poses again, from another seed: the episode starts and ends where it was told to
    _, info = env.reset(seed=1, options={"start_gripper_poses": start, "goal_gripper_poses": goal})
    np.testing.assert_allclose(info["gripper_poses"], start, atol=2e-3)
    np.testing.assert_allclose(base.task.goal.gripper_poses, goal, atol=2e-3)
    # the goal's contour and features are those of its settled outline, seen by the env's camera
    contour, features = base.task.observer.observe(base.task.goal.outline)
    np.testing.assert_allclose(base.task.goal.contour, contour)
    np.testing.assert_allclose(base.task.goal.features, features)
    far = start + np.array([[5.0, 0.0, 0.0], [5.0, 0.0, 0.0]])  # 5 m away: clamped by the workspace
    with pytest.raises(ValueError, match="start_gripper_poses"):
        env.reset(seed=1, options={"start_gripper_poses": far})
    with pytest.raises(ValueError, match="goal_gripper_poses"):
        env.reset(seed=1, options={"goal_gripper_poses": far})
    env.close()


def test_unreachable_goal_in_view_is_refused():
    import gymnasium as gym

    env = gym.make("ShapeServo/ElasticCable-v1")
    env.reset(seed=0)
    stretched = env.unwrapped.scene.gripper_poses() + np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    # 5 cm more than the cable allows: the drive is clamped while the cable stays in view
    with pytest.raises(ValueError, match="goal_gripper_poses"):
        env.reset(seed=0, options={"goal_gripper_poses": stretched})
    env.close()


def test_the_goal_is_drawn_away_from_the_start_features():
    import gymnasium as gym

    env = gym.make("ShapeServo/ElasticCable-v1")
    env.reset(seed=0)
    base = env.unwrapped
    far = np.full(10, 1e3)  # every candidate is far from this "start": the first one is taken
    first = base.task.reset_goal(base.scene, np.random.default_rng(7), far)
    # the same draws, but the first candidate is now the start itself (distance 0): another goal is drawn
    again = base.task.reset_goal(base.scene, np.random.default_rng(7), first.features)
    assert np.linalg.norm(again.features - first.features) >= base.task.config.min_feature_distance * 0.85**9
    assert not np.array_equal(again.gripper_poses, first.gripper_poses)
    env.close()
