"""Abuse: bang-bang and sign-flipping actions, pulling apart, bad actions; nothing blows up."""

import gymnasium as gym
import numpy as np
import pytest


def _check_finite(env, obs, info):
    for value in obs.values():
        assert np.all(np.isfinite(value))
    for key in ("features", "contour", "gripper_poses", "velocity", "grasp_strain"):
        assert np.all(np.isfinite(info[key])), key
    assert np.isfinite(info["shape_error"]) and np.isfinite(env.unwrapped.contour_distance())


def _object_in_one_piece(env):
    pts = env.unwrapped.object_keypoints()
    if len(pts) < 2:
        return True
    gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    return gaps.max() < 3.0 * np.median(gaps) + 1e-9


def test_bang_bang_and_pull_apart(env_id):
    env = gym.make(env_id, max_episode_steps=10_000)
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=0)
    failures = set()
    for t in range(2000):
        phase = t // 500
        if phase == 0:  # bang-bang random corners
            action = rng.choice([-1.0, 1.0], size=6)
        elif phase == 1:  # sign flipping every step
            action = np.full(6, 1.0 if t % 2 else -1.0)
        elif phase == 2:  # pull apart beyond the object's length
            action = np.array([-1.0, 0.0, 0.0, 1.0, 0.0, 0.0])
        else:  # push together and twist
            action = np.array([1.0, 0.3, 1.0, -1.0, -0.3, -1.0])
        obs, reward, terminated, truncated, info = env.step(action)
        _check_finite(env, obs, info)
        assert np.isfinite(reward)
        if info["failure"] is not None:
            failures.add(info["failure"])
        assert _object_in_one_piece(env) or np.any(info["grasp_slip"])
        if terminated or truncated:
            obs, info = env.reset(seed=t)
    assert "physics" not in failures
    env.close()


def test_pull_apart_reports_strain():
    env = gym.make("ShapeServo/ElasticCable-v1", max_episode_steps=10_000)
    env.reset(seed=0)
    for _ in range(60):
        *_, info = env.step(np.array([-1.0, 0.0, 0.0, 1.0, 0.0, 0.0]))
    assert np.any(info["grasp_slip"]) and np.max(info["grasp_strain"]) > 0.01
    env.close()


@pytest.mark.parametrize(
    "action, error, match",
    [
        (np.full(6, np.nan), ValueError, "action"),
        (np.array([0, 0, np.inf, 0, 0, 0]), ValueError, "action"),
        (np.zeros(5), ValueError, "action"),
        (np.zeros((2, 3)), ValueError, "action"),
        (np.zeros(7), ValueError, "action"),
        (np.zeros(6, np.complex64), TypeError, "action must be real numbers"),
        (np.array([0.1] * 5 + [0.1j]), TypeError, "action must be real numbers"),
        (np.array(["0"] * 6), TypeError, "action must be real numbers"),
        (np.zeros(6, bool), TypeError, "action must be real numbers"),
        (np.array([0.0] * 5 + [None], dtype=object), TypeError, "action must be real numbers"),
    ],
    ids=["nan", "inf", "short", "2x3", "long", "complex64", "complex-valued", "str", "bool", "object"],
)
def test_bad_actions_raise_and_leave_state(action, error, match):
    env = gym.make("ShapeServo/ElasticCable-v1")
    env.reset(seed=0)
    env.step(np.zeros(6))
    before = env.unwrapped.get_state()
    with pytest.raises(error, match=match):
        env.step(action)
    after = env.unwrapped.get_state()
    for key in before["scene"]:
        np.testing.assert_array_equal(np.asarray(before["scene"][key]), np.asarray(after["scene"][key]))
    env.close()


def test_out_of_range_actions_equal_clipped():
    outs = []
    rng = np.random.default_rng(3)
    actions = rng.uniform(-4, 4, (30, 6))
    for clip in (False, True):
        env = gym.make("ShapeServo/PlasticFolder-v1")
        env.reset(seed=2)
        traj = []
        for a in actions:
            obs, *_ = env.step(np.clip(a, -1, 1) if clip else a)
            traj.append(obs["observation"])
        outs.append(np.array(traj))
        env.close()
    np.testing.assert_array_equal(outs[0], outs[1])
