"""Feature-level mechanics and the oracle Jacobian."""

import gymnasium as gym
import numpy as np
import pytest

from shapeservo_gym.config import CameraNoiseConfig
from shapeservo_gym.envs.observation import feature_noise_floor
from shapeservo_gym.tasks import drive_to


def _rigid_motion_features(env, moves):
    scene = env.scene
    feats = [env.task.observe(scene)[1]]
    for dx, dy, dth in moves:
        poses = scene.gripper_poses()
        centre = poses[:, :2].mean(axis=0)
        c, s = np.cos(dth), np.sin(dth)
        xy = (poses[:, :2] - centre) @ np.array([[c, -s], [s, c]]).T + centre + [dx, dy]
        target = np.column_stack([xy, poses[:, 2] + dth])
        assert drive_to(scene, target, env.velocity_limits, env.goal_config)
        feats.append(env.task.observe(scene)[1])
    return np.array(feats)


MOVES = [(0.06, 0.0, 0.0), (0.0, -0.05, 0.3), (-0.08, 0.04, -0.5), (0.03, 0.03, 0.25)]


def test_rigid_box_shape_features_constant_image_path():
    env = gym.make("ShapeServo/RigidBox-v1").unwrapped
    env.reset(seed=0)
    floor = feature_noise_floor(env.observer, env.scene.outline(), np.random.default_rng(0).uniform(0, 1, (32, 2)))
    feats = _rigid_motion_features(env, MOVES)
    shape_spread = np.linalg.norm(feats[:, :7].std(axis=0))
    pose_spread = np.linalg.norm(feats[:, 7:].std(axis=0))
    assert shape_spread <= 3.0 * floor + 1e-9, (shape_spread, floor)
    assert pose_spread > 5 * shape_spread


def test_rigid_box_shape_features_constant_geometric_path():
    env = gym.make("ShapeServo/RigidBox-v1", contour_source="geometric").unwrapped
    env.reset(seed=0)
    feats = _rigid_motion_features(env, MOVES)
    assert np.abs(feats[:, :7] - feats[0, :7]).max() < 2e-3
    assert np.ptp(feats[:, 7]) > 0.05 and np.ptp(feats[:, 9]) > 0.05


def test_rigid_box_oracle_jacobian():
    env = gym.make("ShapeServo/RigidBox-v1").unwrapped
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
    env = gym.make("ShapeServo/ElasticCable-v1", contour_source="geometric").unwrapped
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


# ---------------------------------------------------------------- the quasi-static oracle (issue 11, point 5)
def _settled_probe(scene, j, sign, delta, steps, settle, limits):
    """A copy of ``scene`` driven ``steps`` periods at ``sign * delta * limits[j]`` on axis j, then at rest."""
    probe = scene.copy()
    velocity = np.zeros(6)
    velocity[j] = sign * delta * limits[j]
    for _ in range(steps):
        probe.step(velocity)
    for _ in range(settle):
        probe.step(np.zeros(6))
    return probe


def _box_pose(scene):
    """World perimeter centroid of the box outline (m) and the box body's angle (rad)."""
    p = scene.outline()
    q = np.roll(p, -1, axis=0)
    length = np.linalg.norm(q - p, axis=1)
    centroid = (0.5 * (p + q) * length[:, None]).sum(axis=0) / length.sum()
    return np.array([centroid[0], centroid[1], scene.body_angles()[0]])


