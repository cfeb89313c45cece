"""Env contract: spaces, check_env (Gymnasium and SB3), info keys, kwargs validation, vector envs."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import shapeservo_gym
from shapeservo_gym.envs import ShapeServoEnv
from shapeservo_gym.metrics import contour_distance

INFO_KEYS = {
    "features",
    "shape_error",
    "contour",
    "gripper_poses",
    "velocity",
    "grasp_strain",
    "grasp_slip",
    "is_success",
    "failure",
}
#: The reset info adds what is constant per episode.
RESET_INFO_KEYS = INFO_KEYS | {"goal_features", "goal_contour"}


def test_ids_registered():
    assert len(shapeservo_gym.ENV_IDS) == 6
    for env_id in shapeservo_gym.ENV_IDS:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == shapeservo_gym.MAX_EPISODE_STEPS


def test_gymnasium_check_env(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_sb3_check_env(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_info_keys_and_types(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=3)
    assert set(info) == RESET_INFO_KEYS
    assert info["goal_contour"].shape == (300, 2)
    np.testing.assert_array_equal(info["goal_features"], env.unwrapped.goal.features)
    assert env.observation_space.contains(obs)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert set(info) == INFO_KEYS
        assert env.observation_space.contains(obs)
        assert info["contour"].shape == (300, 2)
        assert info["gripper_poses"].shape == (2, 3)
        assert info["velocity"].shape == (6,)
        distance = env.unwrapped.contour_distance()  # on demand, the same function as the metrics
        assert np.isfinite(distance) and distance >= 0
        assert distance == contour_distance(info["contour"], env.unwrapped.goal.contour)
        assert reward == pytest.approx(-info["shape_error"], abs=1e-6)
        assert info["failure"] is None
        assert np.all(np.isfinite(obs["observation"]))
    env.close()


def test_reset_starts_away_from_goal(env_id):
    env = gym.make(env_id)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert not info["is_success"]
        assert info["shape_error"] > env.unwrapped.success_tolerance
    env.close()


def test_compute_reward_batch_matches_steps():
    env = gym.make("ShapeServo/ElasticCable-v1")
    for reward_type in ("dense", "sparse"):
        env = gym.make("ShapeServo/ElasticCable-v1", reward_type=reward_type)
        obs, _ = env.reset(seed=1)
        achieved, desired, rewards = [], [], []
        rng = np.random.default_rng(0)
        for _ in range(20):
            obs, r, *_ = env.step(rng.uniform(-1, 1, 6))
            achieved.append(obs["achieved_goal"])
            desired.append(obs["desired_goal"])
            rewards.append(r)
        batch = env.unwrapped.compute_reward(np.array(achieved), np.array(desired), [{}] * 20)
        assert batch.shape == (20,)
        np.testing.assert_array_equal(batch, np.array(rewards, dtype=np.float32))
        if reward_type == "sparse":
            assert set(np.unique(batch)) <= {0.0, -1.0}
            assert env.unwrapped.compute_reward(desired[0], desired[0], {}) == 0.0
        env.close()


def test_unknown_kwarg_raises_type_error():
    with pytest.raises(TypeError, match="contour_sorce"):
        ShapeServoEnv("ElasticCable", contour_sorce="image")


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"object_name": "Noodle"}, "object_name"),
        ({"contour_source": "lidar"}, "contour_source"),
        ({"reward_type": "shaped"}, "reward_type"),
        ({"success_tolerance": -1.0}, "success_tolerance"),
        ({"success_tolerance": float("nan")}, "success_tolerance"),
        ({"n_contour_points": 2}, "n_contour_points"),
        ({"goal_difficulty": "insane"}, "goal_difficulty"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"start_offset": -0.1}, "start_offset"),
        ({"features": "sift"}, "features.*moments.*moments_reflection.*fourier.*points"),
        ({"features": "moment"}, "did you mean 'moments'"),
        ({"start_rotation": float("inf")}, "start_rotation"),
    ],
)
def test_bad_values_raise_value_error(kwargs, name):
    kwargs = {"object_name": "ElasticCable", **kwargs}
    with pytest.raises(ValueError, match=name):
        ShapeServoEnv(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"object_name": 3}, "object_name"),
        ({"features": ["moments"]}, "features"),
        ({"reward_type": None}, "reward_type"),
        ({"success_tolerance": "0.03"}, "success_tolerance"),
        ({"success_tolerance": True}, "success_tolerance"),
        ({"n_contour_points": 300.0}, "n_contour_points"),
        ({"n_contour_points": True}, "n_contour_points"),
        ({"start_offset": True}, "start_offset"),
        ({"start_deformation": 1}, "start_deformation"),
        ({"terminate_on_success": "no"}, "terminate_on_success"),
        ({"scene_config": {"substeps": 3}}, "scene_config"),
        ({"goal_config": "hard"}, "goal_config"),
        ({"camera_noise": 0.5}, "camera_noise"),
        ({"object_overrides": [("mass", 1.0)]}, "object_overrides"),
    ],
)
def test_wrong_types_raise_type_error(kwargs, name):
    kwargs = {"object_name": "ElasticCable", **kwargs}
    with pytest.raises(TypeError, match=f"^{name}"):
        ShapeServoEnv(**kwargs)


def test_settable_task_properties_are_validated():
    env = ShapeServoEnv("ElasticCable")
    env.success_tolerance = 0.05
    assert env.task.tolerance == 0.05
    with pytest.raises(ValueError, match="success_tolerance"):
        env.success_tolerance = 0.0
    with pytest.raises(TypeError, match="terminate_on_success"):
        env.terminate_on_success = 0
    assert env.success_tolerance == 0.05 and env.terminate_on_success is True


def test_reflection_aware_feature_set():
    from shapeservo_gym.features import contour_features

    env = gym.make("ShapeServo/ElasticCable-v1", features="moments_reflection")
    base = env.unwrapped
    assert base.features == "moments_reflection"
    assert {base.observer.features, base.task.floor_observer.features} == {"moments_reflection"}
    obs, info = env.reset(seed=2001)
    assert env.observation_space.contains(obs)
    goal = contour_features(info["goal_contour"], variant="reflection_aware")
    np.testing.assert_array_equal(info["goal_features"], goal)
    np.testing.assert_array_equal(obs["desired_goal"], goal.astype(np.float32))
    paper = contour_features(info["goal_contour"])
    np.testing.assert_array_equal(np.delete(goal, 6), np.delete(paper, 6))
    for _ in range(3):
        obs, reward, *_, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        np.testing.assert_array_equal(info["features"], contour_features(info["contour"], variant="reflection_aware"))
        assert reward == pytest.approx(-info["shape_error"], abs=1e-6)
    jac = base.deformation_jacobian()  # the oracle differentiates the env's feature set too
    assert jac.shape == (10, 6) and np.all(np.isfinite(jac))
    base.features = "moments"
    jac_paper = base.deformation_jacobian()
    np.testing.assert_array_equal(np.delete(jac, 6, axis=0), np.delete(jac_paper, 6, axis=0))
    assert not np.allclose(jac[6], jac_paper[6])
    env.close()
    assert gym.make("ShapeServo/ElasticCable-v1").unwrapped.features == "moments"


def test_bad_object_override_raises():
    with pytest.raises(TypeError):
        ShapeServoEnv("ElasticCable", object_overrides={"lenght": 0.3})


def test_action_velocity_helpers():
    env = gym.make("ShapeServo/ElasticCable-v1").unwrapped
    assert env.control_dt == pytest.approx(1 / 30)
    v = env.action_to_velocity(np.ones(6))
    np.testing.assert_allclose(v, [0.06, 0.06, 0.2, 0.06, 0.06, 0.2])
    np.testing.assert_allclose(env.velocity_to_action(v), np.ones(6))
    np.testing.assert_allclose(env.action_to_velocity(np.full(6, 3.0)), v)
    with pytest.raises(ValueError, match="action"):
        env.action_to_velocity(np.ones(5))


def test_reset_options_fix_goal():
    env = gym.make("ShapeServo/ElasticCable-v1").unwrapped
    env.reset(seed=0)
    poses = env.scene.gripper_poses()
    target = poses + np.array([[0.02, 0.01, 0.1], [-0.03, 0.0, -0.1]])
    _, info = env.reset(seed=0, options={"goal_gripper_poses": target})
    np.testing.assert_allclose(env.goal.gripper_poses, target, atol=1e-3)
    with pytest.raises(ValueError, match="goal_gripper_poses"):
        env.reset(seed=0, options={"goal_gripper_poses": np.zeros(3)})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=0, options={"goal": 1})


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_env_matches_single(mode):
    env_id = "ShapeServo/ElasticCable-v1"
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode)
    singles = [gym.make(env_id) for _ in range(2)]
    obs_v, _ = vec.reset(seed=[5, 6])
    obs_s = [e.reset(seed=s)[0] for e, s in zip(singles, [5, 6])]
    for i in range(2):
        np.testing.assert_array_equal(obs_v["observation"][i], obs_s[i]["observation"])
    rng = np.random.default_rng(0)
    for _ in range(15):
        actions = rng.uniform(-1, 1, size=(2, 6)).astype(np.float32)
        obs_v, rew_v, term_v, trunc_v, _ = vec.step(actions)
        for i, e in enumerate(singles):
            o, r, *_ = e.step(actions[i])
            np.testing.assert_array_equal(obs_v["observation"][i], o["observation"])
            assert rew_v[i] == np.float32(r) or rew_v[i] == r
    vec.close()
    for e in singles:
        e.close()


def test_vector_sync_equals_async():
    env_id = "ShapeServo/RigidBox-v1"
    out = []
    for mode in ("sync", "async"):
        vec = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode)
        obs, _ = vec.reset(seed=11)
        rng = np.random.default_rng(1)
        traj = [obs["observation"].copy()]
        for _ in range(10):
            obs, *_ = vec.step(rng.uniform(-1, 1, size=(2, 6)).astype(np.float32))
            traj.append(obs["observation"].copy())
        vec.close()
        out.append(np.array(traj))
    np.testing.assert_array_equal(out[0], out[1])


# ---------------------------------------------------------------------------------------------- episode end


def _push_out_of_view(env, direction=(1.0, 0.0, 0.0, 1.0, 0.0, 0.0), max_steps=400):
    """Step full speed along ``direction`` until the episode ends; return the last step's results."""
    action = np.asarray(direction, dtype=np.float32)
    for _ in range(max_steps):
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return obs, reward, terminated, truncated, info
    raise AssertionError(f"the episode did not end within {max_steps} steps")


