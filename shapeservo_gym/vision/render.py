"""RGB frames in the style of the paper's Fig. 10 (OpenCV drawing; no effect on the simulation).

The object is filled in a neutral blue-grey on a light table, the grippers are red discs with a short
line showing their orientation, the current contour is drawn green and the target contour red.
"""

from __future__ import annotations

import cv2
import numpy as np

from shapeservo_gym.vision.camera import Camera

TABLE_RGB = (236, 232, 224)
OBJECT_RGB = (120, 140, 170)
CURRENT_RGB = (0, 170, 0)
TARGET_RGB = (220, 0, 0)
GRIPPER_RGB = (200, 0, 0)
_SHIFT = 4  # fractional bits for sub-pixel drawing


def _fixed(points_px: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(points_px) * (1 << _SHIFT)).astype(np.int32).reshape(-1, 1, 2)


def draw_frame(
    camera: Camera,
    outline_world: np.ndarray,
    gripper_poses: np.ndarray,
    contour_px: np.ndarray | None,
    goal_contour_px: np.ndarray | None,
    marker_radius: float = 0.012,
) -> np.ndarray:
    """An (H, W, 3) uint8 RGB frame of the object, grippers, current and target contours."""
    width, height = camera.image_size
    frame = np.empty((height, width, 3), dtype=np.uint8)
    frame[:] = TABLE_RGB
    cv2.fillPoly(frame, [_fixed(camera.world_to_pixel(outline_world))], OBJECT_RGB, cv2.LINE_AA, _SHIFT)
    if goal_contour_px is not None:
        cv2.polylines(frame, [_fixed(goal_contour_px)], True, TARGET_RGB, 2, cv2.LINE_AA, _SHIFT)
    if contour_px is not None:
        cv2.polylines(frame, [_fixed(contour_px)], True, CURRENT_RGB, 2, cv2.LINE_AA, _SHIFT)
    radius_px = marker_radius * camera.px_per_m
    for x, y, theta in np.asarray(gripper_poses):
        centre = camera.world_to_pixel(np.array([x, y]))
        tip = camera.world_to_pixel(np.array([x, y]) + 1.8 * marker_radius * np.array([np.cos(theta), np.sin(theta)]))
        c = tuple(int(v) for v in np.round(centre * (1 << _SHIFT)))
        cv2.circle(frame, c, int(round(radius_px * (1 << _SHIFT))), GRIPPER_RGB, -1, cv2.LINE_AA, _SHIFT)
        cv2.line(frame, c, tuple(int(v) for v in np.round(tip * (1 << _SHIFT))), (90, 0, 0), 2, cv2.LINE_AA, _SHIFT)
    return frame
