"""Observation modes (issue 14.3): "features" (default, unchanged), "pixels" and "features+pixels".

The pixel renderer itself (scaled camera, coverage, colours, fidelity to the 640 x 480 mask) is tested in
``tests/vision/test_pixels.py``; here: the env's spaces and checkers, the goal keys and the goal image, camera
noise, state and copies, the vector env and a stable-baselines3 smoke test.
"""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

import shapeservo_gym
from shapeservo_gym.config import CameraNoiseConfig
from shapeservo_gym.envs import ShapeServoEnv
from shapeservo_gym.envs.observation import OBS_MODES
from shapeservo_gym.vision.pixels import OBJECT_RGB, TABLE_RGB
from shapeservo_gym.vision.render import CURRENT_RGB, GRIPPER_RGB, TARGET_RGB
from tests.envs.checkers import assert_env_checkers_pass

ENV = "ShapeServo/ElasticCable-v1"
PIXEL_MODES = ("pixels", "features+pixels")
FEATURE_KEYS = {"observation", "achieved_goal", "desired_goal"}


def rollout(env, seed=5, steps=12):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [(obs, 0.0, info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        out.append((obs, reward, info))
    return out


def test_modes_and_default():
    assert OBS_MODES == ("features", "pixels", "features+pixels")
    env = gym.make(ENV)
    base = env.unwrapped
    assert base.obs_mode == "features" and base.pixel_renderer is None
    assert set(env.observation_space) == FEATURE_KEYS
    obs, info = env.reset(seed=0)
    env.step(env.action_space.sample())
    assert set(obs) == FEATURE_KEYS and "goal_pixels" not in info
    assert base._frame is None and base._goal_frame is None  # nothing rendered in the default mode
    assert "pixels" not in base.get_state()
    with pytest.raises(RuntimeError, match="obs_mode"):
        base.goal_pixels()


@pytest.mark.parametrize("mode", PIXEL_MODES)
def test_gymnasium_and_sb3_check_env(env_id, mode):
    env = gym.make(env_id, obs_mode=mode, start_deformation=False)
    assert_env_checkers_pass(env)
    env.close()


@pytest.mark.parametrize("mode", PIXEL_MODES)
def test_spaces_keys_and_goal_keys_are_the_features(mode):
    features = rollout(gym.make(ENV))
    pixels = rollout(gym.make(ENV, obs_mode=mode))
    env = gym.make(ENV, obs_mode=mode)
    space = env.observation_space
    keys = {"pixels", "achieved_goal", "desired_goal"} | ({"observation"} if mode == "features+pixels" else set())
    assert set(space) == keys
    assert space["pixels"] == gym.spaces.Box(0, 255, (96, 96, 3), np.uint8)
    for key in FEATURE_KEYS & keys:
        assert space[key] == gym.make(ENV).observation_space[key]
    # the same episode, bit for bit: rendering draws nothing from the generators and changes nothing else
    for k, ((o1, r1, i1), (o2, r2, i2)) in enumerate(zip(features, pixels, strict=True)):
        assert set(o2) == keys and space.contains(o2)
        for key in FEATURE_KEYS & keys:
            np.testing.assert_array_equal(o1[key], o2[key])
        assert r1 == r2 and i1["shape_error"] == i2["shape_error"]
        np.testing.assert_array_equal(i1["contour"], i2["contour"])
        if k:  # a step (entry 0 is the reset)
            assert r2 == env.unwrapped.compute_reward(o2["achieved_goal"], o2["desired_goal"], i2)
    assert set(pixels[0][2]) == set(features[0][2]) | {"goal_pixels"}
    assert set(pixels[1][2]) == set(features[1][2])  # no image in the step info


@pytest.mark.parametrize(
    ("kwargs", "shape"),
    [
        ({"pixel_size": 64, "pixel_channels": 1}, (64, 64, 1)),
        ({"pixel_size": (128, 96)}, (96, 128, 3)),
        ({"pixel_size": (40, 36), "pixel_channels": 3, "pixel_antialias": False}, (36, 40, 3)),
    ],
)
def test_size_and_channels(kwargs, shape):
    env = gym.make(ENV, obs_mode="pixels", start_deformation=False, **kwargs)
    assert env.observation_space["pixels"].shape == shape
    obs, info = env.reset(seed=1)
    assert obs["pixels"].shape == info["goal_pixels"].shape == shape and obs["pixels"].dtype == np.uint8
    colours = {tuple(v) for v in obs["pixels"].reshape(-1, shape[2]).tolist()}
    if kwargs.get("pixel_antialias") is False:
        assert colours == {TABLE_RGB, OBJECT_RGB}
    elif shape[2] == 1:
        assert (0,) in colours and (255,) in colours


def test_frames_show_the_object_alone():
    env = gym.make(ENV, obs_mode="features+pixels", render_mode="rgb_array")
    obs, info = env.reset(seed=2)
    for _ in range(5):
        obs, *_ = env.step(env.action_space.sample())
    base = env.unwrapped
    palette = {tuple(v) for v in base.pixel_renderer.palette.tolist()}
    for frame in (obs["pixels"], info["goal_pixels"], base.goal_pixels()):
        colours = {tuple(v) for v in frame.reshape(-1, 3).tolist()}
        assert {TABLE_RGB, OBJECT_RGB} <= colours <= palette  # the table-to-object ramp, nothing else
        assert not colours & {CURRENT_RGB, TARGET_RGB, GRIPPER_RGB}
    # the frame is the current outline's (the overlaid rgb_array frame is another thing)
    np.testing.assert_array_equal(obs["pixels"], base.pixel_renderer.render(base.scene.outline()))
    assert env.render().shape == (480, 640, 3)


def test_goal_image():
    env = gym.make(ENV, obs_mode="pixels", pixel_channels=1)
    obs, info = env.reset(seed=3)
    base = env.unwrapped
    goal = base.goal
    np.testing.assert_array_equal(info["goal_pixels"], base.pixel_renderer.render(goal.outline))
    np.testing.assert_array_equal(base.goal_pixels(), info["goal_pixels"])
    assert base.goal_pixels() is not base.goal_pixels()  # fresh arrays
    # the goal contour lies on the goal outline: rendering from it gives (almost) the same image
    from_contour = base.pixel_renderer.render(base.observer.camera.pixel_to_world(goal.contour))
    a, b = from_contour[..., 0] >= 128, info["goal_pixels"][..., 0] >= 128
    assert (a & b).sum() / (a | b).sum() > 0.9
    # a goal at the start's own gripper poses: the goal image is the first frame, up to settling
    env.reset(seed=3)
    poses = base.scene.gripper_poses()
    obs, info = env.reset(seed=3, options={"goal_gripper_poses": poses})
    a, b = obs["pixels"][..., 0] >= 128, info["goal_pixels"][..., 0] >= 128
    assert (a & b).sum() / (a | b).sum() > 0.9
    assert not np.array_equal(info["goal_pixels"], env.reset(seed=4)[1]["goal_pixels"])


def test_camera_noise_shifts_and_drops_the_frame_with_the_features():
    noise = CameraNoiseConfig(pixel_jitter=2.0, drop_probability=0.3)
    kwargs = {"camera_noise": noise, "terminate_on_success": False}
    env = gym.make(ENV, obs_mode="features+pixels", **kwargs)
    # the noise stream is the features mode's: the image reuses the frame's shift and draws nothing
    noisy_features = rollout(gym.make(ENV, **kwargs))
    for (o1, _, _), (o2, _, _) in zip(noisy_features, rollout(env), strict=True):
        np.testing.assert_array_equal(o1["observation"], o2["observation"])
    obs, _ = env.reset(seed=7)
    base = env.unwrapped
    rng = np.random.default_rng(0)
    dropped = shifted = 0
    for _ in range(30):
        previous = obs
        obs, *_ = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        if base.observer.last_dropped:  # the frame repeats, as the features do
            dropped += 1
            np.testing.assert_array_equal(obs["pixels"], previous["pixels"])
            np.testing.assert_array_equal(obs["observation"][:10], previous["observation"][:10])
        else:
            shift = base.observer.last_shift_px
            shifted += 1
            np.testing.assert_array_equal(obs["pixels"], base.pixel_renderer.render(base.scene.outline(), shift))
            assert not np.array_equal(obs["pixels"], base.pixel_renderer.render(base.scene.outline()))
    assert dropped > 3 and shifted > 10
    # the goal image has no noise
    np.testing.assert_array_equal(base.goal_pixels(), base.pixel_renderer.render(base.goal.outline))


@pytest.mark.parametrize("mode", PIXEL_MODES)
def test_state_pickle_and_deepcopy_continue_bit_for_bit(mode):
    env = gym.make(ENV, obs_mode=mode, camera_noise=CameraNoiseConfig(pixel_jitter=0.5), terminate_on_success=False)
    env.reset(seed=8)
    rng = np.random.default_rng(1)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, 6).astype(np.float32))
    actions = rng.uniform(-1, 1, (8, 6)).astype(np.float32)
    twins = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    state = env.unwrapped.get_state()
    assert state["pixels"].shape == (96, 96, 3) and len(state["goal"]) == 4
    first = [env.step(a)[0]["pixels"] for a in actions]
    for twin in twins:
        np.testing.assert_array_equal(np.array([twin.step(a)[0]["pixels"] for a in actions]), np.array(first))
    env.unwrapped.set_state(state)
    np.testing.assert_array_equal(env.unwrapped._frame, state["pixels"])
    # set_state with the older 3-entry goal (no outline): the goal image comes from the goal contour
    old = {**state, "goal": state["goal"][:3]}
    del old["pixels"]
    env.unwrapped.set_state(old)
    assert env.unwrapped.goal.outline is None and env.unwrapped.goal_pixels().shape == (96, 96, 3)


