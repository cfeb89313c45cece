"""Rendering: frame format, no effect on the rollout, close() twice."""

import gymnasium as gym
import numpy as np


def test_rgb_array_frame_and_no_side_effect():
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (25, 6))
    runs = []
    for mode in (None, "rgb_array"):
        env = gym.make("ShapeServo/ArticulatedWallet-v1", render_mode=mode)
        env.reset(seed=9)
        traj = []
        for a in actions:
            obs, *_ = env.step(a)
            if mode:
                frame = env.render()
                assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
                assert frame.std() > 0
            traj.append(obs["observation"])
        runs.append(np.array(traj))
        env.close()
        env.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_frame_shows_red_and_green():
    env = gym.make("ShapeServo/ElasticCable-v1", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render().astype(int)
    red = (frame[..., 0] > 180) & (frame[..., 1] < 60) & (frame[..., 2] < 60)
    green = (frame[..., 1] > 140) & (frame[..., 0] < 60) & (frame[..., 2] < 60)
    assert red.sum() > 100 and green.sum() > 100
    env.close()


def test_human_mode_opens_a_window_and_closes_twice():
    env = gym.make("ShapeServo/RigidBox-v1", render_mode="human")
    env.reset(seed=0)
    env.step(np.zeros(6, dtype=np.float32))
    assert env.render() is None
    env.close()
    env.close()
