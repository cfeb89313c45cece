"""Feature sets (shapeservo_gym.feature_sets): protocol, registry, closed forms, invariances, the env on each."""

import math

import gymnasium as gym
import numpy as np
import pytest

import shapeservo_gym
from shapeservo_gym.feature_sets import (
    FEATURE_SETS,
    ContourPointFeatures,
    FeatureSet,
    FourierFeatures,
    MomentFeatures,
    ReflectionMomentFeatures,
    canonical_contour,
    check_feature_set,
    contour_start_point,
    elliptic_fourier_coefficients,
    make_feature_set,
    normalize_elliptic_fourier,
    register_feature_set,
)
from shapeservo_gym.features import DegenerateContourError, contour_features
from tests.envs.checkers import assert_env_checkers_pass

IMAGE = (640, 480)
NEW_SETS = ("moments_reflection", "fourier", "points")  # "moments" on every id: tests/envs/test_api.py
ENV_IDS = pytest.mark.parametrize(
    "env_id", shapeservo_gym.ENV_IDS, ids=[i.split("/")[1] for i in shapeservo_gym.ENV_IDS]
)


def ellipse(a, b, angle=0.0, centre=(320.0, 240.0), n=2000, phase=0.0):
    """A closed polygon on the ellipse with semi-axes a, b (px), turned by ``angle`` in (u, v); n even."""
    t = phase + np.arange(n) * (2.0 * np.pi / n)
    x, y = a * np.cos(t), b * np.sin(t)
    c, s = math.cos(angle), math.sin(angle)
    return np.column_stack((centre[0] + c * x - s * y, centre[1] + s * x + c * y))


def banana(n=400, centre=(300.0, 250.0)):
    """An asymmetric, bent strip (no symmetry at all): the kind of outline a buckled cable has."""
    t = np.arange(n) * (2.0 * np.pi / n)
    x = 150.0 * np.cos(t) + 12.0 * np.cos(2 * t + 0.4) + 5.0 * np.sin(3 * t)
    y = 30.0 * np.sin(t) - 35.0 * np.cos(2 * t) + 6.0 * np.cos(3 * t + 1.0)
    return np.column_stack((centre[0] + x, centre[1] + y))


def rotate(c, angle, about):
    r = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    return (c - about) @ r.T + about


def shape_part(f, fs):
    return f[: fs.dim - 4]


# ---------------------------------------------------------------------- protocol and registry
def test_registry_has_the_four_sets_and_moments_is_the_default():
    assert list(FEATURE_SETS)[:4] == ["moments", "moments_reflection", "fourier", "points"]
    assert make_feature_set() == MomentFeatures()
    dims = {name: make_feature_set(name).dim for name in ("moments", "moments_reflection", "fourier", "points")}
    assert dims == {"moments": 10, "moments_reflection": 10, "fourier": 33, "points": 64}
    assert make_feature_set("fourier", {"harmonics": 10}).dim == 41
    assert make_feature_set("points", {"n_points": 16}).dim == 32


@pytest.mark.parametrize("name", ["moments", "moments_reflection", "fourier", "points"])
def test_each_set_follows_the_protocol(name):
    fs = make_feature_set(name)
    assert isinstance(fs, FeatureSet) and fs.name == name
    assert check_feature_set(fs) is fs
    assert fs.low.dtype == np.float32 and fs.high.dtype == np.float32
    assert fs.low.shape == fs.high.shape == (fs.dim,) and len(fs.labels) == fs.dim
    assert not fs.low.flags.writeable and np.all(fs.low < fs.high)
    assert fs.success_tolerance > 0 and fs.max_noise_floor > 0 and fs.min_feature_distance > 0
    # the thresholds follow one rule (the paper's 0.03 / 0.01 / 0.08)
    assert fs.max_noise_floor == pytest.approx(fs.success_tolerance / 3)
    assert fs.min_feature_distance == pytest.approx(8 * fs.success_tolerance / 3)
    f = fs(banana(), IMAGE)
    assert f.dtype == np.float64 and f.shape == (fs.dim,)
    assert np.all(f >= fs.low) and np.all(f <= fs.high)
    assert fs == make_feature_set(name) and hash(fs) == hash(make_feature_set(name))
    assert name in repr(fs) or type(fs).__name__ in repr(fs)


