"""The world <-> pixel map: the one used by rendering, contours and tests."""

from __future__ import annotations

import numpy as np
import pytest

from shapeservo_gym.config import CameraConfig, CameraNoiseConfig
from shapeservo_gym.vision import Camera


def test_defaults_match_config():
    cam = Camera()
    assert cam.image_size == (640, 480)
    assert cam.px_per_m == pytest.approx(800.0)
    assert cam.config == CameraConfig()


def test_corners_and_axes():
    # y up in the world, v down in the image; the image covers the table exactly.
    cam = Camera()
    world = np.array([[0.0, 0.0], [0.8, 0.0], [0.8, 0.6], [0.0, 0.6], [0.4, 0.3]])
    expected = np.array([[0.0, 480.0], [640.0, 480.0], [640.0, 0.0], [0.0, 0.0], [320.0, 240.0]])
    np.testing.assert_allclose(cam.world_to_pixel(world), expected, atol=1e-12)
    np.testing.assert_allclose(cam.pixel_to_world(expected), world, atol=1e-15)
    # Moving up in the world moves up in the image (smaller v).
    du, dv = cam.world_to_pixel([0.1, 0.2]) - cam.world_to_pixel([0.1, 0.1])
    assert du == 0.0 and dv == pytest.approx(-80.0)


def test_round_trip_is_vectorised_over_leading_axes():
    cam = Camera(CameraConfig(width_px=1280, height_px=960))
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.5, 1.5, size=(3, 4, 5, 2))
    uv = cam.world_to_pixel(xy)
    assert uv.shape == xy.shape and uv.dtype == np.float64
    np.testing.assert_allclose(uv[..., 0], xy[..., 0] * 1600.0)
    np.testing.assert_allclose(uv[..., 1], 960.0 - xy[..., 1] * 1600.0)
    np.testing.assert_allclose(cam.pixel_to_world(uv), xy, atol=1e-14)
    assert cam.world_to_pixel([0.1, 0.2]).shape == (2,)


def test_inputs_are_not_modified():
    cam = Camera()
    xy = np.array([[0.1, 0.2]])
    cam.world_to_pixel(xy)
    cam.pixel_to_world(xy)
    np.testing.assert_array_equal(xy, [[0.1, 0.2]])


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((4, 3)), np.float64(1.0)])
def test_bad_shapes_raise(bad):
    cam = Camera()
    with pytest.raises(ValueError, match="xy"):
        cam.world_to_pixel(bad)
    with pytest.raises(ValueError, match="uv"):
        cam.pixel_to_world(bad)


@pytest.mark.parametrize("bad", [np.zeros(2, complex), np.array(["0.1", "0.2"]), np.zeros(2, bool), [0.1, None]])
def test_non_real_points_raise_type_error(bad):
    cam = Camera()
    with pytest.raises(TypeError, match="^xy must be real numbers"):
        cam.world_to_pixel(bad)
    with pytest.raises(TypeError, match="^uv must be real numbers"):
        cam.pixel_to_world(bad)


def test_bad_config_raises():
    with pytest.raises(TypeError, match="^config must be a CameraConfig"):
        Camera(config={"width_px": 640})


# ---------------------------------------------------------------------------------------------- the configs
@pytest.mark.parametrize(
    ("kwargs", "error", "field"),
    [
        ({"width_px": 0}, ValueError, "width_px"),
        ({"height_px": -480}, ValueError, "height_px"),
        ({"width_px": 640.0}, TypeError, "width_px"),
        ({"height_px": True}, TypeError, "height_px"),
        ({"width_px": "640"}, TypeError, "width_px"),
        ({"width_m": 0.0}, ValueError, "width_m"),
        ({"height_m": float("nan")}, ValueError, "height_m"),
        ({"width_m": float("inf")}, ValueError, "width_m"),
        ({"width_m": True}, TypeError, "width_m"),
        ({"height_m": "0.6"}, TypeError, "height_m"),
        ({"width_m": None}, TypeError, "width_m"),
    ],
)
def test_camera_config_validation(kwargs, error, field):
    with pytest.raises(error, match=f"^CameraConfig.{field} must"):
        CameraConfig(**kwargs)


def test_camera_config_keeps_its_rules():
    with pytest.raises(ValueError, match="square pixels"):
        CameraConfig(width_px=640, height_px=640)
    with pytest.raises(TypeError, match="widht_px"):
        CameraConfig(widht_px=640)  # type: ignore[call-arg]
    config = CameraConfig(width_px=np.int64(320), height_px=240, width_m=np.float64(0.4), height_m=0.3)
    assert type(config.width_px) is int and type(config.width_m) is float  # canonical types are stored
    assert Camera(config).px_per_m == pytest.approx(800.0)


@pytest.mark.parametrize(
    ("kwargs", "error", "field"),
    [
        ({"pixel_jitter": -0.1}, ValueError, "pixel_jitter"),
        ({"pixel_jitter": float("nan")}, ValueError, "pixel_jitter"),
        ({"pixel_jitter": True}, TypeError, "pixel_jitter"),
        ({"pixel_jitter": "0.5"}, TypeError, "pixel_jitter"),
        ({"drop_probability": 1.0}, ValueError, "drop_probability"),
        ({"drop_probability": -0.5}, ValueError, "drop_probability"),
        ({"drop_probability": float("nan")}, ValueError, "drop_probability"),
        ({"drop_probability": False}, TypeError, "drop_probability"),
        ({"drop_probability": None}, TypeError, "drop_probability"),
    ],
)
def test_camera_noise_config_validation(kwargs, error, field):
    with pytest.raises(error, match=f"^CameraNoiseConfig.{field} must"):
        CameraNoiseConfig(**kwargs)
    assert CameraNoiseConfig(pixel_jitter=0, drop_probability=0.99).enabled
    with pytest.raises(TypeError, match="pixel_jiter"):
        CameraNoiseConfig(pixel_jiter=0.1)  # type: ignore[call-arg]