def test_quasi_static_oracle_rigid_box_closed_form():
    env = gym.make("ShapeServo/RigidBox-v1").unwrapped
    env.reset(seed=1)
    delta, steps, settle = 0.5, 1, 90  # the documented quasi-static defaults, passed explicitly
    jac = env.deformation_jacobian(delta, steps, method="quasi_static", settle_steps=settle)
    np.testing.assert_array_equal(jac, env.deformation_jacobian(method="quasi_static"))
    # a rigid motion leaves s1..s7 unchanged
    assert np.linalg.norm(jac[:7]) < 1e-6 * np.linalg.norm(jac[7:])
    # rows 7..9 from the box's own pose, probed the same way, through the analytic rigid-motion feature map
    lim, dt = env.velocity_limits, env.control_dt
    pose_jac = np.column_stack(
        [
            (
                _box_pose(_settled_probe(env.scene, j, 1.0, delta, steps, settle, lim))
                - _box_pose(_settled_probe(env.scene, j, -1.0, delta, steps, settle, lim))
            )
            / (2.0 * delta * lim[j] * steps * dt)
            for j in range(6)
        ]
    )
    cam = env.camera_config
    W, H, ppm = cam.width_px, cam.height_px, cam.px_per_m
    expected = np.vstack(
        [
            2.0 * ppm / W * pose_jac[0],  # s8 = (2 u - W) / W, u = x ppm
            -2.0 * ppm / H * pose_jac[1],  # s9 = (2 v - H) / H, v = H - y ppm
            -pose_jac[2] / np.pi,  # s10 = image angle / pi; v points down, so it turns against the world angle
        ]
    )
    for row in range(3):
        # measured <= 6e-4 (outline-polygon vs resampled-contour centroid); a sign or factor 2 gives >= 1
        err = np.linalg.norm(jac[7 + row] - expected[row])
        assert err <= 5e-3 * np.linalg.norm(expected[row]), (row, jac[7 + row], expected[row])
    assert np.linalg.norm(expected[2]) > 0.5  # the angle row is exercised (a y stroke turns the box)


def _rigid_motions(env):
    """``R`` (6, 3), gripper velocities of rigid motions of the pair, and ``M`` (10, 3), the feature rates they give.

    Columns: a translation along x and along y (1 m/s), and a rotation (1 rad/s) about the grippers' midpoint ``m``,
    under which gripper ``i`` moves at ``(-(y_i - m_y), x_i - m_x, 1)``. A rigid motion carries the settled object
    along rigidly (no gravity, and the table's friction is viscous, so nothing anchors it at rest): s1..s7 stay, the
    centroid ``c`` moves by the motion (``s8 = 2 x / W - 1``, ``s9 = 1 - 2 y / H``) and the image angle turns
    against the world angle (``s10 = angle / pi``, v pointing down).
    """
    poses = env.scene.gripper_poses()
    m = poses[:, :2].mean(axis=0)
    R = np.zeros((6, 3))
    R[[0, 3], 0] = 1.0
    R[[1, 4], 1] = 1.0
    for i in range(2):
        R[3 * i : 3 * i + 3, 2] = (-(poses[i, 1] - m[1]), poses[i, 0] - m[0], 1.0)
    W, H = env.camera_config.width_m, env.camera_config.height_m
    s = env.task.observe(env.scene)[1]
    c = np.array([(s[7] + 1.0) * W / 2.0, (1.0 - s[8]) * H / 2.0])
    M = np.zeros((10, 3))
    M[7, 0], M[8, 1] = 2.0 / W, -2.0 / H
    M[7, 2], M[8, 2], M[9, 2] = -2.0 / W * (c[1] - m[1]), -2.0 / H * (c[0] - m[0]), -1.0 / np.pi
    return R, M