def test_thresholds_of_the_shipped_sets():
    moments = make_feature_set("moments")
    assert (moments.success_tolerance, moments.max_noise_floor, moments.min_feature_distance) == (0.03, 0.01, 0.08)
    assert make_feature_set("moments_reflection").success_tolerance == 0.03
    assert make_feature_set("fourier", {"harmonics": 4}).success_tolerance == 0.015
    points = [make_feature_set("points", {"n_points": n}).success_tolerance for n in (8, 32, 128)]
    assert points == pytest.approx([0.025, 0.05, 0.1])  # 0.05 sqrt(n / 32)


def test_registry_errors():
    with pytest.raises(ValueError, match=r"^features must be one of .*'fourier'.*did you mean 'fourier'"):
        make_feature_set("fourrier")
    with pytest.raises(ValueError, match="moments.*moments_reflection.*fourier.*points"):
        make_feature_set("sift")
    with pytest.raises(TypeError, match="^features must be a str"):
        make_feature_set(3)
    with pytest.raises(TypeError, match="^feature_params must be a dict"):
        make_feature_set("fourier", [("harmonics", 3)])
    with pytest.raises(TypeError, match="unknown parameter.*harmonic .*known: harmonics"):
        make_feature_set("fourier", {"harmonic": 3})
    with pytest.raises(TypeError, match="unknown parameter.*bogus, n_point .*known: n_points"):
        make_feature_set("points", {"n_point": 3, "bogus": 1})
    with pytest.raises(TypeError, match="unknown parameter.*harmonics.*takes none"):
        make_feature_set("moments", {"harmonics": 3})
    with pytest.raises(ValueError, match="^harmonics"):
        make_feature_set("fourier", {"harmonics": 0})
    with pytest.raises(TypeError, match="^harmonics"):
        make_feature_set("fourier", {"harmonics": 8.0})
    with pytest.raises(TypeError, match="^n_points"):
        make_feature_set("points", {"n_points": True})
    with pytest.raises(ValueError, match="^n_points"):
        make_feature_set("points", {"n_points": 2})


def test_register_a_feature_set():
    class Centroid:
        name = "centroid"
        params: dict = {}
        dim = 2
        low = -np.ones(2, dtype=np.float32)
        high = np.ones(2, dtype=np.float32)
        labels = ("u", "v")
        success_tolerance = 0.01
        max_noise_floor = 0.003
        min_feature_distance = 0.02

        def __call__(self, contour, image_size):
            w, h = image_size
            m = np.asarray(contour, dtype=float).mean(axis=0)
            return np.array([2 * m[0] / w - 1, 2 * m[1] / h - 1])

    register_feature_set("centroid", Centroid)
    try:
        with pytest.raises(ValueError, match="already"):
            register_feature_set("centroid", Centroid)
        env = gym.make("ShapeServo/RigidBox-v1", features="centroid")
        obs, _ = env.reset(seed=0)
        assert obs["achieved_goal"].shape == (2,) and env.unwrapped.success_tolerance == 0.01
        assert env.unwrapped.goal_config.max_noise_floor == 0.003
        env.close()
    finally:
        del FEATURE_SETS["centroid"]
    with pytest.raises(TypeError, match="^factory must be callable"):
        register_feature_set("x", 3)
    with pytest.raises(TypeError, match="^name must be a str"):
        register_feature_set(1, Centroid)
    with pytest.raises(TypeError, match="FeatureSet protocol"):
        check_feature_set(object())
    bad = Centroid()
    bad.low = -np.ones(3, dtype=np.float32)
    with pytest.raises(ValueError, match="low"):
        check_feature_set(bad)


