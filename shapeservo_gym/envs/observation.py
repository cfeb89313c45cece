"""Scene -> contour (px) -> features: the camera model of the environment.

``contour_source="image"`` (default) rasterises the object's outline into a binary mask at the camera
resolution and extracts its contour with ``cv2.findContours`` (SPEC section 4); ``"geometric"``
resamples the exact outline polygon (the noise-free reference). Optional camera noise shifts the whole
object image by a Gaussian sub-pixel offset before rasterisation, adds independent Gaussian noise to each
contour point, and drops frames (the previous contour is returned again). The last frame's shift and whether
it was dropped are kept (``last_shift_px``, ``last_dropped``), so that the env's pixel observation shows the same
frame.

``features`` picks the feature set by its name in the registry :data:`FEATURE_SETS`
(:mod:`shapeservo_gym.feature_sets`: ``"moments"``, the paper's 10 contour-moment features, by default;
``"moments_reflection"``, ``"fourier"``, ``"points"``), with ``feature_params`` for its parameters, or takes a
built :class:`~shapeservo_gym.feature_sets.FeatureSet`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shapeservo_gym.config import CameraConfig, CameraNoiseConfig
from shapeservo_gym.feature_sets import FEATURE_SETS, FeatureSet, check_feature_set, make_feature_set
from shapeservo_gym.features import DegenerateContourError
from shapeservo_gym.validation import check_choice, check_int, real_array
from shapeservo_gym.vision import Camera, geometric_contour, image_contour

__all__ = ["CONTOUR_SOURCES", "FEATURE_SETS", "OBS_MODES", "ContourObserver", "feature_noise_floor", "subpixel_grid"]

CONTOUR_SOURCES = ("image", "geometric")
#: What the env's observation holds (``ShapeServoEnv(obs_mode=...)``): the features (default), a uint8 image of
#: the object (:mod:`shapeservo_gym.vision.pixels`) in their place, or both; the goal keys are features in all.
OBS_MODES = ("features", "pixels", "features+pixels")


class ContourObserver:
    """Turns an outline polygon (world, m) into a resampled contour (px) and its features.

    Args:
        camera_config: the camera (:class:`~shapeservo_gym.config.CameraConfig`).
        contour_source: one of :data:`CONTOUR_SOURCES`.
        n_points: points of the resampled contour (an int >= 3; the env's ``n_contour_points``, whose name
            the messages use).
        noise: camera noise (:class:`~shapeservo_gym.config.CameraNoiseConfig`); None for none.
        features: the feature set: a name in :data:`FEATURE_SETS` or a built
            :class:`~shapeservo_gym.feature_sets.FeatureSet` (then ``feature_params`` must be None).
        feature_params: the named feature set's parameters (a dict) or None for its defaults.

    Raises:
        TypeError: an argument of the wrong type.
        ValueError: an argument with a bad value.
    """

    def __init__(
        self,
        camera_config: CameraConfig,
        contour_source: str = "image",
        n_points: int = 300,
        noise: CameraNoiseConfig | None = None,
        features: str | FeatureSet = "moments",
        feature_params: dict[str, Any] | None = None,
    ) -> None:
        self.contour_source = check_choice(contour_source, "contour_source", CONTOUR_SOURCES)
        if isinstance(features, str) or not isinstance(features, FeatureSet):
            feature_set = make_feature_set(features, feature_params)
        elif feature_params is not None:
            raise TypeError("feature_params must be None when features is a built FeatureSet")
        else:
            feature_set = check_feature_set(features, "features")
        #: the feature set (a :class:`~shapeservo_gym.feature_sets.FeatureSet`) and its name
        self.feature_set: FeatureSet = feature_set
        self.features: str = feature_set.name
        self.n_points = check_int(n_points, "n_contour_points", low=3)
        self.camera = Camera(camera_config)
        self.image_size = camera_config.image_size
        if noise is not None and not isinstance(noise, CameraNoiseConfig):
            raise TypeError(f"noise must be a CameraNoiseConfig or None, got {type(noise).__name__}")
        self.noise = noise if noise is not None else CameraNoiseConfig()
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        #: the last :meth:`observe` call's frame: whether it was dropped (the previous one returned again) and
        #: the image-plane jitter (px, (2,)) shifted into it (None without jitter); read by the pixel observation
        self.last_dropped: bool = False
        self.last_shift_px: np.ndarray | None = None
        #: camera perturbation (:mod:`shapeservo_gym.perturbations`): a calibration error ``[du, dv, angle]``
        #: (px, rad; the image shifted and rotated about its centre) applied to every observation, and an
        #: occluding patch ``(size px, omega (2,) rad/s, phase (2,))`` applied with ``rng`` only; None: off
        self.calibration: np.ndarray | None = None
        self.occlusion: tuple[float, np.ndarray, np.ndarray] | None = None
        self.frame_dt = 1.0 / 30.0  #: time between frames (s), for the occluding patch's motion
        self._frame_index = 0
        #: the last occluded frame's patch ``[u0, v0, u1, v1]`` px (None before the first; may lie partly off the image)
        self.last_occlusion_box: list[int] | None = None

    def reset(self) -> None:
        """Forget the previous frame (used for dropped frames) and restart the occluding patch's motion."""
        self._previous = None
        self._frame_index = 0

    def in_view(self, outline_px: np.ndarray) -> bool:
        """True when the whole outline lies inside the image."""
        w, h = self.image_size
        lo, hi = outline_px.min(axis=0), outline_px.max(axis=0)
        return bool(lo[0] >= 0.0 and lo[1] >= 0.0 and hi[0] <= w - 1 and hi[1] <= h - 1)

    def observe(
        self, outline_world: np.ndarray, rng: np.random.Generator | None = None
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """``(contour (n, 2) px, features (dim,))``, or None when the object is not fully in view.

        ``rng`` drives the camera noise; without it (or with noise off) the observation is exact.
        """
        outline_px = self.camera.world_to_pixel(outline_world)
        if self.calibration is not None:
            outline_px = self._miscalibrated(outline_px)
        occlude = None
        if self.occlusion is not None and rng is not None:
            occlude = self._occlusion_box(outline_px)
        noisy = rng is not None and self.noise.enabled
        dropped = noisy and self._previous is not None and rng.random() < self.noise.drop_probability
        self.last_dropped, self.last_shift_px = dropped, None
        if dropped:
            return self._previous
        if noisy and self.noise.pixel_jitter > 0.0:
            self.last_shift_px = shift = rng.normal(0.0, self.noise.pixel_jitter, size=2)
            outline_px = outline_px + shift
        if not self.in_view(outline_px):
            return None
        if self.contour_source == "image":
            contour = image_contour(outline_px, self.image_size, n=self.n_points, occlude=occlude)
            if contour is None:
                return None
        else:
            contour = geometric_contour(outline_px, n=self.n_points)
        if noisy and self.noise.pixel_jitter > 0.0:
            contour = contour + rng.normal(0.0, self.noise.pixel_jitter, size=contour.shape)
        try:
            features = self.feature_set(contour, self.image_size)
        except DegenerateContourError:
            return None
        self._previous = (contour, features)
        return contour, features

    def _miscalibrated(self, outline_px: np.ndarray) -> np.ndarray:
        du, dv, angle = self.calibration
        centre = np.array(self.image_size, dtype=np.float64) / 2.0
        c, s = np.cos(angle), np.sin(angle)
        q = outline_px - centre
        return np.stack([c * q[:, 0] - s * q[:, 1], s * q[:, 0] + c * q[:, 1]], axis=1) + centre + (du, dv)

    def _occlusion_box(self, outline_px: np.ndarray) -> tuple[int, int, int, int]:
        """The patch of this frame: its centre sweeps the outline's bounding box (Lissajous); advances the clock."""
        size, omega, phase = self.occlusion
        t = self._frame_index * self.frame_dt
        self._frame_index += 1
        lo, hi = outline_px.min(axis=0), outline_px.max(axis=0)
        centre = lo + (hi - lo) * (0.5 + 0.5 * np.sin(omega * t + phase))
        j0, i0 = np.floor(centre - size / 2.0).astype(int).tolist()
        side = int(round(size))
        box = (j0, i0, j0 + side, i0 + side)
        self.last_occlusion_box = list(box)
        return box


def subpixel_grid(k: int = 3) -> np.ndarray:
    """A deterministic ``k x k`` grid of sub-pixel shifts in ``[0, 1)^2`` px, (k*k, 2)."""
    g = np.arange(k) / k
    return np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)


def feature_noise_floor(observer: ContourObserver, outline_world: np.ndarray, shifts_px: np.ndarray) -> float:
    """Noise floor of a resting object's features: ``|| std_k s(shift_k) ||`` (norm of per-component std).

    The object is shifted by the given sub-pixel offsets (px, in the image plane), the offsets a resting
    object's true position takes relative to the pixel grid; only the image path varies with them.
    Returns ``inf`` when the object is out of view for some shift.

    Raises:
        TypeError: ``shifts_px`` does not hold real numbers.
        ValueError: ``shifts_px`` is not a finite (k, 2) array.
    """
    shifts_m = real_array(shifts_px, "shifts_px", shape=(None, 2)) * np.array([1.0, -1.0]) / observer.camera.px_per_m
    feats = []
    for shift in shifts_m:
        observed = observer.observe(outline_world + shift)
        if observed is None:
            return float("inf")
        feats.append(observed[1])
    return float(np.linalg.norm(np.std(np.array(feats), axis=0)))