@pytest.mark.parametrize("name", ["ElasticCable", "LinearSponge", "PlasticFolder", "NHBeam"])
def test_quasi_static_oracle_follows_rigid_motions_of_the_grasps(name):
    """The quasi-static ``J``, probed one gripper axis at a time, adds up to the closed-form response of a rigid motion.

    Physics and oracle at once: a deformable held at both ends and moved rigidly by both grippers settles into the
    same shape, moved (measured on seeds 0-9: the pose rows within 0.5 % in the median, 6 % at worst on the beam;
    the shape rows at 0-0.7 % of the shape response's size in the median). The shape rows are checked by their median
    over the seeds, since near a zero of phi_7, where ``log|phi_7|`` is steep, the single-axis probes do not add up
    (the sponge's seed 3). The wallet and the box are left out: their two rigid grasps close a kinematic loop, so a
    one-gripper probe strains the grasps and the sum is not the rigid motion (the box's pose rows are checked from
    the box's own pose instead, ``test_quasi_static_oracle_rigid_box_closed_form``).
    """
    env = gym.make(f"ShapeServo/{name}-v1").unwrapped
    shape_share = []
    for seed in range(6):
        env.reset(seed=seed)
        jac = env.deformation_jacobian(method="quasi_static")
        R, M = _rigid_motions(env)
        JR = jac @ R
        for col in range(3):
            err = np.linalg.norm(JR[7:, col] - M[7:, col])
            # a sign, a factor 2 or a missing lever arm gives an error of order 1
            assert err <= 0.1 * np.linalg.norm(M[7:, col]), (seed, col, JR[7:, col], M[7:, col])
        shape_share.append(np.linalg.norm(JR[:7], axis=0) / np.linalg.norm(jac[:7], axis=0).max())
    # one gripper's stroke does change the shape: the rigid combination cancels it
    assert np.all(np.median(shape_share, axis=0) <= 0.05), shape_share


def _v0_dynamic_jacobian(env, delta=0.5, steps=1):
    """The v0 oracle, written out: one copy per sign and axis, ``steps`` periods, features read at once."""
    jac = np.zeros((10, 6))
    for j in range(6):
        feats = []
        for sign in (1.0, -1.0):
            probe = _settled_probe(env.scene, j, sign, delta, steps, 0, env.velocity_limits)
            feats.append(env.observer.observe(probe.outline())[1])
        jac[:, j] = (feats[0] - feats[1]) / (2.0 * delta * env.velocity_limits[j] * steps * env.control_dt)
    return jac


def test_dynamic_default_unchanged():
    env = gym.make("ShapeServo/ElasticCable-v1", contour_source="geometric").unwrapped
    env.reset(seed=2)
    default = env.deformation_jacobian()
    np.testing.assert_array_equal(default, _v0_dynamic_jacobian(env))
    np.testing.assert_array_equal(default, env.deformation_jacobian(0.5, 1, "geometric", method="dynamic"))
    np.testing.assert_array_equal(
        env.deformation_jacobian(0.25, 2), env.deformation_jacobian(delta=0.25, steps=2, method="dynamic")
    )
    # settle_steps=0 is the dynamic method with the same probe
    np.testing.assert_array_equal(
        env.deformation_jacobian(0.25, 2, method="quasi_static", settle_steps=0), _v0_dynamic_jacobian(env, 0.25, 2)
    )


def test_quasi_static_repeatable_between_probe_sizes():
    from shapeservo_gym.metrics import relative_jacobian_error

    env = gym.make("ShapeServo/ElasticCable-v1").unwrapped
    env.reset(seed=2)
    big = env.deformation_jacobian(method="quasi_static")  # 1 mm / 0.0033 rad probes
    small = env.deformation_jacobian(0.25, method="quasi_static")  # half of that
    dynamic = env.deformation_jacobian()
    # measured 0.03 % here, 0.01 % on the pose rows (most cable starts: below 0.5 %; a near-symmetric shape,
    # whose log-Hu rows are ill-conditioned, reaches 10 %: docs/jacobian_study.md); the dynamic oracle is
    # another quantity (78 % away here)
    assert relative_jacobian_error(small, big) < 0.01
    assert relative_jacobian_error(small[7:], big[7:]) < 0.002
    assert relative_jacobian_error(dynamic, big) > 0.2
    assert np.linalg.norm(big) > 1.0


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"method": "static"}, ValueError, "method"),
        ({"method": None}, TypeError, "method"),
        ({"delta": 0.0}, ValueError, "delta"),
        ({"delta": -0.5}, ValueError, "delta"),
        ({"delta": 1.5}, ValueError, "delta"),
        ({"delta": float("nan")}, ValueError, "delta"),
        ({"delta": True}, TypeError, "delta"),
        ({"delta": "0.5"}, TypeError, "delta"),
        ({"steps": 0}, ValueError, "steps"),
        ({"steps": 2.0}, TypeError, "steps"),
        ({"steps": True}, TypeError, "steps"),
        ({"steps": 0, "method": "quasi_static"}, ValueError, "steps"),
        ({"settle_steps": -1, "method": "quasi_static"}, ValueError, "settle_steps"),
        ({"settle_steps": 10.0, "method": "quasi_static"}, TypeError, "settle_steps"),
        ({"settle_steps": True, "method": "quasi_static"}, TypeError, "settle_steps"),
        ({"settle_steps": 10}, ValueError, "settle_steps"),  # meaningless for the dynamic method
        ({"source": "pixels"}, ValueError, "source"),
    ],
)
def test_oracle_rejects_bad_arguments(box_env, kwargs, error, name):
    with pytest.raises(error, match=f"^{name}"):
        box_env.deformation_jacobian(**kwargs)


