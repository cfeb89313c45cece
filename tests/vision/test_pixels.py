"""Pixel observations' renderer: scaled camera, coverage, colours, fidelity to the 640 x 480 mask, validation."""

from __future__ import annotations

import math

import cv2
import gymnasium as gym
import numpy as np
import pytest

import shapeservo_gym
from shapeservo_gym.config import CameraConfig
from shapeservo_gym.vision import Camera, render_mask
from shapeservo_gym.vision.mask import render_mask_roi
from shapeservo_gym.vision.pixels import (
    OBJECT_RGB,
    SUPERSAMPLE,
    TABLE_RGB,
    PixelRenderer,
    pixel_size,
)
from shapeservo_gym.vision.render import CURRENT_RGB, GRIPPER_RGB, TARGET_RGB


def strip(centre=(0.4, 0.3), angle=0.3, length=0.4, width=0.02, bend=0.05, n=40) -> np.ndarray:
    """A bent strip (world m), an outline like the cable's."""
    t = np.linspace(-0.5, 0.5, n)
    spine = np.column_stack([t * length, bend * (1 - (2 * t) ** 2)])
    normal = np.array([0.0, width / 2])
    p = np.concatenate([spine - normal, (spine + normal)[::-1]])
    c, s = math.cos(angle), math.sin(angle)
    return p @ np.array([[c, s], [-s, c]]) + np.asarray(centre)


def polygon_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))


@pytest.fixture(scope="module")
def start_outlines() -> dict[str, np.ndarray]:
    """The seed-0 start outline (world m) of every object (a deformed, generic shape)."""
    out = {}
    for name in shapeservo_gym.OBJECT_NAMES:
        env = gym.make(shapeservo_gym.resolve_env_id(name))
        env.reset(seed=0)
        out[name] = env.unwrapped.scene.outline()
        env.close()
    return out


def test_shape_dtype_and_scaled_camera():
    r = PixelRenderer(size=(128, 64), channels=3)
    assert r.shape == (64, 128, 3) and r.size == (128, 64)
    image = r.render(strip())
    assert image.shape == (64, 128, 3) and image.dtype == np.uint8
    # a box covering exactly output pixels (col 40..55, row 20..31): the scaled camera map, u' = u W'/W, v' = v H'/H
    px_w, px_h = 0.8 / 128, 0.6 / 64  # m per output pixel (not square)
    box = np.array([[40, 20], [56, 20], [56, 32], [40, 32]]) * [px_w, px_h]
    box[:, 1] = 0.6 - box[:, 1]  # rows count down from the top
    inset = box + np.array([[1, -1], [-1, -1], [-1, 1], [1, 1]]) * 1e-4  # off the pixel edges (the fill's ties)
    cover = PixelRenderer(size=(128, 64), channels=1).coverage(inset)
    expected = np.zeros((64, 128), dtype=np.uint8)
    expected[20:32, 40:56] = 255
    np.testing.assert_array_equal(cover, expected)


