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
    with pytest.raises(ValueError, match="^GoalConfig.speed_fraction"):
        GoalConfig(speed_fraction=1.5)
    assert GoalConfig(speed_fraction=1).speed_fraction == 1.0
    with pytest.raises(ValueError, match="^GoalConfig.max_tries"):
        GoalConfig(max_tries=0)
    with pytest.raises(TypeError, match="max_translaton"):
        GoalConfig(max_translaton=0.1)
    with pytest.raises(ValueError, match="^GoalConfig.min_feature_distance"):
        GoalConfig(min_feature_distance=-0.1)
    assert GoalConfig(min_feature_distance=0).min_feature_distance == 0.0


_REAL_FIELDS = [
    "max_translation",
    "max_rotation",
    "speed_fraction",
    "rest_speed",
    "min_feature_distance",
    "max_noise_floor",
    "min_distance_factor",
]
#: None is a valid value of these: "the feature set's" (GoalConfig.for_feature_set).
_OPTIONAL_FIELDS = {"min_feature_distance", "max_noise_floor"}
_INT_FIELDS = ["settle_steps", "rest_steps", "max_settle_steps", "max_tries"]


@pytest.mark.parametrize("field", _REAL_FIELDS + _INT_FIELDS)
@pytest.mark.parametrize(
    ("bad", "error"),
    [
        (True, TypeError),
        ("1", TypeError),
        (None, TypeError),
        (1j, TypeError),
        (float("nan"), ValueError),
        (-1, ValueError),
    ],
    ids=["bool", "str", "None", "complex", "nan", "negative"],
)
def test_goal_config_fields_follow_the_validation_rule(field, bad, error):
    if field in _INT_FIELDS and isinstance(bad, float):  # NaN: a float is the wrong type for an int field
        error = TypeError
    if bad is None and field in _OPTIONAL_FIELDS:
        assert getattr(GoalConfig(**{field: None}), field) is None
        return
    with pytest.raises(error, match=f"^GoalConfig.{field} must"):
        GoalConfig(**{field: bad})


def test_goal_config_thresholds_follow_the_feature_set():
    from shapeservo_gym.feature_sets import make_feature_set
    from shapeservo_gym.tasks import GOAL_DIFFICULTIES

    default = GoalConfig()
    assert default.min_feature_distance is None and default.max_noise_floor is None
    # unset: the default feature set's (the paper's moments): v1's values, exactly
    assert default.for_feature_set() == GoalConfig(min_feature_distance=0.08, max_noise_floor=0.01)
    assert GOAL_DIFFICULTIES["hard"].for_feature_set().min_feature_distance == 0.15
    points = make_feature_set("points", {"n_points": 64})
    resolved = GOAL_DIFFICULTIES["hard"].for_feature_set(points)
    assert resolved.min_feature_distance == 1.875 * points.min_feature_distance
    assert resolved.max_noise_floor == points.max_noise_floor
    # given values are kept as they are
    mine = GoalConfig(min_feature_distance=0.5, max_noise_floor=0.2)
    assert mine.for_feature_set(points) is mine
    partly = GoalConfig(max_noise_floor=0.2, min_distance_factor=2.0).for_feature_set(points)
    assert (partly.max_noise_floor, partly.min_feature_distance) == (0.2, 2.0 * points.min_feature_distance)
    with pytest.raises(ValueError, match="^GoalConfig.min_distance_factor"):
        GoalConfig(min_distance_factor=0.0)


def test_goal_config_stores_canonical_types():
    config = GoalConfig(max_translation=np.float32(0.05), max_tries=np.int64(3), settle_steps=np.int32(2))
    assert type(config.max_translation) is float and type(config.max_tries) is int
    assert config == GoalConfig(max_translation=float(np.float32(0.05)), max_tries=3, settle_steps=2)
    with pytest.raises(TypeError, match="^GoalConfig.max_tries must be an int"):
        GoalConfig(max_tries=3.0)


def test_compute_reward_variants():
    a = np.array([[0.0, 0.0], [0.3, 0.4]])
    d = np.zeros((2, 2))
    np.testing.assert_allclose(compute_reward(a, d, "dense", 0.1), [0.0, -0.5])
    np.testing.assert_array_equal(compute_reward(a, d, "sparse", 0.1), [0.0, -1.0])
    with pytest.raises(ValueError, match="^reward_type must be one of"):
        compute_reward(a, d, "shaped", 0.1)
    with pytest.raises(ValueError, match="did you mean 'sparse'"):
        compute_reward(a, d, "spare", 0.1)
    for bad in (None, 0, True):
        with pytest.raises(TypeError, match="^reward_type must be a str"):
            compute_reward(a, d, bad, 0.1)


