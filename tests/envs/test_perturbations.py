"""The perturbation families (``perturbations=``): each changes what it claims, is seeded, validated, off by default."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import shapeservo_gym  # noqa: F401  (registers the envs)
from shapeservo_gym.config import CameraNoiseConfig
from shapeservo_gym.perturbations import (
    FAMILIES,
    ActuationPerturbation,
    CameraPerturbation,
    PerturbationConfig,
    TimeVaryingObject,
    UnknownObject,
)

CABLE = "ShapeServo/ElasticCable-v1"


def make(perturbations=None, env_id=CABLE, **kwargs):
    return gym.make(env_id, perturbations=perturbations, terminate_on_success=False, **kwargs).unwrapped


def actions(n, seed=0):
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, 6)).astype(np.float32)


def rollout(env, seed=3, steps=8):
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for a in actions(steps):
        obs, _, _, _, info = env.step(a)
        out.append((obs, info))
    return out


def same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    return a == b


def test_levels_and_off():
    assert not PerturbationConfig().enabled
    cfg = PerturbationConfig.from_levels(unknown_object=2, actuation=1, camera=0)
    assert cfg.unknown_object.stiffness == 1.5 and cfg.actuation.delay == 1 and cfg.camera is None
    for family in FAMILIES:
        for level in (1, 2, 3):
            assert getattr(PerturbationConfig.level(family, level), family) is not None


@pytest.mark.parametrize("perturbations", [None, PerturbationConfig()])
def test_every_family_off_is_the_default_env_bit_for_bit(perturbations):
    ref, got = rollout(make()), rollout(make(perturbations))
    for (o1, i1), (o2, i2) in zip(ref, got):
        assert same(o1, o2) and same(i1, i2)
        assert "perturbation" not in i2


@pytest.mark.parametrize("family", FAMILIES)
def test_each_family_is_reproducible_under_a_seed(family):
    cfg = PerturbationConfig.level(family, 2)
    a, b = rollout(make(cfg), seed=7), rollout(make(cfg), seed=7)
    for (o1, i1), (o2, i2) in zip(a, b):
        assert same(o1, o2) and same(i1, i2)
    assert family in a[0][1]["perturbation"]
    c = rollout(make(cfg), seed=8, steps=0)
    assert not same(a[0][1]["perturbation"], c[0][1]["perturbation"])


def bending(env, steps=25):
    """Summed |joint angle| after pushing the grippers together from a straight start."""
    env.reset(seed=0)
    push = np.array([1, 0, 0, -1, 0, 0], dtype=np.float32)
    for _ in range(steps):
        env.step(push)
    return float(np.abs(np.diff(env.scene.body_angles())).sum())


def test_stiffness_draw_scales_the_springs_and_changes_the_bending():
    cfg = PerturbationConfig(unknown_object=UnknownObject(stiffness=2.0))
    env = make(cfg, start_deformation=False, start_offset=0.0, start_rotation=0.0)
    _, info = env.reset(seed=0)
    draws = info["perturbation"]["unknown_object"]
    assert draws["mass"] == draws["damping"] == draws["friction"] == draws["grasp_force"] == 1.0
    k = draws["stiffness"]
    assert abs(np.log(k)) > 0.1
    assert env.scene.preset.bend_stiffness == pytest.approx(2e-3 * k)
    springs = [c for c in env.scene.space.constraints if hasattr(c, "stiffness")]
    assert all(s.stiffness == pytest.approx(2e-3 * k) for s in springs)
    nominal = make(None, start_deformation=False, start_offset=0.0, start_rotation=0.0)
    assert bending(env) != pytest.approx(bending(nominal), rel=1e-3)


def test_object_factors_and_object_overrides():
    cfg = PerturbationConfig(unknown_object=UnknownObject(1.5, 1.5, 1.5, 1.5, 1.5))
    env = make(cfg, env_id="ShapeServo/LinearSponge-v1", object_overrides={"axial_stiffness": 5.0})
    _, info = env.reset(seed=2)
    d = info["perturbation"]["unknown_object"]
    assert all(1 / 1.5 <= v <= 1.5 for v in d.values())
    scene = env.scene
    assert scene.preset.axial_stiffness == pytest.approx(5.0 * d["stiffness"])
    assert scene.preset.mass == pytest.approx(0.03 * d["mass"])
    assert scene.preset.axial_damping == pytest.approx(0.05 * d["damping"])
    assert scene.scene_config.velocity_retention == pytest.approx(0.02 ** d["friction"])
    assert scene.gripper_config.grasp_max_force == pytest.approx(20.0 * d["grasp_force"])
    assert env.preset.axial_stiffness == 5.0  # the nominal preset is kept


def test_stiffness_cap_keeps_the_folder_stable():
    cfg = PerturbationConfig(unknown_object=UnknownObject(stiffness=2.0, mass=2.0))
    env = make(cfg, env_id="ShapeServo/PlasticFolder-v1")
    for seed in range(6):
        env.reset(seed=seed)  # would raise in check_stability above the cap


@pytest.mark.parametrize("mode", ["ramp", "sine"])
def test_time_varying_stiffness_follows_its_schedule(mode):
    tv = TimeVaryingObject(amplitude=0.5, mode=mode, ramp_time=0.5, period=1.0)
    env = make(PerturbationConfig(time_varying=tv))
    _, info = env.reset(seed=1)
    drawn = info["perturbation"]["time_varying"]
    assert info["perturbation"]["stiffness_scale"] == 1.0
    dt, sign = env.control_dt, drawn["sign"]
    for n in range(1, 25):
        _, _, _, _, info = env.step(np.zeros(6, dtype=np.float32))
        t = (n - 1) * dt
        g = min(t / 0.5, 1.0) if mode == "ramp" else np.sin(2 * np.pi * t / drawn["period"])
        scale = info["perturbation"]["stiffness_scale"]
        assert scale == pytest.approx(1.0 + 0.5 * sign * g)
        assert env.scene.stiffness_scale == scale
    assert all(
        c.stiffness == pytest.approx(2e-3 * scale) for c in env.scene.space.constraints if hasattr(c, "stiffness")
    )
    twin = copy.deepcopy(env)
    assert twin.scene.stiffness_scale == scale
    assert env.scene.copy().stiffness_scale == scale


@pytest.mark.parametrize("k", [1, 3])
def test_a_delay_of_k_steps_shifts_the_gripper_trajectory_by_k(k):
    env, ref = make(PerturbationConfig(actuation=ActuationPerturbation(delay=k))), make()
    _, i1 = env.reset(seed=4)
    _, i2 = ref.reset(seed=4)
    assert np.array_equal(i1["gripper_poses"], i2["gripper_poses"]) and np.array_equal(
        i1["goal_features"], i2["goal_features"]
    )  # drawn after the goal: same start and goal
    seq = actions(12)
    delayed = [env.step(a)[4] for a in seq]
    nominal = [ref.step(a)[4] for a in seq]
    for t in range(len(seq) - k):
        np.testing.assert_allclose(delayed[t + k]["gripper_poses"], nominal[t]["gripper_poses"], atol=1e-12)
        np.testing.assert_array_equal(delayed[t + k]["velocity"], nominal[t]["velocity"])
    for t in range(k):
        assert not delayed[t]["velocity"].any()
    state = env.get_state()
    after = [env.step(a)[4]["gripper_poses"] for a in seq[:4]]
    env.set_state(state)
    np.testing.assert_array_equal([env.step(a)[4]["gripper_poses"] for a in seq[:4]], after)


def test_velocity_noise_and_gain_error_are_in_the_applied_velocity():
    act = ActuationPerturbation(velocity_noise=0.1, scale_error=0.2)
    env = make(PerturbationConfig(actuation=act))
    _, info = env.reset(seed=0)
    gain = info["perturbation"]["actuation"]["gain"]
    assert np.all(np.abs(gain - 1.0) <= 0.2) and not np.all(gain == 1.0)
    a = np.full(6, 0.5, dtype=np.float32)
    _, _, _, _, info = env.step(a)
    commanded = env.action_to_velocity(a)
    assert not np.allclose(info["velocity"], commanded)
    assert np.all(np.abs(info["velocity"]) <= env.velocity_limits)
    assert np.array_equal(info["velocity"], env.scene.applied_velocity)


def test_dropped_frames_repeat_the_last_contour():
    env = make(PerturbationConfig(camera=CameraPerturbation(drop_probability=0.6)))
    env.reset(seed=0)
    contours = [env.step(a)[4]["contour"] for a in actions(15)]
    repeats = [np.array_equal(c, p) for p, c in zip(contours, contours[1:])]
    assert any(repeats) and not all(repeats)


def test_calibration_error_moves_the_observed_contour_and_the_goal_alike():
    cam = CameraPerturbation(offset=6.0, rotation=0.02)
    env, ref = make(PerturbationConfig(camera=cam)), make()
    _, i1 = env.reset(seed=5)
    _, i2 = ref.reset(seed=5)
    assert np.array_equal(i1["gripper_poses"], i2["gripper_poses"])
    assert np.array_equal(env.goal.gripper_poses, ref.goal.gripper_poses)  # same goal shape ...
    du, dv = i1["perturbation"]["camera"]["offset_px"]
    shift = i1["goal_contour"].mean(axis=0) - i2["goal_contour"].mean(axis=0)
    assert np.linalg.norm(shift) > 1.0  # ... seen through the miscalibrated camera
    start_shift = i1["contour"].mean(axis=0) - i2["contour"].mean(axis=0)
    np.testing.assert_allclose(start_shift, shift, atol=2.0)


def test_occlusion_cuts_the_contour_under_a_moving_patch():
    cam = CameraPerturbation(occlusion_size=60.0, occlusion_speed=3.0)
    env, ref = make(PerturbationConfig(camera=cam)), make()
    _, i1 = env.reset(seed=5)
    _, i2 = ref.reset(seed=5)
    boxes, changed = [], []
    for a in actions(10):
        s1, s2 = env.step(a)[4], ref.step(a)[4]
        boxes.append(s1["perturbation"]["occlusion_box"])
        changed.append(not np.allclose(s1["features"], s2["features"]))
    assert len({tuple(b) for b in boxes}) > 1 and any(changed)
    assert np.array_equal(env.goal.features, ref.goal.features)  # the goal is not occluded


@pytest.mark.parametrize(
    ("build", "error", "field"),
    [
        (lambda: UnknownObject(stiffness=0.5), ValueError, "UnknownObject.stiffness"),
        (lambda: UnknownObject(mass="2"), TypeError, "UnknownObject.mass"),
        (lambda: UnknownObject(friction=float("nan")), ValueError, "UnknownObject.friction"),
        (lambda: TimeVaryingObject(amplitude=1.0), ValueError, "TimeVaryingObject.amplitude"),
        (lambda: TimeVaryingObject(mode="square"), ValueError, "TimeVaryingObject.mode"),
        (lambda: TimeVaryingObject(period=0.0), ValueError, "TimeVaryingObject.period"),
        (lambda: CameraPerturbation(drop_probability=1.0), ValueError, "CameraPerturbation.drop_probability"),
        (lambda: CameraPerturbation(offset=-1.0), ValueError, "CameraPerturbation.offset"),
        (lambda: CameraPerturbation(rotation=1.0), ValueError, "CameraPerturbation.rotation"),
        (lambda: ActuationPerturbation(delay=1.5), TypeError, "ActuationPerturbation.delay"),
        (lambda: ActuationPerturbation(delay=-1), ValueError, "ActuationPerturbation.delay"),
        (lambda: ActuationPerturbation(scale_error=1.0), ValueError, "ActuationPerturbation.scale_error"),
        (lambda: ActuationPerturbation(velocity_noise=-0.1), ValueError, "ActuationPerturbation.velocity_noise"),
        (lambda: PerturbationConfig(camera=ActuationPerturbation()), TypeError, "PerturbationConfig.camera"),
        (lambda: PerturbationConfig.level("wind", 1), ValueError, "family"),
        (lambda: PerturbationConfig.level("camera", 4), ValueError, "camera"),
        (lambda: PerturbationConfig.from_levels(wind=1), TypeError, "wind"),
        (lambda: make({"camera": 1}), TypeError, "perturbations"),
        (
            lambda: make(PerturbationConfig.level("camera", 1), camera_noise=CameraNoiseConfig(pixel_jitter=0.5)),
            ValueError,
            "camera_noise",
        ),
        (lambda: make(PerturbationConfig.level("camera", 1), obs_mode="pixels"), ValueError, "obs_mode"),
        (
            lambda: make(PerturbationConfig.level("camera", 2), contour_source="geometric"),
            ValueError,
            "contour_source",
        ),
    ],
)
def test_bad_values_raise_naming_the_field(build, error, field):
    with pytest.raises(error, match=field):
        build()
