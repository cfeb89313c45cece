"""Feature-level mechanics and the oracle Jacobian."""

import gymnasium as gym
import numpy as np

from shapeservo_gym.envs.observation import feature_noise_floor
from shapeservo_gym.tasks import drive_to


def _rigid_motion_features(env, moves):
    scene = env.scene
    feats = [env._observe_exact(scene)[1]]
    for dx, dy, dth in moves:
        poses = scene.gripper_poses()
        centre = poses[:, :2].mean(axis=0)
        c, s = np.cos(dth), np.sin(dth)
        xy = (poses[:, :2] - centre) @ np.array([[c, -s], [s, c]]).T + centre + [dx, dy]
        target = np.column_stack([xy, poses[:, 2] + dth])
        assert drive_to(scene, target, env.velocity_limits, env.goal_config)
        feats.append(env._observe_exact(scene)[1])
    return np.array(feats)


MOVES = [(0.06, 0.0, 0.0), (0.0, -0.05, 0.3), (-0.08, 0.04, -0.5), (0.03, 0.03, 0.25)]


def test_rigid_box_shape_features_constant_image_path():
    env = gym.make("ShapeServo/RigidBox-v0").unwrapped
    env.reset(seed=0)
    floor = feature_noise_floor(env.observer, env.scene.outline(), np.random.default_rng(0).uniform(0, 1, (32, 2)))
    feats = _rigid_motion_features(env, MOVES)
    shape_spread = np.linalg.norm(feats[:, :7].std(axis=0))
    pose_spread = np.linalg.norm(feats[:, 7:].std(axis=0))
    assert shape_spread <= 3.0 * floor + 1e-9, (shape_spread, floor)
    assert pose_spread > 5 * shape_spread


def test_rigid_box_shape_features_constant_geometric_path():
    env = gym.make("ShapeServo/RigidBox-v0", contour_source="geometric").unwrapped
    env.reset(seed=0)
    feats = _rigid_motion_features(env, MOVES)
    assert np.abs(feats[:, :7] - feats[0, :7]).max() < 2e-3
    assert np.ptp(feats[:, 7]) > 0.05 and np.ptp(feats[:, 9]) > 0.05


def test_rigid_box_oracle_jacobian():
    env = gym.make("ShapeServo/RigidBox-v0").unwrapped
    env.reset(seed=1)
    jac = env.deformation_jacobian()
    assert jac.shape == (10, 6) and np.all(np.isfinite(jac))
    # moving both grippers right moves the centroid right: s8 increases
    both_right = jac[:, 0] + jac[:, 3]
    assert both_right[7] > 1.0
    both_up = jac[:, 1] + jac[:, 4]
    assert both_up[8] < -1.0  # image v points down
    # the shape rows of a common motion are (near) zero relative to the pose rows
    assert np.abs(both_right[:7]).max() < 0.05 * abs(both_right[7])


def test_oracle_matches_finite_step_and_leaves_env():
    env = gym.make("ShapeServo/ElasticCable-v0", contour_source="geometric").unwrapped
    env.reset(seed=2)
    before = env.get_state()
    jac = env.deformation_jacobian(delta=0.25)
    after = env.get_state()
    np.testing.assert_array_equal(before["scene"]["positions"], after["scene"]["positions"])
    # the response to u, relative to the drift of a zero-velocity step from the same state
    env.step(np.zeros(6))
    drift = env._features.copy()
    env.set_state(before)
    u = env.velocity_limits * np.array([0.5, -0.3, 0.4, -0.5, 0.3, 0.0])
    env.step(env.velocity_to_action(u))
    response = env._features - drift
    predicted = jac @ u * env.control_dt
    assert np.linalg.norm(response - predicted) < 0.3 * np.linalg.norm(response)
