"""Each object shows the mechanical character SPEC section 2 asks for, measured in simulation."""

import itertools

import numpy as np
import pytest

from shapeservo_gym.presets import PRESETS, make_preset
from shapeservo_gym.sim import Scene

V, W = 0.06, 0.2  # full-scale gripper speeds (m/s, rad/s)
APPROACH = np.array([V, 0.0, 0.0, -V, 0.0, 0.0])  # grippers towards each other
OPPOSITE_TURN = np.array([0.0, 0.0, W, 0.0, 0.0, -W])
REST = np.zeros(6)


def run(name, *phases, **overrides):
    """A scene of preset ``name`` after ``(velocity, control steps)`` phases."""
    scene = Scene(make_preset(name, **overrides))
    for velocity, steps in phases:
        for _ in range(steps):
            scene.step(velocity)
    return scene


def arc_length(points):
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def lateral_offsets(scene):
    """Signed distance of each keypoint from the tip-to-tip chord (m)."""
    centre = scene.object.centerline(scene.keypoints(), scene.body_angles())
    a, b = centre[0], centre[-1]
    d = (b - a) / np.linalg.norm(b - a)
    rel = scene.keypoints() - a
    return rel[:, 1] * d[0] - rel[:, 0] * d[1]


def max_curvature(scene):
    """Largest joint angle over the link length (1/m)."""
    return float(np.abs(scene.object.joint_angles(scene.body_angles())).max() / scene.preset.link_length)


def test_cable_buckles_without_shortening():
    start = Scene(make_preset("ElasticCable"))
    scene = run("ElasticCable", (APPROACH, 15), (REST, 30))  # 3 cm per gripper, then 1 s to settle
    ends0, ends = start.keypoints()[[0, -1]], scene.keypoints()[[0, -1]]
    assert np.linalg.norm(ends[1] - ends[0]) < np.linalg.norm(ends0[1] - ends0[0]) - 0.055
    centre0 = start.object.centerline(start.keypoints(), start.body_angles())
    centre = scene.object.centerline(scene.keypoints(), scene.body_angles())
    assert arc_length(centre) == pytest.approx(arc_length(centre0), rel=1e-3)  # inextensible: 1.0004
    assert arc_length(scene.keypoints()) > 0.98 * arc_length(start.keypoints())  # 0.993
    offsets = lateral_offsets(scene)
    assert np.abs(offsets).max() > 0.04  # 55 mm; 3 mm at rest
    assert np.abs(lateral_offsets(start)).max() < 0.004
    # drag-dominated: a wave (down-up-down), not a single arch
    signs = np.sign(offsets[np.abs(offsets) > 0.005])
    assert np.count_nonzero(np.diff(signs)) >= 2
    assert np.all(scene.grasp_strain() < 1e-4)


def test_sponge_shrinks_under_the_same_approach():
    sponge0 = Scene(make_preset("LinearSponge"))
    sponge = run("LinearSponge", (APPROACH, 15), (REST, 30))
    ratio = arc_length(sponge.keypoints()) / arc_length(sponge0.keypoints())
    assert ratio < 0.9  # 0.85: the 6 cm approach is taken up by axial compression
    assert np.abs(lateral_offsets(sponge)).max() < 1e-3  # compressed, not buckled
    assert np.all(sponge.grasp_strain() < 1e-4)
    cable0 = Scene(make_preset("ElasticCable"))
    cable = run("ElasticCable", (APPROACH, 15), (REST, 30))
    assert arc_length(cable.keypoints()) / arc_length(cable0.keypoints()) > 0.98


def test_folder_bends_less_than_the_cable():
    # the same opposite gripper rotations, 0.2 rad each over 1 s, then 1 s to settle
    cable = run("ElasticCable", (OPPOSITE_TURN, 30), (REST, 30))
    folder = run("PlasticFolder", (OPPOSITE_TURN, 30), (REST, 30))
    assert max_curvature(folder) < 0.7 * max_curvature(cable)  # 3.9 vs 7.3 1/m
    # a folder with the cable's bending stiffness per length bends more: stiffness, not geometry
    soft = make_preset("ElasticCable")
    soft_k = soft.bend_stiffness * make_preset("PlasticFolder").link_length / soft.link_length
    soft_folder = run("PlasticFolder", (OPPOSITE_TURN, 30), (REST, 30), bend_stiffness=soft_k, bend_damping=1e-4)
    assert max_curvature(folder) < 0.85 * max_curvature(soft_folder)


def test_folder_keeps_its_shape_when_swung_while_the_cable_does_not():
    def buckle_and_swing(name):
        scene = run(name, (APPROACH, 10), (REST, 30))
        before = scene.object.joint_angles(scene.body_angles())
        for _ in range(45):  # turn both grippers as one rigid body about their midpoint, 0.2 rad/s
            poses = scene.gripper_poses()
            r = poses[:, :2] - poses[:, :2].mean(axis=0)
            scene.step(np.array([-W * r[0, 1], W * r[0, 0], W, -W * r[1, 1], W * r[1, 0], W]))
        after = scene.object.joint_angles(scene.body_angles())
        return np.abs(after - before).max() / scene.preset.link_length

    assert buckle_and_swing("PlasticFolder") < 0.25 * buckle_and_swing("ElasticCable")  # 1.8 vs 23 1/m