def test_vector_env_carries_the_images():
    envs = gym.make_vec(ENV, num_envs=2, obs_mode="pixels", start_deformation=False)
    singles = [gym.make(ENV, obs_mode="pixels", start_deformation=False) for _ in range(2)]
    try:
        assert type(envs).__name__ == "ShapeServoVectorEnv"
        assert envs.single_observation_space["pixels"].dtype == np.uint8
        obs, infos = envs.reset(seed=0)
        assert obs["pixels"].shape == (2, 96, 96, 3) and obs["pixels"].dtype == np.uint8
        assert infos["goal_pixels"].shape == (2, 96, 96, 3)
        assert envs.observation_space.contains(obs)
        expected = [s.reset(seed=i)[0] for i, s in enumerate(singles)]
        actions = np.random.default_rng(0).uniform(-1, 1, (3, 2, 6)).astype(np.float32)
        for a in actions:
            for i in range(2):
                np.testing.assert_array_equal(obs["pixels"][i], expected[i]["pixels"])
                np.testing.assert_array_equal(obs["achieved_goal"][i], expected[i]["achieved_goal"])
            obs, *_ = envs.step(a)
            expected = [s.step(a[i])[0] for i, s in enumerate(singles)]
        assert "pixels" not in gym.make_vec(ENV, num_envs=1).single_observation_space
    finally:
        envs.close()


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"obs_mode": "pixel"}, ValueError, "obs_mode.*did you mean 'pixels'"),
        ({"obs_mode": "rgb"}, ValueError, "obs_mode"),
        ({"obs_mode": 1}, TypeError, "obs_mode"),
        ({"obs_mode": None}, TypeError, "obs_mode"),
        ({"obs_mode": "pixels", "pixel_size": 0}, ValueError, "pixel_size"),
        ({"obs_mode": "pixels", "pixel_size": (96,)}, ValueError, "pixel_size"),
        ({"obs_mode": "pixels", "pixel_size": "96"}, TypeError, "pixel_size"),
        ({"obs_mode": "pixels", "pixel_size": 96.0}, TypeError, "pixel_size"),
        ({"obs_mode": "pixels", "pixel_channels": 4}, ValueError, "pixel_channels"),
        ({"obs_mode": "pixels", "pixel_channels": "rgb"}, TypeError, "pixel_channels"),
        ({"obs_mode": "pixels", "pixel_antialias": 1}, TypeError, "pixel_antialias"),
        ({"pixel_size": 64}, ValueError, "pixel_size applies to obs_mode"),
        ({"pixel_channels": 1}, ValueError, "pixel_channels applies to obs_mode"),
        ({"pixel_antialias": False}, ValueError, "pixel_antialias applies to obs_mode"),
    ],
)
def test_bad_arguments_raise_naming_them(kwargs, error, name):
    with pytest.raises(error, match=f"^{name}"):
        ShapeServoEnv("ElasticCable", **kwargs)