def test_a_failed_episode_is_never_a_success():
    # A tolerance above any feature error (features are clipped to [-1, 1]): every step is "within the
    # tolerance", so only the failure can make is_success False. RigidBox pushed right leaves the view in
    # about 150 steps.
    env = gym.make("ShapeServo/RigidBox-v1", terminate_on_success=False, success_tolerance=10.0)
    _, info = env.reset(seed=2000)
    assert info["is_success"] is True and info["failure"] is None
    *_, terminated, truncated, info = _push_out_of_view(env)
    assert info["failure"] == "out_of_view" and terminated and not truncated  # a failure ends the episode
    assert info["shape_error"] <= env.unwrapped.success_tolerance
    assert info["is_success"] is False
    for _ in range(2):  # later steps of the failed episode (no-ops) stay failed, not successful
        *_, terminated, _, info = env.step(np.zeros(6, dtype=np.float32))
        assert terminated and info["failure"] == "out_of_view" and info["is_success"] is False
    env.close()


def test_info_velocity_is_the_clamped_velocity():
    # Both grippers of the cable driven up at full speed: gripper 1 reaches the workspace edge first
    # (about step 110) and the clamp zeroes its vy, while gripper 2 keeps moving (the object stays in view).
    env = gym.make("ShapeServo/ElasticCable-v1", terminate_on_success=False)
    env.reset(seed=2000)
    base = env.unwrapped
    action = np.array([0.0, 1.0, 0.0, 0.0, 1.0, 0.0], dtype=np.float32)
    commanded = base.action_to_velocity(action)
    clamped = 0
    for _ in range(200):
        *_, terminated, truncated, info = env.step(action)
        assert not (terminated or truncated) and info["failure"] is None
        applied = base.scene.applied_velocity
        np.testing.assert_array_equal(info["velocity"], applied)
        if not np.array_equal(applied, commanded):
            clamped += 1
            assert not np.array_equal(info["velocity"], commanded)
            cut = applied != commanded
            assert np.all(applied[cut] == 0.0) and np.all(commanded[cut] != 0.0)  # zeroed, not scaled
            high = base.camera_config.height_m - base.scene_config.workspace_margin
            assert np.all(info["gripper_poses"][:, 1] <= high + 1e-9)
        if clamped >= 3:
            break
    assert clamped >= 3, "the grippers never reached the workspace boundary"
    env.close()


def _start_at_the_goal(env, seed):
    """Reset so that the goal is the start itself (the goal poses are the start's gripper poses)."""
    _, info = env.reset(seed=seed)
    _, info = env.reset(seed=seed, options={"goal_gripper_poses": info["gripper_poses"]})
    assert info["shape_error"] <= env.unwrapped.success_tolerance / 3
    return info


def test_success_ends_the_episode_only_with_terminate_on_success():
    zero = np.zeros(6, dtype=np.float32)
    env = gym.make("ShapeServo/RigidBox-v1")  # terminate_on_success=True, the default
    _start_at_the_goal(env, 2000)
    *_, terminated, truncated, info = env.step(zero)
    assert info["is_success"] and terminated and not truncated  # the setup really is a success
    env.close()

    env = gym.make("ShapeServo/RigidBox-v1", terminate_on_success=False)
    _start_at_the_goal(env, 2000)
    for _ in range(10):
        *_, terminated, truncated, info = env.step(zero)
        assert info["is_success"] is True and info["failure"] is None
        assert not terminated and not truncated
    *_, terminated, _, info = _push_out_of_view(env)  # but a failure still ends it
    assert terminated and info["failure"] == "out_of_view"
    env.close()