def test_nh_beam_bends_in_its_soft_sections():
    beam = run("NHBeam", (APPROACH, 10), (REST, 30))
    angles = np.abs(beam.object.joint_angles(beam.body_angles()))
    stiff = np.array(beam.preset.stiff_joints())
    assert angles[~stiff].mean() > 2.0 * angles[stiff].mean()  # 0.43 vs 0.085 rad
    assert np.all(beam.grasp_strain() < 1e-4)


def test_wallet_panels_stay_rigid_while_the_hinges_turn():
    # the physics of the panels; the flap's clipped corner (an outline feature) is left out here
    start = Scene(make_preset("ArticulatedWallet", chamfer=0.0))
    scene = Scene(make_preset("ArticulatedWallet", chamfer=0.0))
    half_l, half_w = scene.preset.panel_length / 2, scene.preset.width / 2
    local_corners = np.array([[-half_l, -half_w], [half_l, -half_w], [half_l, half_w], [-half_l, half_w]])

    def panel_lengths(s):
        centre = s.object.centerline(s.keypoints(), s.body_angles())  # tip, hinge, hinge, tip
        return np.linalg.norm(np.diff(centre, axis=0), axis=1)

    def corner_distances(s):
        out = []
        for (x, y), a in zip(s.keypoints(), s.body_angles()):
            rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
            corners = local_corners @ rot.T + [x, y]
            out += [np.linalg.norm(p - q) for p, q in itertools.combinations(corners, 2)]
        return np.array(out)

    def cap_widths(s):
        poly = s.outline()
        return np.linalg.norm(poly[[0, len(poly) // 2]] - poly[[-1, len(poly) // 2 - 1]], axis=1)

    # Opposite rotations with the approach that keeps the two hinge points (fixed in the gripper
    # frames, d = 8 cm from the grasp points) one panel apart: separation = panel + 2 d cos(theta).
    d = scene.preset.panel_length - scene.preset.grasp_inset
    lengths0, corners0 = panel_lengths(start), corner_distances(start)
    for k in range(45):
        theta = (k + 0.5) * W * scene.control_dt  # mid-step angle
        closing = d * W * np.sin(theta)
        scene.step(np.array([closing, 0.0, W, -closing, 0.0, -W]))
        np.testing.assert_allclose(corner_distances(scene), corners0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cap_widths(scene), scene.preset.width, rtol=0, atol=1e-12)
        # the outline's panels change only by the hinge pivots' give (the iterative solver's
        # residual, 0.3 mm at most), below a pixel (1.25 mm)
        np.testing.assert_allclose(panel_lengths(scene), lengths0, rtol=0, atol=5e-4)
    hinges = scene.object.joint_angles(scene.body_angles()) - start.object.joint_angles(start.body_angles())
    np.testing.assert_allclose(hinges, [-0.3, -0.3], atol=0.02)  # the middle panel stays parallel
    assert np.all(scene.grasp_strain() < 1e-3)


def test_wallet_strains_along_its_one_infeasible_direction():
    # a pure approach would need the clamped end panels' hinge points to come closer than a panel length
    scene = run("ArticulatedWallet", (APPROACH, 15))
    assert np.all(scene.grasp_slipping())
    assert np.abs(np.diff(scene.body_angles())).max() < 0.05  # it cannot fold without turning the ends


def test_rigid_box_keeps_its_shape_under_a_common_motion():
    scene = Scene(make_preset("RigidBox"))

    def corner_distances(s):
        poly = s.outline()
        return np.array([np.linalg.norm(p - q) for p, q in itertools.combinations(poly, 2)])

    d0 = corner_distances(scene)
    angle0 = scene.body_angles()[0]
    for _ in range(45):  # translate and turn about the box centre as one rigid body
        poses = scene.gripper_poses()
        r = poses[:, :2] - poses[:, :2].mean(axis=0)
        v = np.array([0.02 - W * r[0, 1], 0.01 + W * r[0, 0], W, 0.02 - W * r[1, 1], 0.01 + W * r[1, 0], W])
        scene.step(v)
        np.testing.assert_allclose(corner_distances(scene), d0, rtol=0, atol=1e-12)
    assert scene.body_angles()[0] - angle0 == pytest.approx(0.3, abs=0.01)
    assert np.all(scene.grasp_strain() < 1e-3)


@pytest.mark.parametrize("name", list(PRESETS))
def test_robust_to_bang_bang_and_pulling_apart(name):
    rng = np.random.default_rng(12345)
    limits = np.array([V, V, W, V, V, W])
    scene = Scene(make_preset(name))
    rest_spacing = scene.object.rest_spacing
    sign = rng.choice([-1.0, 1.0], size=6)
    pull = np.array([-V, 0.0, 0.0, V, 0.0, 0.0])
    for t in range(2300):
        if t < 2000:
            if rng.random() < 0.2:
                sign = -sign if rng.random() < 0.5 else rng.choice([-1.0, 1.0], size=6)
            scene.step(sign * limits)
        else:  # then pull the grippers apart, far beyond the object's length
            scene.step(pull)
        keypoints = scene.keypoints()
        for value in (scene.outline(), keypoints, scene.gripper_poses(), scene.grasp_strain()):
            assert np.all(np.isfinite(value))
        if len(keypoints) > 1:
            spacing = np.linalg.norm(np.diff(keypoints, axis=0), axis=1).max()
            assert spacing <= 1.5 * rest_spacing or scene.grasp_slipping().any()
    assert scene.failure is None
    assert scene.grasp_slipping().all()  # pulled apart: both grasps slip
    state = scene.get_state()
    assert all(np.all(np.isfinite(state[k])) for k in ("positions", "velocities", "impulses"))
