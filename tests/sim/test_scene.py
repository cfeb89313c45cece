import math
import pickle

import numpy as np
import pymunk
import pytest

from shapeservo_gym.config import GripperConfig, SceneConfig
from shapeservo_gym.presets import PRESETS, make_preset
from shapeservo_gym.sim import Scene
from shapeservo_gym.sim.objects import grasp_closure
from shapeservo_gym.sim.scene import STATE_KEYS, solver_cache_layout

NAMES = list(PRESETS)
LIMITS = np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2])


def random_velocities(seed, n):
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, 6)) * LIMITS


def signed_area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def is_simple(poly):
    """No two non-adjacent edges of the closed polygon intersect."""
    m = len(poly)
    edges = [(poly[i], poly[(i + 1) % m]) for i in range(m)]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    for i in range(m):
        for j in range(i + 2, m):
            if i == 0 and j == m - 1:
                continue
            (p1, p2), (q1, q2) = edges[i], edges[j]
            d1, d2 = cross(q1, q2, p1), cross(q1, q2, p2)
            d3, d4 = cross(p1, p2, q1), cross(p1, p2, q2)
            if d1 * d2 < 0 and d3 * d4 < 0:
                return False
    return True


def assert_states_equal(a, b):
    assert set(a) == set(b) == set(STATE_KEYS)
    for key in STATE_KEYS:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.mark.parametrize("name", NAMES)
def test_construction_geometry(name):
    preset = make_preset(name)
    scene = Scene(preset)
    n = scene.object.body_count
    assert scene.keypoints().shape == (n, 2)
    assert scene.gripper_poses().shape == (2, 3)
    poly = scene.outline()
    assert poly.ndim == 2 and poly.shape[1] == 2 and poly.dtype == np.float64
    assert not np.allclose(poly[0], poly[-1])
    assert signed_area(poly) > 0  # counter-clockwise
    assert is_simple(poly)
    chamfer = getattr(preset, "chamfer", 0.0)
    assert signed_area(poly) == pytest.approx(preset.length * preset.width - chamfer**2 / 2, rel=0.02)
    # default pose: the chord centred in the camera view, horizontal
    centre = scene.object.centerline(scene.keypoints(), scene.body_angles())
    np.testing.assert_allclose((centre[0] + centre[-1]) / 2, [0.4, 0.3], atol=1e-12)
    assert abs(centre[-1, 1] - centre[0, 1]) < 1e-12
    np.testing.assert_allclose(scene.grasp_strain(), 0.0, atol=1e-12)
    assert scene.failure is None and scene.time == 0.0 and scene.exact_replay
    assert scene.space.gravity == (0.0, 0.0)
    assert scene.space.damping == scene.scene_config.velocity_retention
    assert all(g.body_type == pymunk.Body.KINEMATIC for g in scene.grippers)
    assert scene.space.current_time_step == scene.scene_config.substep_dt


def test_pose_moves_and_turns_the_object():
    preset = make_preset("RigidBox")
    base = Scene(preset).outline()
    turned = Scene(preset, pose=(0.3, 0.25, math.pi / 2)).outline()
    c, s = 0.0, 1.0
    expected = (base - [0.4, 0.3]) @ np.array([[c, -s], [s, c]]).T + [0.3, 0.25]
    np.testing.assert_allclose(turned, expected, atol=1e-12)
    with pytest.raises(ValueError, match="^pose must have shape"):
        Scene(preset, pose=(0.1, 0.2))
    with pytest.raises(ValueError, match="^pose must be finite"):
        Scene(preset, pose=(0.1, np.nan, 0.0))
    for bad in (("0.1", "0.2", "0"), (0.1, 0.2, 1j), (True, False, True), [0.1, 0.2, None]):
        with pytest.raises(TypeError, match="^pose must be"):
            Scene(preset, pose=bad)