# ---------------------------------------------------------------------- moments: the same numbers as before
def test_moment_sets_are_contour_features():
    for c in (banana(), ellipse(120, 50, 0.3, n=300)):
        np.testing.assert_array_equal(MomentFeatures()(c, IMAGE), contour_features(c, IMAGE))
        np.testing.assert_array_equal(
            ReflectionMomentFeatures()(c, IMAGE), contour_features(c, IMAGE, variant="reflection_aware")
        )


# ---------------------------------------------------------------------- Fourier: closed forms
def test_efd_coefficients_are_the_fourier_series_of_the_polyline():
    """Against a brute-force quadrature of the arc-length parametrised polyline (and pyefd if installed)."""
    c = banana(n=60)
    coeffs = elliptic_fourier_coefficients(c, 6)
    closed = np.vstack((c, c[:1]))
    seg = np.hypot(*np.diff(closed, axis=0).T)
    cum = np.concatenate(([0.0], np.cumsum(seg)))
    T = cum[-1]
    t = (np.arange(200_000) + 0.5) * (T / 200_000)
    x, y = np.interp(t, cum, closed[:, 0]), np.interp(t, cum, closed[:, 1])
    for n in range(1, 7):
        cos, sin = np.cos(2 * np.pi * n * t / T), np.sin(2 * np.pi * n * t / T)
        ref = 2 * np.array([x @ cos, x @ sin, y @ cos, y @ sin]) / t.size
        np.testing.assert_allclose(coeffs[n - 1], ref, atol=1e-6 * T)
    pyefd = pytest.importorskip("pyefd")
    np.testing.assert_allclose(coeffs, pyefd.elliptic_fourier_descriptors(c, order=6), atol=1e-9)


def test_fourier_of_a_circle_is_one_harmonic():
    fs = FourierFeatures(harmonics=8)
    f = fs(ellipse(80, 80, n=720, centre=(200.0, 300.0)), IMAGE)
    assert f[0] == pytest.approx(-1.0, abs=1e-12)  # d1 = -(minor / major), canonical direction
    np.testing.assert_allclose(f[1:29], 0.0, atol=1e-12)  # harmonics 2..8: a regular 720-gon has none
    radius = 80 * (np.sin(np.pi / 720) / (np.pi / 720)) ** 2  # the 720-gon's first harmonic (linear interpolation)
    assert f[-4] == pytest.approx(2 * radius / 640, rel=1e-12)  # size = 2 E / W
    assert f[-3:-1] == pytest.approx([2 * 200 / 640 - 1, 2 * 300 / 480 - 1], abs=1e-12)


@pytest.mark.parametrize("angle", [0.0, 0.4, -1.2])
def test_fourier_of_an_ellipse_closed_form(angle):
    """An ellipse (semi-axes a > b = a (1 - eps)) traversed at constant speed, as Kuhl & Giardina read it.

    To first order in eps: ``x = a ((1 - eps/8) cos phi + eps/8 cos 3 phi)``, ``y = b ((1 + eps/8) sin phi +
    eps/8 sin 3 phi)`` in its own frame (phi the arc-length phase): the first harmonic is the ellipse with
    semi-axes ``a (1 - eps/8)`` and ``b (1 + eps/8)``, the third adds ``eps/8``, the even harmonics are zero
    (central symmetry), and nothing else is there to O(eps^2).
    """
    a, eps = 120.0, 0.02
    b = a * (1 - eps)
    fs = FourierFeatures(harmonics=6)
    contour = ellipse(a, b, angle, n=4000)
    f = fs(contour, IMAGE)
    norm, psi, semi_major = normalize_elliptic_fourier(elliptic_fourier_coefficients(canonical_contour(contour), 6))
    tol = 3 * eps**2
    assert semi_major == pytest.approx(a * (1 - eps / 8), rel=tol)  # the first ellipse's semi-major axis
    assert -f[0] == pytest.approx(b * (1 + eps / 8) / (a * (1 - eps / 8)), abs=tol)  # its minor / major
    assert f[-4] == pytest.approx(2 * semi_major / 640, rel=1e-12)
    even = np.concatenate((f[1:5], f[9:13], f[17:21]))  # harmonics 2, 4, 6
    np.testing.assert_allclose(even, 0.0, atol=1e-10)
    third = f[5:9]  # [a3, b3, c3, d3] in the normalised frame: a3 = eps/8 / (1 - eps/8), d3 = -b/a a3
    assert third == pytest.approx([eps / 8 / (1 - eps / 8), 0.0, 0.0, -(1 - eps) * eps / 8], abs=tol)
    np.testing.assert_allclose(f[13:17], 0.0, atol=tol)  # the fifth harmonic is O(eps^2)
    assert f[-1] == pytest.approx((angle / np.pi + 0.5) % 1.0 - 0.5, abs=1e-9)  # the major axis' angle
    assert f[-3:-1] == pytest.approx([0.0, 0.0], abs=1e-12)  # centred in the image
    assert norm[0] == pytest.approx([1.0, 0.0, 0.0, f[0]], abs=1e-12)
    assert (psi - angle) / np.pi == pytest.approx(round((psi - angle) / np.pi), abs=1e-9)  # the axis, mod pi