@pytest.fixture(scope="module")
def box_env():
    env = gym.make("ShapeServo/RigidBox-v1").unwrapped
    env.reset(seed=0)
    return env


def test_quasi_static_oracle_leaves_env_untouched():
    def make():
        noise = CameraNoiseConfig(pixel_jitter=0.3, drop_probability=0.2)
        env = gym.make("ShapeServo/LinearSponge-v1", camera_noise=noise).unwrapped
        env.reset(seed=3)
        env.step(np.array([0.2, 0.1, -0.3, 0.0, -0.2, 0.4], dtype=np.float32))
        return env

    env, twin = make(), make()  # the same history; only env is probed
    before = env.get_state()
    rng_before = env.np_random.bit_generator.state
    env.deformation_jacobian(method="quasi_static", settle_steps=5)
    after = env.get_state()
    for key, value in before["scene"].items():
        np.testing.assert_array_equal(value, after["scene"][key], err_msg=key)
    for key in ("contour", "features", "velocity"):
        np.testing.assert_array_equal(before[key], after[key], err_msg=key)
    assert before["failure"] == after["failure"]
    assert env.np_random.bit_generator.state == rng_before
    action = np.array([0.3, -0.2, 0.5, -0.4, 0.1, -0.6], dtype=np.float32)
    for _ in range(3):  # the next steps (camera noise and dropped frames included) are those of the twin
        obs, reward, *_ = env.step(action)
        obs_twin, reward_twin, *_ = twin.step(action)
        for key in obs:
            np.testing.assert_array_equal(obs[key], obs_twin[key], err_msg=key)
        assert reward == reward_twin


@pytest.mark.parametrize("name", ["ElasticCable", "ArticulatedWallet"])
def test_quasi_static_probe_copy_is_reused_bit_for_bit(name, monkeypatch):
    """The probes restore into one copy per scene; the Jacobian is the one fresh copies give."""
    env = gym.make(f"ShapeServo/{name}-v1").unwrapped
    env.reset(seed=3)
    fresh_env = gym.make(f"ShapeServo/{name}-v1").unwrapped
    fresh_env.reset(seed=3)
    monkeypatch.setattr(fresh_env, "_probe_copy", lambda scene: scene.copy())  # the definition: a new copy each
    rng = np.random.default_rng(0)
    twins = set()
    for _ in range(3):
        J = env.deformation_jacobian(method="quasi_static")
        np.testing.assert_array_equal(J, fresh_env.deformation_jacobian(method="quasi_static"))
        twins.add(id(env._probe_twin[1]))
        action = rng.uniform(-1.0, 1.0, 6)
        for _ in range(10):
            env.step(action)
            fresh_env.step(action)
    assert len(twins) == 1  # one copy served every probe of the episode
    env.reset(seed=4)
    env.deformation_jacobian(method="quasi_static")
    assert env._probe_twin[0] is env.scene and id(env._probe_twin[1]) not in twins  # a new scene, a new copy