@pytest.mark.parametrize("name", ["ElasticCable", "NHBeam"])
def test_start_is_at_rest(name):
    """v1: the start (settled like every goal) does not creep: with the grippers still for 5 s the contour moves
    by less than 0.5 px (v0's fixed 0.5 s settle left the cable creeping by 11 px, median)."""
    import gymnasium as gym

    import shapeservo_gym  # noqa: F401
    from shapeservo_gym.metrics import contour_distance

    env = gym.make(f"ShapeServo/{name}-v1", contour_source="geometric", terminate_on_success=False)
    for seed in (2000, 2003):
        _, info = env.reset(seed=seed)
        start = info["contour"]
        assert env.unwrapped.scene.object_speed() < 2e-4
        for _ in range(150):
            _, _, _, _, info = env.step(np.zeros(6, np.float32))
        assert contour_distance(info["contour"], start) < 0.5, seed
    env.close()


def test_settle_waits_for_rest_and_is_bounded():
    from shapeservo_gym.tasks import GoalConfig, settle

    preset = make_preset("ElasticCable")
    scene = Scene(preset, pose=(0.4, 0.3, 0.0))
    limits = velocity_limits(GripperConfig())
    v = np.array([1.0, 0.5, 0.0, -1.0, 0.0, 0.0]) * limits
    for _ in range(20):  # push the cable: it moves
        scene.step(v)
    assert scene.object_speed() > 1e-3
    steps = settle(scene, GoalConfig())
    assert 15 < steps <= 400 and scene.object_speed() < 2e-4
    moving = scene.copy()
    for _ in range(5):
        moving.step(v)
    assert settle(moving, GoalConfig(settle_steps=15, max_settle_steps=20)) == 20  # the cap
    with pytest.raises(ValueError, match="max_settle_steps"):
        GoalConfig(settle_steps=30, max_settle_steps=20)
    with pytest.raises(ValueError, match="rest_speed"):
        GoalConfig(rest_speed=0.0)


#: Per observed candidate: (distance to the start as a multiple of ``1e6``, noise floor) and the index of
#: the candidate with the best margin ``min(distance / (1e6 * scale), 0.01 / floor)``, where the shrinking
#: ``scale`` (0.85^j, j <= 4, so in [0.52, 1]) cannot change the order. No candidate passes both soft tests
#: (a distance below 0.52e6 always fails, one above 1e6 always passes).
FALLBACK_CASES = {
    # every candidate too close to the start (min_feature_distance = 1e6): the farthest wins
    "distance": ([(0.01, 0.0), (0.5, 0.0), (0.05, 0.0), (0.02, 0.0), (0.005, 0.0)], 1),
    # every candidate too noisy (max_noise_floor = 0.01): the quietest wins
    "noise_floor": ([(1e7, 0.5), (1e7, 0.02), (1e7, 0.9), (1e7, 0.03), (1e7, 0.2)], 1),
    # the margin is that of the worse test: far but very noisy (0) and quiet but close (2) lose to 1
    "both": ([(10.0, 1.0), (0.3, 0.02), (0.05, 0.001), (5.0, 0.1), (0.01, 0.011)], 1),
}


@pytest.mark.parametrize("case", sorted(FALLBACK_CASES))
def test_sample_goal_falls_back_to_the_best_margin(case):
    """When no candidate passes the soft tests (distance to the start, noise floor), the one with the
    best margin is returned, with its own settled scene; not the first, last or worst one."""
    values, best = FALLBACK_CASES[case]
    scene = Scene(make_preset("RigidBox"))  # every candidate drive of the box is physically valid
    start = np.zeros(10)
    seen = []

    def observe(candidate):
        distance = values[len(seen)][0] * 1e6
        seen.append(candidate.gripper_poses())
        return np.zeros((4, 2)), start + distance * np.eye(10)[0]

    def noise_floor(candidate):
        np.testing.assert_array_equal(candidate.gripper_poses(), seen[-1])  # the candidate just observed
        return values[len(seen) - 1][1]

    config = GoalConfig(max_tries=len(values), min_feature_distance=1e6 if case != "noise_floor" else 0.0)
    goal, settled = sample_goal(
        scene, np.random.default_rng(3), config, LIMITS, observe, True, start_features=start, noise_floor=noise_floor
    )
    assert len(seen) == len(values)  # all candidates were tried: none passed
    assert goal.features[0] == values[best][0] * 1e6
    np.testing.assert_array_equal(goal.gripper_poses, seen[best])
    np.testing.assert_array_equal(settled.gripper_poses(), seen[best])