# ---------------------------------------------------------------------- Fourier: invariances and pose
def test_fourier_invariances_and_pose():
    fs = FourierFeatures()
    c = banana()
    f = fs(c, IMAGE)
    shape = shape_part(f, fs)
    # start point and traversal direction: the same vector
    for other in (np.roll(c, 37, axis=0), c[::-1], np.roll(c[::-1], 101, axis=0)):
        np.testing.assert_allclose(fs(other, IMAGE), f, atol=1e-12)
    # translation: the shape and size stay, the centroid moves by 2 du / W, 2 dv / H
    moved = fs(c + np.array([40.0, -25.0]), IMAGE)
    np.testing.assert_allclose(moved[:-3], f[:-3], atol=1e-12)
    np.testing.assert_allclose(moved[-3:-1] - f[-3:-1], [2 * 40 / 640, -2 * 25 / 480], atol=1e-12)
    assert moved[-1] == pytest.approx(f[-1], abs=1e-12)
    # rotation about any point: the shape stays, the axis angle turns with it (mod pi), the centroid moves
    for angle in (0.3, -1.0, np.pi, 2.5):
        turned = fs(rotate(c, angle, np.array([250.0, 260.0])), IMAGE)
        np.testing.assert_allclose(shape_part(turned, fs), shape, atol=1e-10)
        assert turned[-4] == pytest.approx(f[-4], rel=1e-12)
        dangle = (turned[-1] - f[-1] - angle / np.pi + 0.5) % 1.0 - 0.5
        assert dangle == pytest.approx(0.0, abs=1e-10)
    # scale about the centroid: the shape stays, the size scales
    centre = c.mean(axis=0)
    bigger = fs(centre + 1.5 * (c - centre), IMAGE)
    np.testing.assert_allclose(shape_part(bigger, fs), shape, atol=1e-12)
    assert bigger[-4] == pytest.approx(1.5 * f[-4], rel=1e-12)
    # mirror image: the shape changes (d1's sign is the direction, and the bend's side is kept by c2 >= 0)
    assert not np.allclose(shape_part(fs(c * np.array([-1.0, 1.0]) + [640.0, 0.0], IMAGE), fs), shape, atol=1e-3)
    assert f[3] >= 0.0  # c2 >= 0: the 180 degree choice


def test_fourier_degenerate_contours_raise():
    fs = FourierFeatures()
    with pytest.raises(DegenerateContourError):
        fs(np.full((10, 2), 5.0), IMAGE)
    with pytest.raises(ValueError, match="contour"):
        fs(np.zeros((2, 2)), IMAGE)
    doubled = np.vstack([ellipse(50, 50, n=100)] * 2)  # a circle traced twice: no first harmonic
    with pytest.raises(DegenerateContourError, match="first harmonic"):
        fs(doubled, IMAGE)


