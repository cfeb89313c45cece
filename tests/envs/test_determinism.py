"""Same seed -> bitwise-equal episodes; different seeds differ; state round trips."""

import gymnasium as gym
import numpy as np

from tests.envs.checkers import assert_same


def _rollout(env_id, seed, steps=200):
    env = gym.make(env_id)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    frames = [(obs, 0.0, info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        frames.append((obs, reward, info))
        if terminated or truncated:
            break
    state = env.unwrapped.get_state()
    env.close()
    return frames, state


def _assert_info_equal(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], np.ndarray):
            np.testing.assert_array_equal(a[key], b[key])
        else:
            assert a[key] == b[key], key


def test_same_seed_bitwise_equal(env_id):
    run_a, state_a = _rollout(env_id, seed=7)
    run_b, state_b = _rollout(env_id, seed=7)
    assert len(run_a) == len(run_b)
    for (oa, ra, ia), (ob, rb, ib) in zip(run_a, run_b):
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key])
        assert ra == rb
        _assert_info_equal(ia, ib)
    assert_same(state_a, state_b)


def test_different_seeds_differ(env_id):
    env = gym.make(env_id)
    obs_a, _ = env.reset(seed=1)
    obs_b, _ = env.reset(seed=2)
    assert not np.array_equal(obs_a["desired_goal"], obs_b["desired_goal"])
    assert not np.array_equal(obs_a["observation"], obs_b["observation"])
    env.close()


def test_get_set_state_replay():
    env = gym.make("ShapeServo/NHBeam-v1").unwrapped
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(10):
        env.step(rng.uniform(-1, 1, 6))
    state = env.get_state()
    actions = rng.uniform(-1, 1, (20, 6))
    first = [env.step(a)[0]["observation"] for a in actions]
    env.set_state(state)
    second = [env.step(a)[0]["observation"] for a in actions]
    np.testing.assert_array_equal(np.array(first), np.array(second))


def test_goal_is_drawn_from_env_np_random():
    # A start that uses no randomness (flat, centred, not deformed): the goal is all that differs between
    # seeds. It must come from env.np_random: different seeds, different goals; the same seed, the same
    # goal; and a generator installed as env.np_random (reset without a seed keeps it) draws that goal too.
    env = gym.make("ShapeServo/ElasticCable-v1", start_offset=0.0, start_rotation=0.0, start_deformation=False)
    infos = {seed: env.reset(seed=seed)[1] for seed in (2000, 2001, 2002)}
    for info in infos.values():
        np.testing.assert_array_equal(info["gripper_poses"], infos[2000]["gripper_poses"])  # the same start
        np.testing.assert_array_equal(info["features"], infos[2000]["features"])
    goals = [info["goal_features"] for info in infos.values()]
    for i in range(3):
        for j in range(i):
            assert not np.array_equal(goals[i], goals[j])
    _, again = env.reset(seed=2001)
    np.testing.assert_array_equal(again["goal_features"], infos[2001]["goal_features"])
    env.unwrapped.np_random = np.random.default_rng(2002)  # what reset(seed=2002) seeds it with
    _, installed = env.reset()
    np.testing.assert_array_equal(installed["goal_features"], infos[2002]["goal_features"])
    env.close()
