"""The GoalEnv contract of the task (Gymnasium-Robotics): compute_reward / _terminated / _truncated."""

import gymnasium as gym
import numpy as np
import pytest

from shapeservo_gym.envs.task import ShapeServoTask
from shapeservo_gym.tasks import GoalConfig


def _episode(env, steps, rng, push_out=False):
    """Steps of a random (or an out-of-view push) policy: goals, infos and what step() returned."""
    ag, dg, infos, rewards, terms, truncs = [], [], [], [], [], []
    for _ in range(steps):
        action = np.array([1.0, 0, 0, 1.0, 0, 0]) if push_out else rng.uniform(-1, 1, 6)
        obs, r, term, trunc, info = env.step(action.astype(np.float32))
        ag.append(obs["achieved_goal"])
        dg.append(obs["desired_goal"])
        infos.append(info)
        rewards.append(r)
        terms.append(term)
        truncs.append(trunc)
        if term:
            break
    return np.array(ag), np.array(dg), infos, rewards, terms, truncs


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
@pytest.mark.parametrize("terminate_on_success", [True, False])
def test_step_equals_the_vectorised_goal_env_methods(reward_type, terminate_on_success):
    env = gym.make("ShapeServo/RigidBox-v1", reward_type=reward_type, terminate_on_success=terminate_on_success,
                   success_tolerance=0.5)  # a wide tolerance: successes happen
    base = env.unwrapped
    env.reset(seed=2)
    ag, dg, infos, rewards, terms, truncs = _episode(env, 30, np.random.default_rng(1))
    for k in range(len(rewards)):  # one transition at a time: the same values as step()
        assert base.compute_reward(ag[k], dg[k], infos[k]) == rewards[k]
        assert base.compute_terminated(ag[k], dg[k], infos[k]) == terms[k]
        assert base.compute_truncated(ag[k], dg[k], infos[k]) is False
        assert infos[k]["is_success"] == base.task.is_success(ag[k], dg[k], infos[k])
    # a batch (as HER relabels): arrays equal to the per-step values
    np.testing.assert_array_equal(base.compute_reward(ag, dg, infos), np.array(rewards, np.float32))
    np.testing.assert_array_equal(base.compute_terminated(ag, dg, np.array(infos)), np.array(terms))
    assert base.compute_truncated(ag, dg, infos).shape == (len(rewards),)
    assert any(i["is_success"] for i in infos)
    assert any(terms) == terminate_on_success  # success ends the episode only when asked
    env.close()


def test_failure_terminates_whatever_the_goal():
    env = gym.make("ShapeServo/ElasticCable-v1", terminate_on_success=False, max_episode_steps=2000)
    base = env.unwrapped
    env.reset(seed=0)
    ag, dg, infos, rewards, terms, _ = _episode(env, 2000, None, push_out=True)
    assert infos[-1]["failure"] == "out_of_view" and terms[-1]
    assert base.compute_terminated(ag[-1], dg[-1], infos[-1]) is True
    assert base.task.is_success(dg[-1], dg[-1], infos[-1]) is False  # at the goal, but failed: no success
    assert base.task.is_success(dg[-1], dg[-1], None) is True
    # a vector env's info: a dict of per-env arrays
    vec_info = {"failure": np.array([None, "out_of_view"], dtype=object)}
    both = np.stack([dg[-1], dg[-1]])
    np.testing.assert_array_equal(base.compute_terminated(both, both, vec_info), [False, True])
    env.close()


def test_task_validates_and_is_vectorised():
    env = gym.make("ShapeServo/RigidBox-v1")
    base = env.unwrapped
    args = (GoalConfig(), base.observer, base.task.floor_observer, base.velocity_limits, True)
    with pytest.raises(ValueError, match="reward_type"):
        ShapeServoTask(*args, 0.03, "shaped", True)
    with pytest.raises(ValueError, match="tolerance"):
        ShapeServoTask(*args, 0.0, "dense", True)
    with pytest.raises(TypeError, match="GoalConfig"):
        ShapeServoTask(object(), *args[1:], 0.03, "dense", True)
    task = ShapeServoTask(*args, 0.1, "sparse", True)
    a = np.zeros((3, 10), np.float32)
    d = np.zeros((3, 10), np.float32)
    d[1, 0], d[2, 0] = 0.05, 0.2  # inside, inside, outside
    np.testing.assert_array_equal(task.compute_reward(a, d, None), np.array([0.0, 0.0, -1.0], np.float32))
    np.testing.assert_array_equal(task.is_success(a, d), [True, True, False])
    assert isinstance(task.compute_reward(a[0], d[2], {}), float)
    with pytest.raises(ValueError, match="success_tolerance"):
        base.success_tolerance = -1.0
    base.success_tolerance = 0.05  # settable, through the task
    assert base.task.tolerance == 0.05
    env.close()