def test_outline_is_the_exact_box_and_keypoints_follow_the_bodies():
    scene = Scene(make_preset("RigidBox", chamfer=0.0))
    np.testing.assert_allclose(scene.outline(), [[0.25, 0.25], [0.55, 0.25], [0.55, 0.35], [0.25, 0.35]], atol=1e-12)
    clipped = Scene(make_preset("RigidBox", chamfer=0.04))  # the default: one corner cut at 45 degrees
    np.testing.assert_allclose(
        clipped.outline(), [[0.25, 0.25], [0.51, 0.25], [0.55, 0.29], [0.55, 0.35], [0.25, 0.35]], atol=1e-12
    )
    cable = Scene(make_preset("ElasticCable"))
    np.testing.assert_array_equal(cable.keypoints(), [tuple(b.position) for b in cable.object.bodies])
    np.testing.assert_allclose(cable.object.outline(), cable.outline(), atol=0)


def test_step_rejects_bad_velocities_without_side_effects():
    scene = Scene(make_preset("ElasticCable"))
    before = scene.get_state()
    for bad in (np.zeros(5), np.zeros((2, 3)), [0, 0, np.nan, 0, 0, 0], [np.inf, 0, 0, 0, 0, 0]):
        with pytest.raises(ValueError, match="^velocity must"):
            scene.step(bad)
    for bad in (np.zeros(6, complex), np.zeros(6, bool), ["0"] * 6, [0.0] * 5 + [None]):
        with pytest.raises(TypeError, match="^velocity must be real numbers"):
            scene.step(bad)
    assert_states_equal(before, scene.get_state())