# ---------------------------------------------------------------------- points
def test_points_of_a_circle_lie_on_it_evenly_spaced():
    fs = ContourPointFeatures(n_points=32)
    centre, r = np.array([300.0, 200.0]), 90.0
    pts = fs(ellipse(r, r, centre=tuple(centre), n=3600), IMAGE).reshape(-1, 2)
    px = np.column_stack(((pts[:, 0] + 1) * 320, (pts[:, 1] + 1) * 240))
    np.testing.assert_allclose(np.hypot(*(px - centre).T), r, rtol=1e-6)
    gaps = np.hypot(*(np.roll(px, -1, axis=0) - px).T)
    np.testing.assert_allclose(gaps, 2 * r * np.sin(np.pi / 32), rtol=1e-5)
    u, v = px[:, 0], px[:, 1]
    assert float(u @ np.roll(v, -1) - np.roll(u, -1) @ v) < 0  # canonical direction: counter-clockwise on screen


@pytest.mark.parametrize("angle", [0.0, 0.5, -1.3, 2.0])
def test_points_start_at_the_major_axis_end_toward_plus_u(angle):
    fs = ContourPointFeatures(n_points=16)
    centre = np.array([320.0, 240.0])
    c = ellipse(150, 40, angle, centre=tuple(centre), n=3000, phase=1.234)
    first = (fs(c, IMAGE)[:2] + 1) * np.array([320.0, 240.0])
    tip = np.array([math.cos(angle), math.sin(angle)]) * 150
    tip = tip if tip[0] > 0 else -tip
    np.testing.assert_allclose(first, centre + tip, atol=0.05)
    k, x = contour_start_point(canonical_contour(c))
    np.testing.assert_allclose(x, centre + tip, atol=0.05)


def test_points_invariances_and_pose():
    fs = ContourPointFeatures()
    c = banana()
    f = fs(c, IMAGE)
    for other in (np.roll(c, 37, axis=0), c[::-1], np.roll(c[::-1], 5, axis=0)):
        np.testing.assert_allclose(fs(other, IMAGE), f, atol=1e-9)  # start index and direction
    moved = fs(c + np.array([40.0, -25.0]), IMAGE).reshape(-1, 2) - f.reshape(-1, 2)
    np.testing.assert_allclose(moved, np.tile([2 * 40 / 640, -2 * 25 / 480], (32, 1)), atol=1e-9)
    # the start moves continuously as the shape turns (no jump between the ends below +-90 degrees)
    centre = c.mean(axis=0)
    firsts = [(fs(rotate(c, a, centre), IMAGE)[:2] + 1) * [320.0, 240.0] for a in np.radians(np.arange(-60, 61, 2))]
    steps = np.hypot(*np.diff(firsts, axis=0).T)
    assert steps.max() < 160 * np.radians(2) * 1.5  # the tip's arc (radius ~160 px) per 2 degrees, with margin


# ---------------------------------------------------------------------- the env on every feature set
@ENV_IDS
@pytest.mark.parametrize("features", NEW_SETS)
def test_gymnasium_and_sb3_check_env(env_id, features):
    # no start deformation: half the cost of a reset, the same spaces and API (the deformed starts: below)
    env = gym.make(env_id, features=features, start_deformation=False)
    assert_env_checkers_pass(env)
    env.close()


