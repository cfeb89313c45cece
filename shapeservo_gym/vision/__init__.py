"""Camera model, mask rendering and contour extraction: the only users of OpenCV in the suite."""

from shapeservo_gym.vision.camera import Camera
from shapeservo_gym.vision.contour import extract_contour, geometric_contour, image_contour
from shapeservo_gym.vision.mask import render_mask

__all__ = ["Camera", "extract_contour", "geometric_contour", "image_contour", "render_mask"]