def test_step_does_not_write_into_the_callers_velocity():
    scene = Scene(make_preset("ElasticCable"))
    v = np.array([-5.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # gripper 1 would leave the view: the clamp zeroes vx1
    for _ in range(30):
        scene.step(v)
    assert scene.applied_velocity[0] == 0.0 and v[0] == -5.0


@pytest.mark.parametrize("name", ["ElasticCable", "RigidBox"])
def test_kinematic_grippers_move_by_exactly_v_dt(name):
    scene = Scene(make_preset(name))
    v = np.array([0.05, -0.03, 0.2, -0.04, 0.02, -0.1])
    start = scene.gripper_poses()
    for k in range(1, 31):
        scene.step(v)
        np.testing.assert_array_equal(scene.applied_velocity, v)
        expected = start + k * scene.control_dt * v.reshape(2, 3)
        np.testing.assert_allclose(scene.gripper_poses(), expected, rtol=0, atol=1e-12)
    for g, (vx, vy, w) in zip(scene.grippers, v.reshape(2, 3)):
        assert tuple(g.velocity) == (vx, vy) and g.angular_velocity == w
    assert scene.time == pytest.approx(1.0)


def test_setting_gripper_velocities_once_per_period_equals_every_substep():
    velocities = random_velocities(5, 20)
    once, every = Scene(make_preset("NHBeam")), Scene(make_preset("NHBeam"))
    for v in velocities:
        once.step(v)
        for _ in range(every.scene_config.substeps):
            for gripper, (vx, vy, w) in zip(every.grippers, v.reshape(2, 3)):
                gripper.velocity = (vx, vy)
                gripper.angular_velocity = w
            every.space.step(every.scene_config.substep_dt)
    positions = np.array([tuple(b.position) for b in [*every.object.bodies, *every.grippers]])
    np.testing.assert_array_equal(once.get_state()["positions"], positions)


def test_workspace_clamp_keeps_grippers_inside():
    scene = Scene(make_preset("ArticulatedWallet"))
    margin = scene.scene_config.workspace_margin
    for v in ([-0.06, 0.06, 0, -0.06, 0.06, 0], [0.06, -0.06, 0, 0.06, -0.06, 0]):
        for _ in range(400):
            scene.step(np.array(v))
            xy = scene.gripper_poses()[:, :2]
            assert np.all(xy >= margin - 1e-12) and np.all(xy[:, 0] <= 0.8 - margin + 1e-12)
            assert np.all(xy[:, 1] <= 0.6 - margin + 1e-12)
        np.testing.assert_array_equal(scene.applied_velocity[[0, 1, 3, 4]], 0.0)
    assert scene.failure is None
    # in the bottom-right corner: +x and -y are clamped to zero, the other components pass
    scene.step(np.array([0.06, 0.06, 0.1, -0.06, -0.06, 0.0]))
    np.testing.assert_array_equal(scene.applied_velocity, [0.0, 0.06, 0.1, -0.06, 0.0, 0.0])


@pytest.mark.parametrize("poison", ["nan_velocity", "huge_velocity", "huge_spin", "nan_position"])
def test_health_check_reports_physics_failure_and_keeps_accessors_finite(poison):
    scene = Scene(make_preset("ElasticCable"))
    for v in random_velocities(0, 10):
        scene.step(v)
    good = scene.get_state()
    body = scene.object.bodies[7]
    if poison == "nan_velocity":
        body.velocity = (math.nan, 0.0)
    elif poison == "huge_velocity":
        body.velocity = (1e3, 0.0)
    elif poison == "huge_spin":
        body.angular_velocity = 1e4
    else:
        body.position = (math.nan, math.nan)
    scene.step(np.zeros(6))
    assert scene.failure == "physics"
    for value in (scene.outline(), scene.keypoints(), scene.gripper_poses(), scene.grasp_strain()):
        assert np.all(np.isfinite(value))
    state = scene.get_state()
    for key in ("positions", "angles", "velocities", "angular_velocities"):
        np.testing.assert_array_equal(state[key], good[key])
    assert np.all(state["impulses"] == 0.0)
    assert str(state["failure"]) == "physics" and state["steps"] == good["steps"]
    # later steps are no-ops
    scene.step(LIMITS)
    np.testing.assert_array_equal(scene.applied_velocity, 0.0)
    np.testing.assert_array_equal(scene.get_state()["positions"], good["positions"])
    # restoring a healthy state clears the failure
    scene.set_state(good)
    assert scene.failure is None
    scene.step(np.zeros(6))
    assert scene.failure is None


@pytest.mark.parametrize("name", NAMES)
def test_same_inputs_give_bitwise_identical_states(name):
    a, b = Scene(make_preset(name)), Scene(make_preset(name))
    for v in random_velocities(1, 60):
        a.step(v)
        b.step(v)
    assert_states_equal(a.get_state(), b.get_state())
    np.testing.assert_array_equal(a.outline(), b.outline())


@pytest.mark.parametrize("name", NAMES)
def test_set_state_round_trip_and_exact_replay(name):
    velocities = random_velocities(2, 150)
    scene = Scene(make_preset(name))
    for v in velocities[:50]:
        scene.step(v)
    snapshot = scene.get_state()
    assert snapshot["impulses"].any()  # warm-start caches are part of the state
    for v in velocities[50:]:
        scene.step(v)
    final = scene.get_state()

    fresh = Scene(make_preset(name))
    fresh.set_state(snapshot)
    assert_states_equal(fresh.get_state(), snapshot)
    for v in velocities[50:]:
        fresh.step(v)
    assert_states_equal(fresh.get_state(), final)

    scene.set_state(snapshot)  # rewind the original itself
    for v in velocities[50:]:
        scene.step(v)
    assert_states_equal(scene.get_state(), final)


def test_warm_start_impulses_are_needed_for_exact_replay():
    velocities = random_velocities(3, 120)
    scene = Scene(make_preset("ElasticCable"))
    for v in velocities[:60]:
        scene.step(v)
    snapshot = scene.get_state()
    for v in velocities[60:]:
        scene.step(v)
    cold = Scene(make_preset("ElasticCable"))
    cold.set_state({**snapshot, "impulses": np.zeros_like(snapshot["impulses"])})
    for v in velocities[60:]:
        cold.step(v)
    assert not np.array_equal(cold.get_state()["positions"], scene.get_state()["positions"])


@pytest.mark.parametrize("name", ["ElasticCable", "LinearSponge", "ArticulatedWallet"])
def test_copy_is_independent_and_replays_bit_for_bit(name):
    velocities = random_velocities(4, 100)
    scene = Scene(make_preset(name))
    for v in velocities[:40]:
        scene.step(v)
    before = scene.get_state()
    twin = scene.copy()
    assert_states_equal(twin.get_state(), before)
    for v in velocities[40:]:
        twin.step(v)
    assert_states_equal(scene.get_state(), before)  # the original did not move
    for v in velocities[40:]:
        scene.step(v)
    assert_states_equal(scene.get_state(), twin.get_state())
    assert twin.space is not scene.space


@pytest.mark.parametrize("name", ["ElasticCable", "NHBeam", "ArticulatedWallet"])
def test_copy_into_an_earlier_copy_replays_bit_for_bit(name):
    velocities = random_velocities(6, 120)
    scene = Scene(make_preset(name))
    for v in velocities[:30]:
        scene.step(v)
    twin = scene.copy()
    for v in velocities[30:60]:  # the copy goes its own way, at another stiffness
        twin.step(v[::-1])
    twin.set_stiffness_scale(1.7)
    scene.set_stiffness_scale(0.8)
    for v in velocities[30:60]:
        scene.step(v)
    before = scene.get_state()
    assert scene.copy(into=twin) is twin
    assert twin.stiffness_scale == 0.8
    assert_states_equal(twin.get_state(), before)
    new = scene.copy()
    for v in velocities[60:]:
        twin.step(v)
        new.step(v)
        scene.step(v)
    assert_states_equal(twin.get_state(), new.get_state())
    assert_states_equal(twin.get_state(), scene.get_state())
    # back to the built stiffness: the springs' built values exactly
    scene.set_stiffness_scale(1.0)
    scene.copy(into=twin)
    kinds = (pymunk.DampedSpring, pymunk.DampedRotarySpring)
    built = Scene(make_preset(name))
    assert [c.stiffness for c in twin.space.constraints if isinstance(c, kinds)] == [
        c.stiffness for c in built.space.constraints if isinstance(c, kinds)
    ]


def test_copy_into_a_scene_of_another_build_raises():
    scene = Scene(make_preset("NHBeam"))
    for other in (Scene(make_preset("NHBeam")), Scene(make_preset("NHBeam"), pose=(0.3, 0.3, 0.1))):
        with pytest.raises(ValueError, match="another preset, config or pose"):
            scene.copy(into=other)  # an equal preset is not enough: the same objects, the same pose
    twin = scene.copy()
    assert scene.copy(into=twin) is twin


def test_health_check_bound_agrees_with_the_per_body_rule():
    """The one-reduction bound decides as the rule on every body does, at and around the limits."""
    scene = Scene(make_preset("ElasticCable"))
    cfg = scene.scene_config
    v_max, w_max = float(cfg.max_speed), float(cfg.max_angular_speed)
    rng = np.random.default_rng(0)
    n = len(scene.object.bodies) + 2

    def rule(rec):
        speed_sq = rec[:, 3] ** 2 + rec[:, 4] ** 2
        return bool(np.isfinite(rec).all() and speed_sq.max() <= v_max**2 and np.abs(rec[:, 5]).max() <= w_max)

    decided = {True: 0, False: 0}
    for k in range(3000):
        rec = rng.normal(size=(n, 6)) * 0.1
        i, j = rng.integers(n, size=2)
        # one body fast along x, another (or the same) along y: the bound can exceed the limit while no body does
        rec[i, 3] = rng.choice([-1.0, 1.0]) * v_max * rng.uniform(0.5, 1.05)
        rec[j, 4] = rng.choice([-1.0, 1.0]) * v_max * rng.uniform(0.5, 1.05)
        rec[rng.integers(n), 5] = w_max * rng.uniform(0.9, 1.05)
        if k % 50 == 0:
            rec[rng.integers(n), rng.integers(6)] = rng.choice([math.nan, math.inf, -math.inf])
        if k % 97 == 0:
            rec[i, 3], rec[i, 4], rec[i, 5] = v_max, 0.0, w_max  # exactly at the limits: healthy
        expected = rule(rec)
        assert scene._healthy(rec) is expected, rec
        decided[expected] += 1
    assert min(decided.values()) > 300  # both answers were exercised


def test_set_state_rejects_malformed_states():
    scene = Scene(make_preset("NHBeam"))
    state = scene.get_state()
    with pytest.raises(ValueError, match="missing"):
        scene.set_state({k: v for k, v in state.items() if k != "impulses"})
    with pytest.raises(ValueError, match="positions"):
        scene.set_state({**state, "positions": state["positions"][:-1]})
    with pytest.raises(ValueError, match="impulses"):
        scene.set_state({**state, "impulses": np.zeros(3)})
    with pytest.raises(ValueError, match="finite"):
        scene.set_state({**state, "velocities": np.full_like(state["velocities"], np.nan)})
    with pytest.raises(ValueError, match="failure"):
        scene.set_state({**state, "failure": np.array("melted")})
    with pytest.raises(TypeError, match=r"^state\['angles'\] must be real numbers"):
        scene.set_state({**state, "angles": state["angles"].astype(complex)})
    with pytest.raises(TypeError, match=r"^state\['applied_velocity'\] must be real numbers"):
        scene.set_state({**state, "applied_velocity": np.zeros(6, bool)})
    assert_states_equal(state, scene.get_state())


def test_grasp_strain_matches_the_anchor_geometry_and_slip_flag():
    scene = Scene(make_preset("RigidBox"), gripper_config=GripperConfig(grasp_max_force=2.0))
    for _ in range(30):
        scene.step(np.array([-0.06, 0.0, 0.2, 0.06, 0.0, 0.0]))  # pull apart and twist: impossible
    strain = scene.grasp_strain()
    box = scene.object.bodies[0]
    for k, (end, gripper) in enumerate(zip(scene.object.ends, scene.grippers)):
        errors = []
        for anchor in end.anchors:
            offset = (anchor[0] - end.point[0], anchor[1] - end.point[1])
            errors.append((gripper.local_to_world(offset) - box.local_to_world(anchor)).length)
        assert strain[k] == pytest.approx(max(errors), abs=1e-12)
    assert np.all(strain > scene.gripper_config.slip_distance)
    np.testing.assert_array_equal(scene.grasp_slipping(), [True, True])
    assert scene.failure is None


def test_solver_cache_layout_is_verified():
    layout = solver_cache_layout()
    assert layout is not None and set(layout) == {pymunk.PivotJoint, pymunk.SlideJoint, pymunk.GearJoint}


def test_control_dt_and_substeps_follow_the_config():
    config = SceneConfig(substep_dt=1 / 600, substeps=20)
    scene = Scene(make_preset("PlasticFolder"), scene_config=config)
    assert scene.control_dt == config.control_dt
    x0 = scene.gripper_poses()[0, 0]
    scene.step(np.array([0.06, 0, 0, 0, 0, 0]))
    assert scene.gripper_poses()[0, 0] == pytest.approx(x0 + 0.06 * config.control_dt)
    with pytest.raises(TypeError, match="scene_config"):
        Scene(make_preset("PlasticFolder"), scene_config={"substeps": 3})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("cls", "field", "bad", "error"),
    [
        (SceneConfig, "substep_dt", 0.0, ValueError),
        (SceneConfig, "substep_dt", np.nan, ValueError),
        (SceneConfig, "substep_dt", True, TypeError),
        (SceneConfig, "substep_dt", "1/300", TypeError),
        (SceneConfig, "substeps", 0, ValueError),
        (SceneConfig, "substeps", 10.0, TypeError),
        (SceneConfig, "substeps", True, TypeError),
        (SceneConfig, "iterations", None, TypeError),
        (SceneConfig, "velocity_retention", 0.0, ValueError),
        (SceneConfig, "velocity_retention", 1.5, ValueError),
        (SceneConfig, "workspace_margin", -0.01, ValueError),
        (SceneConfig, "workspace_margin", np.inf, ValueError),
        (SceneConfig, "max_speed", 0, ValueError),
        (SceneConfig, "max_angular_speed", "100", TypeError),
        (GripperConfig, "v_max", 0.0, ValueError),
        (GripperConfig, "w_max", np.nan, ValueError),
        (GripperConfig, "grasp_max_force", True, TypeError),
        (GripperConfig, "slip_distance", "0.01", TypeError),
        (GripperConfig, "marker_radius", -1.0, ValueError),
    ],
)
def test_scene_and_gripper_config_validation(cls, field, bad, error):
    with pytest.raises(error, match=f"^{cls.__name__}.{field} must"):
        cls(**{field: bad})


def test_configs_store_canonical_types_and_reject_unknown_keys():
    config = SceneConfig(substeps=np.int64(10), velocity_retention=1, workspace_margin=0)
    assert type(config.substeps) is int and type(config.velocity_retention) is float
    assert config == SceneConfig(substeps=10, velocity_retention=1.0, workspace_margin=0.0)
    assert GripperConfig(v_max=np.float64(0.06)) == GripperConfig()
    with pytest.raises(TypeError, match="substep"):
        SceneConfig(substep=1 / 300)  # type: ignore[call-arg]
    with pytest.raises(TypeError, match="vmax"):
        GripperConfig(vmax=0.1)  # type: ignore[call-arg]


@pytest.mark.parametrize(
    ("name", "n_residuals"),
    [("RigidBox", 3), ("ArticulatedWallet", 1), ("ElasticCable", 0), ("LinearSponge", 0), ("NHBeam", 0)],
)
def test_closure_residual_vanishes_at_rest_and_predicts_strain(name, n_residuals):
    scene = Scene(make_preset(name))
    r = scene.closure_residual()
    assert r.shape == (n_residuals,)
    np.testing.assert_allclose(r, 0.0, atol=1e-12)
    if n_residuals:
        # an approach violates the closure, and driving it strains the grasp by about as much
        poses = scene.gripper_poses() + np.array([[0.01, 0, 0], [-0.01, 0, 0]])
        assert np.max(np.abs(scene.closure_residual(poses))) > 0.015
        for _ in range(10):
            scene.step(np.array([0.03, 0, 0, -0.03, 0, 0]))
        assert scene.grasp_strain().max() > 0.005


def test_two_panel_wallet_closure():
    scene = Scene(make_preset("ArticulatedWallet", n_panels=2))
    assert scene.closure_residual().shape == (2,)
    np.testing.assert_allclose(scene.closure_residual(), 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("name", "kw"), [("RigidBox", {}), ("ArticulatedWallet", {}), ("ArticulatedWallet", {"n_panels": 2})]
)
def test_grasp_closure_from_the_preset_is_the_scene_s_and_pickles(name, kw):
    preset = make_preset(name, **kw)
    scene = Scene(preset)
    closure = grasp_closure(preset)
    assert closure == scene.object.closure()
    assert pickle.loads(pickle.dumps(closure)) == closure
    rng = np.random.default_rng(0)
    poses = scene.gripper_poses() + rng.normal(0.0, 0.01, (5, 2, 3))
    np.testing.assert_array_equal(closure.residual(poses), scene.closure_residual(poses))
    assert closure.residual(poses).shape == (5, closure.size)


@pytest.mark.parametrize("name", ["ElasticCable", "LinearSponge", "PlasticFolder", "NHBeam"])
def test_objects_with_three_or_more_internal_degrees_of_freedom_have_no_grasp_closure(name):
    assert grasp_closure(make_preset(name)) is None
    assert Scene(make_preset(name)).object.closure() is None


def test_grasp_closure_jacobian_in_closed_form():
    # the box: d = p2 - p1 - (xl - xf) u1(th1), a = wrap(th2 - th1) l/2
    box = grasp_closure(make_preset("RigidBox"))
    (half,), span = box.half_lengths, box.last_point - box.first_point
    th1 = 0.3
    poses = np.array([[0.3, 0.2, th1], [0.5, 0.25, th1 + 0.01]])
    expected = np.zeros((3, 6))
    expected[:2, 0:2], expected[:2, 3:5] = -np.eye(2), np.eye(2)
    expected[:2, 2] = span * np.array([np.sin(th1), -np.cos(th1)])
    expected[2, 2], expected[2, 5] = -half, half
    np.testing.assert_allclose(box.jacobian(poses), expected, atol=1e-7)
    # the three-panel wallet: one residual |J1 - J2| - l1, its gradient the unit gap direction at each joint
    wallet = grasp_closure(make_preset("ArticulatedWallet"))
    h = wallet.half_lengths
    poses = np.array([[0.2, 0.3, 0.1], [0.45, 0.32, -0.2]])
    u1, u2 = (np.array([np.cos(a), np.sin(a)]) for a in poses[:, 2])
    n1, n2 = (np.array([-np.sin(a), np.cos(a)]) for a in poses[:, 2])
    gap = poses[0, :2] + (h[0] - wallet.first_point) * u1 - poses[1, :2] - (-h[2] - wallet.last_point) * u2
    g = gap / np.linalg.norm(gap)
    expected = np.concatenate(
        [g, [g @ n1 * (h[0] - wallet.first_point)], -g, [-(g @ n2) * (-h[2] - wallet.last_point)]]
    )
    np.testing.assert_allclose(wallet.jacobian(poses)[0], expected, atol=1e-7)
    np.testing.assert_allclose(wallet.residual(poses), [np.linalg.norm(gap) - 2 * h[1]], atol=1e-15)