@ENV_IDS
@pytest.mark.parametrize("features", NEW_SETS)
def test_env_follows_the_feature_set(env_id, features):
    env = gym.make(env_id, features=features)
    base = env.unwrapped
    fs = base.feature_set
    assert base.features == features and base.observer.feature_set is fs and base.task.floor_observer.feature_set is fs
    space = env.observation_space
    assert space["achieved_goal"].shape == space["desired_goal"].shape == (fs.dim,)
    assert space["observation"].shape == (fs.dim + 6,)
    np.testing.assert_array_equal(space["achieved_goal"].low, fs.low)
    assert base.success_tolerance == fs.success_tolerance
    assert base.goal_config.min_feature_distance == fs.min_feature_distance
    assert base.goal_config.max_noise_floor == fs.max_noise_floor
    obs, info = env.reset(seed=7)
    np.testing.assert_array_equal(info["goal_features"], fs(info["goal_contour"], IMAGE))
    rng = np.random.default_rng(7)
    for _ in range(4):
        assert space.contains(obs)
        np.testing.assert_array_equal(obs["observation"][: fs.dim], obs["achieved_goal"])
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        np.testing.assert_array_equal(info["features"], fs(info["contour"], IMAGE))
        assert reward == base.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        assert terminated == base.compute_terminated(obs["achieved_goal"], obs["desired_goal"], info)
    env.close()


def test_env_feature_params_and_tolerance_override():
    env = gym.make("ShapeServo/ElasticCable-v1", features="fourier", feature_params={"harmonics": 10})
    base = env.unwrapped
    assert base.feature_params == {"harmonics": 10} and env.observation_space["achieved_goal"].shape == (41,)
    env.close()
    env = gym.make("ShapeServo/ElasticCable-v1", features="points", success_tolerance=0.2, goal_difficulty="hard")
    assert env.unwrapped.success_tolerance == 0.2  # given: used as is
    assert env.unwrapped.goal_config.min_feature_distance == pytest.approx(1.875 * 0.05 * 8 / 3)
    env.close()
    with pytest.raises(TypeError, match="unknown parameter.*harmonic "):
        gym.make("ShapeServo/ElasticCable-v1", features="fourier", feature_params={"harmonic": 10})
    with pytest.raises(ValueError, match="did you mean 'points'"):
        gym.make("ShapeServo/ElasticCable-v1", features="point")
    # the default env is unchanged: 10 moments, tolerance 0.03, goal thresholds 0.08 / 0.01
    base = gym.make("ShapeServo/ElasticCable-v1").unwrapped
    assert (base.features, base.feature_params, base.success_tolerance) == ("moments", {}, 0.03)
    assert (base.goal_config.min_feature_distance, base.goal_config.max_noise_floor) == (0.08, 0.01)


def test_deformation_jacobian_has_the_feature_dimension():
    env = gym.make("ShapeServo/RigidBox-v1", features="points", feature_params={"n_points": 8})
    env.reset(seed=1)
    jac = env.unwrapped.deformation_jacobian()
    assert jac.shape == (16, 6) and np.all(np.isfinite(jac))
    # the common x motion of both grippers translates the box: every u moves alike, v not at all, by up to
    # 2 / W per pixel (800 px/m: 2.5 per m/s; the one-step "dynamic" probe sees 87 % of it, lag and inertia)
    common_x = jac[:, 0] + jac[:, 3]
    np.testing.assert_allclose(common_x[0::2], common_x[0], rtol=1e-3)
    np.testing.assert_allclose(common_x[1::2], 0.0, atol=0.01)
    assert 0.5 * 2.5 < common_x[0] < 1.02 * 2.5
    env.close()


def test_new_sets_pickle_and_vectorise():
    import pickle

    env = gym.make("ShapeServo/NHBeam-v1", features="fourier")
    env.reset(seed=3)
    copy = pickle.loads(pickle.dumps(env.unwrapped))
    a = np.full(6, 0.3, np.float32)
    np.testing.assert_array_equal(env.unwrapped.step(a)[0]["observation"], copy.step(a)[0]["observation"])
    env.close()
    vec = gym.make_vec("ShapeServo/RigidBox-v1", num_envs=2, vectorization_mode="sync", features="points")
    obs, _ = vec.reset(seed=0)
    assert obs["achieved_goal"].shape == (2, 64) and vec.single_observation_space["observation"].shape == (70,)
    vec.close()