def test_coverage_is_the_rounded_block_mean_of_the_supersampled_mask():
    # INTER_AREA at an integer factor is the rounded block mean (what the module relies on), on random masks
    rng = np.random.default_rng(0)
    s = SUPERSAMPLE
    for _ in range(100):
        h, w = (int(v) for v in rng.integers(1, 30, 2))
        crop = (rng.random((h * s, w * s)) < rng.random()).astype(np.uint8) * 255
        mean = (crop.reshape(h, s, w, s).sum(axis=(1, 3), dtype=np.uint32) + s * s // 2) // (s * s)
        np.testing.assert_array_equal(cv2.resize(crop, (w, h), interpolation=cv2.INTER_AREA), mean)
    # and the whole coverage is the block mean of the full supersampled mask
    r = PixelRenderer(size=96, channels=1)
    poly = strip(angle=1.1)
    fine = render_mask(r._fine(poly, None), (96 * s, 96 * s))
    mean = (fine.reshape(96, s, 96, s).sum(axis=(1, 3), dtype=np.uint32) + s * s // 2) // (s * s)
    np.testing.assert_array_equal(r.coverage(poly), mean)


def test_aligned_roi_is_a_window_of_the_full_mask():
    rng = np.random.default_rng(2)
    for _ in range(20):
        poly = rng.uniform([-40, -40], [400, 300], size=(6, 2))
        full = render_mask(poly, (384, 288))
        roi = render_mask_roi(poly, (384, 288), pad=0, align=4)
        if roi is None:
            assert not full.any()
            continue
        crop, j0, i0 = roi
        assert j0 % 4 == 0 and i0 % 4 == 0 and crop.shape[0] % 4 == 0 and crop.shape[1] % 4 == 0
        np.testing.assert_array_equal(crop, full[i0 : i0 + crop.shape[0], j0 : j0 + crop.shape[1]])
        assert np.count_nonzero(crop) == np.count_nonzero(full)
    with pytest.raises(ValueError, match="align"):
        render_mask_roi(poly, (385, 288), align=4)
    with pytest.raises(TypeError, match="align"):
        render_mask_roi(poly, (384, 288), align=4.0)


def test_coverage_keeps_the_area():
    # the mean covered area over sub-pixel shifts is the polygon's, to the supersampled touch rule's growth
    r = PixelRenderer(size=96, channels=1)
    poly = strip(angle=0.7)
    scale = np.array([96 / 0.8, 96 / 0.6])  # output px per m, per axis
    area_px = polygon_area(poly * scale)
    shifts = np.random.default_rng(0).uniform(0, 1, (16, 2)) * [0.8 / 96, 0.6 / 96]
    covered = np.mean([r.coverage(poly + d).sum() / 255.0 for d in shifts])
    # the rasteriser's touch rule lengthens each sample row's span by one sample on average: 1 / SUPERSAMPLE px^2
    # per output row the strip spans (one span a row here), about 7 % of this thin strip's area; nothing is lost
    rows = np.ptp(poly[:, 1]) * scale[1]
    assert -1.0 < covered - area_px < 1.5 * rows / SUPERSAMPLE, (covered, area_px, rows)


@pytest.mark.parametrize("antialias", [True, False])
def test_matches_the_downsampled_camera_mask(start_outlines, antialias):
    # fidelity: the direct small render and the 640 x 480 mask of the contour pipeline reduced by area agree
    cam = Camera()
    for name, outline in start_outlines.items():
        big = render_mask(cam.world_to_pixel(outline), cam.image_size)
        reference = cv2.resize(big, (96, 96), interpolation=cv2.INTER_AREA)
        image = PixelRenderer(size=96, channels=1, antialias=antialias).render(outline)[..., 0]
        a, b = image >= 128, reference >= 128
        iou = (a & b).sum() / (a | b).sum()
        assert iou > 0.9, (name, iou)
        if antialias:  # the gray levels too, not only the binary shape
            assert np.abs(image.astype(int) - reference).mean() < 0.5, name


def test_frames_hold_only_the_object_and_table_colours(start_outlines):
    outline = start_outlines["ElasticCable"]
    overlays = {CURRENT_RGB, TARGET_RGB, GRIPPER_RGB}
    for channels in (1, 3):
        for antialias in (True, False):
            r = PixelRenderer(size=96, channels=channels, antialias=antialias)
            image = r.render(outline)
            colours = {tuple(int(c) for c in v) for v in image.reshape(-1, channels)}
            table, obj = (TABLE_RGB, OBJECT_RGB) if channels == 3 else ((0,), (255,))
            assert table in colours and obj in colours
            assert not colours & overlays
            if antialias:  # a blend of the two colours: the palette's ramp from table to object
                assert colours <= {tuple(int(c) for c in v) for v in r.palette}
                t = (np.array(sorted(colours)) - table) / (np.array(obj) - table)
                assert np.allclose(t, t[:, :1], atol=0.01)  # every channel the same fraction of the way
            else:
                assert colours == {table, obj}


def test_shift_is_in_camera_pixels():
    # a shift of one output pixel (640/96 camera px across, 480/96 down) moves the image by exactly one pixel
    r = PixelRenderer(size=96, channels=3)
    poly = strip()
    base = r.render(poly)
    moved = r.render(poly, np.array([2 * 640 / 96, 480 / 96]))
    np.testing.assert_array_equal(moved, np.roll(base, (1, 2), axis=(0, 1)))
    # the union of several polygons, and a polygon outside the view gives the bare table
    two = r.render([poly, poly + [0.0, 0.1]])
    assert (two != base).any() and (two[base != r.palette[0]] == base[base != r.palette[0]]).all()
    empty = r.render(poly + 5.0)
    assert (empty == r.palette[0]).all()


def test_gray_and_rgb_are_the_same_coverage():
    poly = strip(angle=-0.4)
    gray = PixelRenderer(size=(80, 60), channels=1).render(poly)
    rgb = PixelRenderer(size=(80, 60), channels=3).render(poly)
    assert gray.shape == (60, 80, 1)
    np.testing.assert_array_equal(rgb, PixelRenderer(size=(80, 60), channels=3).palette[gray[..., 0]])


def test_other_camera_config_and_square_default():
    big = CameraConfig(width_px=1280, height_px=960)
    poly = strip()
    a = PixelRenderer(size=96).render(poly)
    b = PixelRenderer(big, size=96).render(poly)
    np.testing.assert_array_equal(a, b)  # the same view, so the same small image
    assert PixelRenderer().shape == (96, 96, 3)


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"size": 0}, ValueError, "pixel_size"),
        ({"size": 4096}, ValueError, "pixel_size"),
        ({"size": (96,)}, ValueError, "pixel_size"),
        ({"size": (96, 96, 3)}, ValueError, "pixel_size"),
        ({"size": "96"}, TypeError, "pixel_size"),
        ({"size": 96.0}, TypeError, "pixel_size"),
        ({"size": True}, TypeError, "pixel_size"),
        ({"size": (96, True)}, TypeError, "pixel_size H"),
        ({"size": (0, 96)}, ValueError, "pixel_size W"),
        ({"channels": 2}, ValueError, "pixel_channels"),
        ({"channels": 3.0}, TypeError, "pixel_channels"),
        ({"antialias": 1}, TypeError, "pixel_antialias"),
        ({"camera_config": "640x480"}, TypeError, "config"),
    ],
)
def test_bad_arguments_raise_naming_them(kwargs, error, name):
    with pytest.raises(error, match=name):
        PixelRenderer(**kwargs)


def test_pixel_size_forms():
    assert pixel_size(96) == (96, 96)
    assert pixel_size(np.int64(64)) == (64, 64)
    assert pixel_size((128, 96)) == (128, 96)
    assert pixel_size([32, 48]) == (32, 48)


def test_bad_polygons_raise():
    r = PixelRenderer(size=32)
    with pytest.raises(ValueError, match="finite"):
        r.render(np.array([[0.1, 0.1], [np.nan, 0.2], [0.3, 0.1]]))
    with pytest.raises(ValueError, match="polygons_px"):
        r.render(np.array([[0.1, 0.1], [0.2, 0.2]]))
