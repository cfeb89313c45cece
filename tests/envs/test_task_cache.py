"""The task cache: a repeated reset restores the drawn task, and the episode is the same bit for bit."""

import gymnasium as gym
import numpy as np
import pytest

from shapeservo_gym.perturbations import PerturbationConfig
from tests.envs.checkers import assert_same


def _episode(env, seed, steps=40, options=None):
    """Everything an episode shows: reset obs and info, then obs, reward and info of ``steps`` random
    actions, then the reset that follows without a seed (it draws from the generator the first left)."""
    obs, info = env.reset(seed=seed, options=options)
    out = [obs, info]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        out += [obs, reward, info]
    obs, info = env.reset()
    out += [obs, info, env.unwrapped.get_state()]
    return out


@pytest.mark.parametrize("env_id", ["ShapeServo/ElasticCable-v1", "ShapeServo/ArticulatedWallet-v1"])
def test_a_restored_task_replays_the_drawn_one_bit_for_bit(env_id):
    env = gym.make(env_id)
    reference = gym.make(env_id, task_cache=0)
    try:
        _episode(env, 7)
        _episode(env, 9)  # another task in between
        cache = env.unwrapped.task_cache
        hits = cache.hits
        restored = _episode(env, 7)
        assert cache.hits == hits + 2  # the seeded reset and the unseeded one after it
        assert_same(restored, _episode(reference, 7))
        assert reference.unwrapped.task_cache.hits == 0
    finally:
        env.close()
        reference.close()


def test_reset_options_and_configuration_are_part_of_the_key():
    env = gym.make("ShapeServo/LinearSponge-v1")
    reference = gym.make("ShapeServo/LinearSponge-v1", task_cache=0)
    try:
        env.reset(seed=3)
        poses = env.unwrapped.goal.gripper_poses
        cache = env.unwrapped.task_cache
        hits = cache.hits
        # the same seed with a goal option is another task: a miss, and the same as without the cache
        a = _episode(env, 3, steps=5, options={"goal_gripper_poses": poses})
        assert cache.hits == hits
        assert_same(a, _episode(reference, 3, steps=5, options={"goal_gripper_poses": poses}))
        env.unwrapped.start_offset = 0.0  # a public attribute the draw reads
        env.reset(seed=3)
        assert cache.hits == hits
    finally:
        env.close()
        reference.close()


def test_unknown_object_perturbation_is_restored_exactly():
    pert = PerturbationConfig.from_levels(unknown_object=2, actuation=2, camera=1)
    env = gym.make("ShapeServo/NHBeam-v1", perturbations=pert)
    reference = gym.make("ShapeServo/NHBeam-v1", perturbations=pert, task_cache=0)
    try:
        _episode(env, 11, steps=5)
        hits = env.unwrapped.task_cache.hits
        restored = _episode(env, 11)
        assert env.unwrapped.task_cache.hits > hits
        assert_same(restored, _episode(reference, 11))
    finally:
        env.close()
        reference.close()


def test_the_cache_keeps_the_most_recent_tasks_only():
    env = gym.make("ShapeServo/RigidBox-v1", task_cache=1)
    try:
        cache = env.unwrapped.task_cache
        env.reset(seed=1)
        env.reset(seed=2)
        env.reset(seed=1)  # evicted by seed 2: drawn again
        assert (cache.hits, cache.misses, len(cache)) == (0, 3, 1)
        env.reset(seed=1)
        assert (cache.hits, len(cache)) == (1, 1)
    finally:
        env.close()


def test_task_cache_argument_is_checked():
    with pytest.raises(ValueError, match="task_cache"):
        gym.make("ShapeServo/RigidBox-v1", task_cache=-1)
    with pytest.raises(TypeError, match="task_cache"):
        gym.make("ShapeServo/RigidBox-v1", task_cache=2.5)
    env = gym.make("ShapeServo/RigidBox-v1", task_cache=0)
    try:
        env.reset(seed=1)
        env.reset(seed=1)
        assert (env.unwrapped.task_cache.hits, len(env.unwrapped.task_cache)) == (0, 0)
    finally:
        env.close()