def test_ppo_multi_input_policy_trains_on_pixels():
    from stable_baselines3 import PPO

    env = gym.make(ENV, obs_mode="pixels", start_deformation=False, max_episode_steps=40)
    model = PPO("MultiInputPolicy", env, n_steps=32, batch_size=32, n_epochs=2, seed=0, device="cpu")
    assert type(model.policy.features_extractor.extractors["pixels"]).__name__ == "NatureCNN"
    model.learn(64)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert action.shape == (6,) and env.action_space.contains(action)
    env.close()


@pytest.mark.slow
def test_sac_her_on_features_plus_pixels():
    from stable_baselines3 import SAC, HerReplayBuffer

    env = gym.make(ENV, obs_mode="features+pixels", pixel_size=48, start_deformation=False, max_episode_steps=16)
    model = SAC(
        "MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer, buffer_size=200, learning_starts=40,
        batch_size=16, seed=0, device="cpu", replay_buffer_kwargs={"n_sampled_goal": 2},
    )  # fmt: skip
    model.learn(80)
    assert model.replay_buffer.size() > 0
    env.close()


def test_ids_unchanged():
    # a new option, not a new version: the default ids and their registration are those of before
    assert shapeservo_gym.ENV_IDS[0] == ENV
    assert gym.spec(ENV).kwargs == {"object_name": "ElasticCable"}


def test_a_dropped_first_frame_does_not_repeat_a_goal_candidate():
    from shapeservo_gym.config import CameraNoiseConfig

    env = gym.make("ShapeServo/ElasticCable-v1", camera_noise=CameraNoiseConfig(drop_probability=0.9))
    obs, info = env.reset(seed=0)
    # the start was observed (a previous frame cannot exist yet), so it is not the goal
    assert not np.array_equal(info["features"], info["goal_features"])
    assert np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]) > 0.03
    env.close()
