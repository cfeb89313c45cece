"""Goal sampling: reachable by construction, seeded, closure-respecting; reward helpers."""

import numpy as np
import pytest

from shapeservo_gym.actions import velocity_limits
from shapeservo_gym.config import GripperConfig
from shapeservo_gym.presets import make_preset
from shapeservo_gym.sim import Scene
from shapeservo_gym.tasks import (
    GoalConfig,
    compute_reward,
    drive_to,
    project_to_closure,
    sample_displacement,
    sample_goal,
)

LIMITS = velocity_limits(GripperConfig())


def _observe(scene):
    return np.zeros((4, 2)), np.concatenate([scene.gripper_poses().reshape(6), [0, 0, 0, 0]])


@pytest.mark.parametrize("name", ["ArticulatedWallet", "RigidBox"])
def test_projection_satisfies_closure(name):
    scene = Scene(make_preset(name))
    rng = np.random.default_rng(0)
    for _ in range(10):
        raw = scene.gripper_poses() + rng.uniform(-0.05, 0.05, (2, 3))
        projected = project_to_closure(scene, raw)
        np.testing.assert_allclose(scene.closure_residual(projected), 0.0, atol=1e-9)
        assert np.abs(projected - raw)[:, :2].max() < 0.06 and np.abs(projected - raw)[:, 2].max() < 0.5


def test_projection_leaves_unconstrained_objects():
    scene = Scene(make_preset("ElasticCable"))
    raw = scene.gripper_poses() + 0.01
    np.testing.assert_array_equal(project_to_closure(scene, raw), raw)


def test_wallet_drive_along_projected_path_does_not_strain():
    scene = Scene(make_preset("ArticulatedWallet"))
    target = project_to_closure(scene, scene.gripper_poses() + np.array([[0.02, 0.01, 0.3], [-0.02, -0.01, -0.3]]))
    assert drive_to(scene, target, LIMITS, GoalConfig())
    assert scene.grasp_strain().max() < 2e-3
    np.testing.assert_allclose(scene.gripper_poses(), target, atol=2e-3)


def test_rigid_displacement_is_one_se2_motion():
    scene = Scene(make_preset("RigidBox"))
    poses = scene.gripper_poses()
    targets = sample_displacement(np.random.default_rng(1), poses, GoalConfig(), rigid=True)
    assert np.linalg.norm(targets[0, :2] - targets[1, :2]) == pytest.approx(np.linalg.norm(poses[0, :2] - poses[1, :2]))
    assert targets[0, 2] - poses[0, 2] == pytest.approx(targets[1, 2] - poses[1, 2])


def test_sample_goal_is_seeded_reachable_and_leaves_scene():
    scene = Scene(make_preset("ElasticCable"))
    before = scene.get_state()
    goals = [sample_goal(scene, np.random.default_rng(5), GoalConfig(), LIMITS, _observe, False)[0] for _ in range(2)]
    np.testing.assert_array_equal(goals[0].features, goals[1].features)
    for key, value in scene.get_state().items():
        np.testing.assert_array_equal(np.asarray(value), np.asarray(before[key]))
    other = sample_goal(scene, np.random.default_rng(6), GoalConfig(), LIMITS, _observe, False)[0]
    assert not np.array_equal(other.features, goals[0].features)
    # driving the real scene to the recorded poses reproduces the goal poses
    assert drive_to(scene, goals[0].gripper_poses, LIMITS, GoalConfig())
    np.testing.assert_allclose(scene.gripper_poses(), goals[0].gripper_poses, atol=1e-9)


def test_goal_config_validation():
    with pytest.raises(ValueError, match="speed_fraction"):
        GoalConfig(speed_fraction=1.5)
    with pytest.raises(ValueError, match="max_tries"):
        GoalConfig(max_tries=0)
    with pytest.raises(TypeError):
        GoalConfig(max_translaton=0.1)


def test_compute_reward_variants():
    a = np.array([[0.0, 0.0], [0.3, 0.4]])
    d = np.zeros((2, 2))
    np.testing.assert_allclose(compute_reward(a, d, "dense", 0.1), [0.0, -0.5])
    np.testing.assert_array_equal(compute_reward(a, d, "sparse", 0.1), [0.0, -1.0])
    with pytest.raises(ValueError, match="reward_type"):
        compute_reward(a, d, "shaped", 0.1)
