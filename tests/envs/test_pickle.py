"""The env pickles and deep-copies mid-episode, and the copy continues bit for bit (SPEC section 6)."""

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

from shapeservo_gym.config import CameraNoiseConfig


def _rollout(env, actions):
    out = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, terminated, truncated, info))
    return out


def _assert_same(a, b):
    for (o1, r1, t1, tr1, i1), (o2, r2, t2, tr2, i2) in zip(a, b):
        for key in o1:
            np.testing.assert_array_equal(o1[key], o2[key])
        assert (r1, t1, tr1) == (r2, t2, tr2)
        assert set(i1) == set(i2)
        for key in i1:
            if isinstance(i1[key], np.ndarray):
                np.testing.assert_array_equal(i1[key], i2[key])
            else:
                assert i1[key] == i2[key], key


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_copy_mid_episode_continues_bit_for_bit(env_id, how):
    env = gym.make(env_id, terminate_on_success=False)
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    _rollout(env, rng.uniform(-1, 1, (15, 6)).astype(np.float32))
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    actions = rng.uniform(-1, 1, (25, 6)).astype(np.float32)
    _assert_same(_rollout(env, actions), _rollout(twin, actions))
    np.testing.assert_array_equal(env.unwrapped.get_state()["scene"]["positions"],
                                  twin.unwrapped.get_state()["scene"]["positions"])
    env.close()
    twin.close()


def test_copy_keeps_the_camera_noise_stream():
    env = gym.make("ShapeServo/ElasticCable-v1", camera_noise=CameraNoiseConfig(pixel_jitter=0.5))
    env.reset(seed=3)
    env.step(np.zeros(6, np.float32))
    twin = copy.deepcopy(env)
    actions = np.zeros((5, 6), np.float32)
    _assert_same(_rollout(env, actions), _rollout(twin, actions))
    env.close()
