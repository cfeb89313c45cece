"""The shape-servoing Gymnasium environment (one class, six registered objects)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from shapeservo_gym import OBJECT_NAMES
from shapeservo_gym.actions import (
    ACTION_DIM,
    action_to_velocity,
    validate_action,
    velocity_limits,
    velocity_to_action,
)
from shapeservo_gym.config import CameraConfig, CameraNoiseConfig, GripperConfig, SceneConfig
from shapeservo_gym.envs.observation import OBS_MODES, ContourObserver
from shapeservo_gym.envs.task import ShapeServoTask
from shapeservo_gym.envs.task_cache import DEFAULT_TASK_CACHE, TaskCache
from shapeservo_gym.feature_sets import FeatureSet, MomentFeatures, make_feature_set
from shapeservo_gym.metrics import contour_distance
from shapeservo_gym.perturbations import PerturbationConfig, PerturbationState, perturbed_object
from shapeservo_gym.presets import make_preset, stability_numbers
from shapeservo_gym.sim import Scene
from shapeservo_gym.tasks import GOAL_DIFFICULTIES, Goal, GoalConfig
from shapeservo_gym.validation import check_bool, check_choice, check_int, check_real, real_array
from shapeservo_gym.vision.pixels import DEFAULT_PIXEL_SIZE, PixelRenderer

#: Dimension and bounds of the default feature set (the paper's 10 moments): s1..s9 in [-1, 1], s10 in
#: [-0.5, 0.5]. The env's own come from its feature set (``env.feature_set.dim``, ``.low``, ``.high``).
N_FEATURES = 10
FEATURE_LOW = MomentFeatures().low
FEATURE_HIGH = MomentFeatures().high


def _config(value: Any, kind: type, name: str) -> Any:
    """``value`` if it is a ``kind`` instance, ``kind()`` if None; ``TypeError`` naming ``name`` otherwise."""
    if value is None:
        return kind()
    if not isinstance(value, kind):
        raise TypeError(f"{name} must be a {kind.__name__} or None, got {type(value).__name__}")
    return value


def _observation_space(
    feature_set: FeatureSet, obs_mode: str = "features", pixels: PixelRenderer | None = None
) -> spaces.Dict:
    """Features (dim) + normalised gripper poses (6), and the achieved / desired goals (dim each); float32.

    ``obs_mode="pixels"``: the image (``pixels.shape``, uint8) instead of the features + poses vector;
    ``"features+pixels"``: both.
    """
    low, high = feature_set.low, feature_set.high
    pose_low, pose_high = -np.ones(6, dtype=np.float32), np.ones(6, dtype=np.float32)
    keys = {
        "observation": spaces.Box(np.concatenate([low, pose_low]), np.concatenate([high, pose_high]), dtype=np.float32),
        "achieved_goal": spaces.Box(low, high, dtype=np.float32),
        "desired_goal": spaces.Box(low, high, dtype=np.float32),
    }
    if obs_mode != "features":
        keys["pixels"] = spaces.Box(0, 255, shape=pixels.shape, dtype=np.uint8)
        if obs_mode == "pixels":
            del keys["observation"]
    return spaces.Dict(keys)


def _pixel_options(obs_mode: str, size: Any, channels: Any, antialias: Any) -> dict[str, Any] | None:
    """The :class:`PixelRenderer` arguments of a pixel mode (defaults filled in); None for ``"features"``."""
    given = {"pixel_size": size, "pixel_channels": channels, "pixel_antialias": antialias}
    if obs_mode == "features":
        named = [name for name, value in given.items() if value is not None]
        if named:
            raise ValueError(
                f"{named[0]} applies to obs_mode 'pixels' or 'features+pixels' only, got {given[named[0]]!r} "
                "with obs_mode='features'"
            )
        return None
    return {
        "size": DEFAULT_PIXEL_SIZE if size is None else size,
        "channels": 3 if channels is None else channels,
        "antialias": True if antialias is None else antialias,
    }


class ShapeServoEnv(gym.Env):
    r"""Dual-gripper shape servoing of a composite rigid-deformable object from contour features.

    ## Description
    Two kinematic grippers hold the two ends of an object lying on a table (Pymunk 2-D physics, top
    view). A fixed camera (640 x 480 px over 0.8 m x 0.6 m) sees the object; its contour, resampled to
    300 points, is compressed into the 10 contour-moment features ``s`` of Qi et al. (Algorithm 1), or
    another feature set (``features=``). The task is to move the grippers until ``s`` matches the goal
    ``s_d``, the features of a reachable target shape.

    ## Action Space
    ``Box(-1, 1, (6,), float32)``: ``[vx1, vy1, w1, vx2, vy2, w2]`` scaled by the limits
    ``|v| <= 0.06 m/s`` per axis and ``|w| <= 0.2 rad/s`` (paper Sect. VI). Out-of-range finite actions
    are clipped; NaN/inf or a wrong shape raises ``ValueError`` before anything reaches the physics.
    ``action_to_velocity`` / ``velocity_to_action`` convert both ways.

    ## Observation Space
    A ``Dict`` accepted by stable-baselines3's ``HerReplayBuffer`` (all float32), over the feature set's
    ``dim`` features (``features=``, :mod:`shapeservo_gym.feature_sets`; the paper's 10 by default):

    | key / index | meaning | min | max |
    |---|---|---|---|
    | ``observation[0:7]`` | s1..s7, normalised log Hu invariants | -1 | 1 |
    | ``observation[7:9]`` | s8, s9, normalised contour centroid (u, v) | -1 | 1 |
    | ``observation[9]`` | s10, principal angle / pi | -0.5 | 0.5 |
    | ``observation[dim:dim+2]`` | gripper 1 position, ``2 x / width_m - 1``, ``2 y / height_m - 1`` | -1 | 1 |
    | ``observation[dim+2]`` | gripper 1 angle / pi (wrapped) | -1 | 1 |
    | ``observation[dim+3:dim+6]`` | the same for gripper 2 | -1 | 1 |
    | ``achieved_goal`` | s (dim) | as above | as above |
    | ``desired_goal`` | s_d (dim) | as above | as above |

    The first three rows are the default set's; another set has its own components and bounds
    (``env.feature_set.labels``, ``.low``, ``.high``): ``"fourier"`` 4 H + 1 (normalised elliptic Fourier
    descriptors, size, centroid, axis angle), ``"points"`` 2 n (the contour's points in [-1, 1]). Features are
    clipped to the bounds.

    ``obs_mode`` (:data:`shapeservo_gym.envs.observation.OBS_MODES`) picks what the policy sees:

    | ``obs_mode`` | keys |
    |---|---|
    | ``"features"`` (default) | ``observation``, ``achieved_goal``, ``desired_goal`` (the table above) |
    | ``"pixels"`` | ``pixels``, ``achieved_goal``, ``desired_goal`` |
    | ``"features+pixels"`` | ``observation``, ``achieved_goal``, ``desired_goal``, ``pixels`` |

    ``pixels`` is ``Box(0, 255, (H, W, C), uint8)``, channel-last as stable-baselines3's ``CnnPolicy`` /
    ``MultiInputPolicy`` want it: the camera image of the object alone, no contours, gripper markers or target
    (:mod:`shapeservo_gym.vision.pixels`). It is rendered from the contour pipeline's camera model directly at
    ``pixel_size = (W, H)`` (default 96 x 96: the camera's whole 0.8 m x 0.6 m view, so the pixels are 8.3 mm
    wide and 6.25 mm tall), as the coverage of each pixel by the object (anti-aliased, 4 x 4 samples a pixel;
    ``pixel_antialias=False``: binary, the pixels at least half covered); gray (``pixel_channels=1``: object 255
    on 0) or RGB (``3``, default: the ``rgb_array`` frame's object colour on its table colour). It shows the frame
    the features come from: the camera noise's jitter shifts it by the same offset (its per-point contour noise
    has no image counterpart), a dropped frame repeats the previous image, and after a failure it stays at the
    last frame, as the features do. The goal keys stay the feature vectors in every mode, so ``compute_reward``
    and HER work unchanged; the goal image (same size and colours, no noise) is ``info["goal_pixels"]`` in the
    reset info and :meth:`goal_pixels`. Nothing is rendered in ``"features"`` mode.

    ## Rewards
    ``"dense"`` (default): ``-||s - s_d||``. ``"sparse"``: 0 on success, -1 otherwise.
    ``compute_reward(achieved_goal, desired_goal, info)`` is vectorised over a batch.

    ## Starting State
    The object is laid flat near the centre of the view (uniform offset up to ``start_offset`` m and
    ``start_rotation`` rad), then deformed by one goal-sampler drive so that the start is a generic,
    non-symmetric shape. The goal is drawn from that start (see :mod:`shapeservo_gym.tasks`).
    ``reset(options={"goal_gripper_poses": poses})`` drives to the given (2, 3) poses for the goal
    instead; ``options={"start_gripper_poses": poses}`` fixes the start deformation the same way.

    ## Info
    Every ``info``: ``features`` (s, float64), ``shape_error`` (``||e1||``, from the float32 observation, as
    the reward), ``contour`` (N x 2 px), ``gripper_poses`` (2 x 3, SI), ``velocity`` (the applied 6-D
    velocity after clipping and the workspace clamp, SI), ``grasp_strain`` (2, m), ``grasp_slip`` (2, bool),
    ``is_success`` (inside the tolerance, no failure), ``failure`` (None or a reason string). The reset
    ``info`` also has ``goal_features`` and ``goal_contour``, constant per episode (also
    ``env.unwrapped.goal``), and in the pixel modes ``goal_pixels`` (the goal image, :meth:`goal_pixels`). The
    contour distance to the goal is computed on demand: :meth:`contour_distance`.

    ## Episode End
    ``terminated`` on success (``||s - s_d|| <= success_tolerance``; switched off by
    ``terminate_on_success=False``, which the paper-style evaluation uses to measure settling over a fixed
    horizon) or on an unrecoverable failure:
    ``info["failure"]`` is ``"out_of_view"`` (the object left the image or its contour vanished) or
    ``"physics"`` (non-finite or runaway physics state). Truncation after 450 steps (15 s) by
    ``TimeLimit`` at registration.

    ## Arguments
    ``object_name`` (one of :data:`shapeservo_gym.OBJECT_NAMES`), ``render_mode`` (``"rgb_array"``,
    ``"human"``), ``contour_source`` (``"image"``, ``"geometric"``), ``reward_type``,
    ``success_tolerance`` (default None: the feature set's, 0.03 for the paper's), ``n_contour_points`` (300),
    ``goal_difficulty``
    (``"default"``, ``"hard"``) or ``goal_config`` (a :class:`GoalConfig`), ``camera_noise``
    (:class:`CameraNoiseConfig`), ``scene_config``, ``gripper_config``, ``camera_config``,
    ``object_overrides`` (dict of preset fields), ``start_offset`` (m), ``start_rotation`` (rad),
    ``start_deformation`` (bool), ``terminate_on_success`` (bool, default True), ``features`` (the
    feature set, a name in :data:`shapeservo_gym.feature_sets.FEATURE_SETS`): ``"moments"`` (default, the
    paper's 10 features), ``"moments_reflection"`` (the same, but s7 is the signed, reflection-aware
    phi_7 feature of :func:`shapeservo_gym.features.reflection_feature`, still in [-1, 1], so that a goal
    and its mirror image about its principal axis differ), ``"fourier"`` (normalised elliptic Fourier
    descriptors plus size and pose) or ``"points"`` (the resampled contour), and ``feature_params`` (a dict
    of its parameters, e.g. ``{"harmonics": 10}`` or ``{"n_points": 64}``; an unknown one raises
    ``TypeError``). The goal, the noise-floor test of goal sampling, the observation, the reward, the default
    ``success_tolerance``, the goal thresholds left None in the ``GoalConfig`` and :meth:`deformation_jacobian`
    all follow the feature set. ``obs_mode`` (``"features"``, default; ``"pixels"``; ``"features+pixels"``: see
    Observation Space) with, for the pixel modes only (a value other than None raises ``ValueError`` with
    ``"features"``): ``pixel_size`` (``(W, H)`` px, or an int for a square image, each 1..2048; default 96),
    ``pixel_channels`` (1 or 3, default 3) and ``pixel_antialias`` (bool, default True). ``perturbations`` (a
    :class:`~shapeservo_gym.perturbations.PerturbationConfig`, default None: off) switches on robustness
    families, drawn from ``np_random``: ``unknown_object`` (per-episode stiffness, mass, damping, table friction
    and grasp force factors around the preset; the start and the goal are sampled on the perturbed object),
    ``time_varying`` (stiffness drifting within the episode: ramp or sine), ``camera`` (jitter, dropped frames, a
    static calibration offset/rotation, through which the goal is also observed, and a moving occluding patch;
    the last two need ``obs_mode="features"``) and ``actuation`` (a command delay of control periods, gain error
    and velocity noise on the grippers); levels 1-3 by ``PerturbationConfig.level``. The reset ``info`` then has
    ``perturbation`` (the drawn values), each step's ``info`` ``perturbation`` with what changes
    (``stiffness_scale``, ``occlusion_box``); details in :mod:`shapeservo_gym.perturbations`. ``task_cache``
    (int >= 0, default 64; 0: off): how many drawn tasks (start and goal) the env keeps, so that a ``reset``
    that would draw one of them again (the same seed, options and configuration) restores it in a few
    milliseconds instead of driving and settling copies of the scene; the episode is the same bit for bit
    (:mod:`shapeservo_gym.envs.task_cache`; ``env.unwrapped.task_cache.hits`` counts the restores). Unknown
    keyword arguments raise ``TypeError``.

    ## Version History
    * v1: starts and goals are recorded **at rest**: after each drive the scene is held still until every
      body is slower than 0.2 mm/s for 10 steps (at least 15, at most 400 steps; ``GoalConfig.rest_speed``,
      ``rest_steps``, ``max_settle_steps``), where v0 waited a fixed 15 steps (0.5 s). The drag-dominated
      cable was still moving at 20-45 mm/s then, and its v0 goals crept by 0.07 in the features (11 px)
      over the next 5 s, so a policy that reached them could not hold them. The task distribution
      changes on the cable and the beam (and slightly elsewhere); observations and reward are computed as
      in v0. The step ``info`` is leaner: ``goal_features`` and ``goal_contour`` come with the reset info
      only, and ``contour_distance`` is a method (:meth:`contour_distance`) instead of a per-step key. New
      option ``features="moments_reflection"`` (the default ``"moments"`` is v0's). The env pickles and
      deep-copies mid-episode (the copy continues bit for bit; v0 raised ``TypeError``). Later, without a
      version bump (the default env's episodes are unchanged bit for bit): feature sets ``"fourier"`` and
      ``"points"`` and ``feature_params``; ``success_tolerance`` and the goal thresholds default to the
      feature set's; ``obs_mode="pixels"`` and ``"features+pixels"`` (a uint8 image of the object) with
      ``pixel_size``, ``pixel_channels``, ``pixel_antialias``, and the goal image (``goal_pixels``).
      Fix (no change to any episode without ``CameraNoiseConfig(drop_probability > 0)``): with dropped
      frames on, the first observation of an episode could "repeat" the last goal candidate the sampler
      had observed (the start then read as the goal); the camera model now forgets it before the start.
      New option ``perturbations`` (:mod:`shapeservo_gym.perturbations`; off by default, the episodes
      unchanged bit for bit).
      New option ``task_cache`` (on by default): a repeated reset of a task restores it (the episodes
      unchanged bit for bit, only faster).
    * v0: initial release.

    Example:
        >>> import gymnasium as gym
        >>> import shapeservo_gym
        >>> env = gym.make("ShapeServo/ElasticCable-v1")
        >>> obs, info = env.reset(seed=0)
        >>> sorted(obs)
        ['achieved_goal', 'desired_goal', 'observation']
        >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        >>> bool(np.isclose(reward, -info["shape_error"]))
        True
        >>> env.close()

    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(
        self,
        object_name: str = "ElasticCable",
        *,
        render_mode: str | None = None,
        contour_source: str = "image",
        features: str = "moments",
        feature_params: dict[str, Any] | None = None,
        reward_type: str = "dense",
        success_tolerance: float | None = None,
        n_contour_points: int = 300,
        goal_difficulty: str = "default",
        goal_config: GoalConfig | None = None,
        camera_noise: CameraNoiseConfig | None = None,
        scene_config: SceneConfig | None = None,
        gripper_config: GripperConfig | None = None,
        camera_config: CameraConfig | None = None,
        object_overrides: dict[str, Any] | None = None,
        start_offset: float = 0.04,
        start_rotation: float = math.radians(15.0),
        start_deformation: bool = True,
        terminate_on_success: bool = True,
        obs_mode: str = "features",
        pixel_size: int | tuple[int, int] | None = None,
        pixel_channels: int | None = None,
        pixel_antialias: bool | None = None,
        perturbations: PerturbationConfig | None = None,
        task_cache: int = DEFAULT_TASK_CACHE,
    ) -> None:
        self.object_name = check_choice(object_name, "object_name", OBJECT_NAMES)
        if render_mode is not None:
            check_choice(render_mode, "render_mode", self.metadata["render_modes"])
        self.render_mode = render_mode
        self._set_up_physics(object_overrides, scene_config, gripper_config, camera_config)
        self.start_offset = check_real(start_offset, "start_offset", low=0.0)
        self.start_rotation = check_real(start_rotation, "start_rotation", low=0.0)
        self.start_deformation = check_bool(start_deformation, "start_deformation")
        camera_noise = self._set_up_perturbations(perturbations, camera_noise, obs_mode, contour_source)
        self._set_up_observation(
            features, feature_params, contour_source, n_contour_points, camera_noise,
            obs_mode, pixel_size, pixel_channels, pixel_antialias,
        )  # fmt: skip
        self.task = self._make_task(
            goal_difficulty, goal_config, n_contour_points, success_tolerance, reward_type, terminate_on_success
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)
        self.observation_space = _observation_space(self.feature_set, self.obs_mode, self.pixel_renderer)
        self._object_overrides = dict(object_overrides or {})
        #: the last ``task_cache`` drawn tasks, restored by a repeated reset (:mod:`~shapeservo_gym.envs.task_cache`)
        self.task_cache = TaskCache(check_int(task_cache, "task_cache", low=0))
        self._set_up_episode_state()

    def _set_up_episode_state(self) -> None:
        """The per-episode state before the first ``reset``: no scene, no observation, nominal physics."""
        self.scene: Scene | None = None
        self._frame: np.ndarray | None = None  # the pixel observation (pixel modes)
        self._goal_frame: np.ndarray | None = None  # the goal image (pixel modes)
        self._contour: np.ndarray | None = None
        self._features: np.ndarray | None = None
        self._velocity = np.zeros(ACTION_DIM)
        self._failure: str | None = None
        self._renderer = None
        #: the episode's physics (preset, scene and gripper configs): the nominal ones unless the
        #: ``unknown_object`` perturbation draws others at reset
        self._physics = (self.preset, self.scene_config, self.gripper_config)
        self._pert_state: PerturbationState | None = None  # the drawn families after the goal (None: all off)
        self._pert_info: dict[str, Any] = {}
        self._step0 = 0  # scene step count at the episode's start (time-varying stiffness clock)
        self._stiffness_cap = math.inf
        self._probe_twin: tuple[Scene, Scene] | None = None  # (scene, its copy) reused by deformation_jacobian

    def _set_up_perturbations(self, perturbations: Any, camera_noise: Any, obs_mode: Any, contour_source: Any) -> Any:
        """Validate ``perturbations`` (None when no family is on); return the camera noise the observer gets."""
        if perturbations is not None and not isinstance(perturbations, PerturbationConfig):
            raise TypeError(f"perturbations must be a PerturbationConfig or None, got {type(perturbations).__name__}")
        #: the perturbation families (:mod:`shapeservo_gym.perturbations`); None when all are off
        self.perturbations: PerturbationConfig | None = (
            perturbations if perturbations is not None and perturbations.enabled else None
        )
        cam = None if self.perturbations is None else self.perturbations.camera
        if cam is None:
            return camera_noise
        if camera_noise is not None and getattr(camera_noise, "enabled", False):
            raise ValueError(
                "perturbations.camera and camera_noise both add camera noise; give the jitter and drops in one of them"
            )
        if cam.needs_features_mode and obs_mode != "features":
            raise ValueError(
                "perturbations.camera offset, rotation and occlusion_size need obs_mode='features', "
                f"got obs_mode={obs_mode!r}"
            )
        if cam.occlusion_size > 0.0 and contour_source != "image":
            raise ValueError(
                "perturbations.camera.occlusion_size needs contour_source='image' (a mask to occlude), "
                f"got {contour_source!r}"
            )
        return cam.noise

    def _set_up_physics(
        self, object_overrides: Any, scene_config: Any, gripper_config: Any, camera_config: Any
    ) -> None:
        """The object preset and the scene, gripper and camera configurations (validated)."""
        if object_overrides is not None and not isinstance(object_overrides, Mapping):
            raise TypeError(f"object_overrides must be a dict or None, got {type(object_overrides).__name__}")
        self.preset = make_preset(self.object_name, **(object_overrides or {}))
        self.scene_config = _config(scene_config, SceneConfig, "scene_config")
        self.gripper_config = _config(gripper_config, GripperConfig, "gripper_config")
        self.camera_config = _config(camera_config, CameraConfig, "camera_config")
        self.velocity_limits = velocity_limits(self.gripper_config)
        cam = self.camera_config
        self._pose_scale = np.array([2.0 / cam.width_m, 2.0 / cam.height_m, 1.0 / np.pi])
        self._pose_offset = np.array([-1.0, -1.0, 0.0])

    def _set_up_observation(
        self,
        features: Any,
        feature_params: Any,
        contour_source: Any,
        n_contour_points: Any,
        camera_noise: Any,
        obs_mode: Any,
        pixel_size: Any,
        pixel_channels: Any,
        pixel_antialias: Any,
    ) -> None:
        """The feature set, the camera -> contour -> features observer and the pixel renderer (validated)."""
        #: the feature set (:mod:`shapeservo_gym.feature_sets`) and its name
        self.feature_set: FeatureSet = make_feature_set(features, feature_params)
        self.features: str = self.feature_set.name
        self.feature_params: dict[str, Any] = dict(self.feature_set.params)
        if camera_noise is not None:
            _config(camera_noise, CameraNoiseConfig, "camera_noise")
        self.observer = ContourObserver(
            self.camera_config, contour_source, n_contour_points, camera_noise, self.feature_set
        )
        self._obs_mode: str = check_choice(obs_mode, "obs_mode", OBS_MODES)
        pixel_kwargs = _pixel_options(self._obs_mode, pixel_size, pixel_channels, pixel_antialias)
        #: the renderer of the pixel observation (None in ``"features"`` mode: nothing is rendered)
        self.pixel_renderer: PixelRenderer | None = (
            None if pixel_kwargs is None else PixelRenderer(self.camera_config, **pixel_kwargs)
        )

    def _make_task(
        self,
        goal_difficulty: Any,
        goal_config: Any,
        n_contour_points: int,
        success_tolerance: Any,
        reward_type: Any,
        terminate_on_success: Any,
    ) -> ShapeServoTask:
        """The task: goal configuration (``goal_config`` or the named difficulty), tolerance, reward, termination."""
        difficulty = GOAL_DIFFICULTIES[check_choice(goal_difficulty, "goal_difficulty", tuple(GOAL_DIFFICULTIES))]
        goal_config = difficulty if goal_config is None else _config(goal_config, GoalConfig, "goal_config")
        fs = self.feature_set
        floor_observer = ContourObserver(self.camera_config, "image", n_contour_points, features=fs)
        rigid = bool(getattr(self.preset, "rigid", False))
        tolerance = fs.success_tolerance if success_tolerance is None else success_tolerance
        return ShapeServoTask(
            goal_config, self.observer, floor_observer, self.velocity_limits, rigid,
            tolerance, reward_type, terminate_on_success,
        )  # fmt: skip

    # ------------------------------------------------------------------ public helpers
    @property
    def control_dt(self) -> float:
        """Control period (s): ``substep_dt * substeps``."""
        return self.scene_config.control_dt

    @property
    def obs_mode(self) -> str:
        """``"features"`` (default), ``"pixels"`` or ``"features+pixels"`` (fixed at construction)."""
        return self._obs_mode

    @property
    def contour_source(self) -> str:
        """``"image"`` or ``"geometric"``."""
        return self.observer.contour_source

    def action_to_velocity(self, action: Any) -> np.ndarray:
        """Normalised action -> gripper velocity (6,) in m/s and rad/s (clipped)."""
        return action_to_velocity(action, self.velocity_limits)

    def velocity_to_action(self, velocity: Any) -> np.ndarray:
        """Gripper velocity (6,) in m/s and rad/s -> normalised float32 action (saturated)."""
        return velocity_to_action(velocity, self.velocity_limits)

    def contour_distance(self) -> float:
        """Mean symmetric nearest-point distance (px) of the current contour to the goal contour.

        :func:`shapeservo_gym.metrics.contour_distance`, computed on demand (an exact 300 x 300 search, about a
        fifth of a step: no longer part of every step's ``info`` since v1).
        """
        self._require_scene()
        return float(contour_distance(self._contour, self.goal.contour))

    def object_keypoints(self) -> np.ndarray:
        """Ordered world positions (m) of the object's bodies along its length, (n, 2)."""
        return self._require_scene().keypoints()

    def goal_pixels(self) -> np.ndarray:
        """The goal image: the settled goal shape as the pixel observation shows it (same size, channels).

        For image-goal methods (the goal keys of the observation stay feature vectors). Rendered without camera
        noise from the goal's outline (:attr:`Goal.outline`), or from the goal contour where the outline is not
        known; also in the reset ``info`` as ``"goal_pixels"``. A fresh ``(H, W, C)`` uint8 array.

        Raises:
            RuntimeError: ``obs_mode="features"`` (no pixel observation), or before :meth:`reset`.
        """
        if self.pixel_renderer is None:
            raise RuntimeError("goal_pixels() needs obs_mode='pixels' or 'features+pixels', got 'features'")
        self._require_scene()
        return self._goal_frame.copy()

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray | float:
        """Reward for (batches of) achieved / desired goals (:meth:`ShapeServoTask.compute_reward`)."""
        return self.task.compute_reward(achieved_goal, desired_goal, info)

    def compute_terminated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> bool | np.ndarray:
        """Termination for (batches of) goals and infos (:meth:`ShapeServoTask.compute_terminated`)."""
        return self.task.compute_terminated(achieved_goal, desired_goal, info)

    def compute_truncated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> bool | np.ndarray:
        """Always False: truncation is the registered ``TimeLimit`` (:meth:`ShapeServoTask.compute_truncated`)."""
        return self.task.compute_truncated(achieved_goal, desired_goal, info)

    @property
    def goal(self) -> Goal | None:
        """The episode's goal (gripper poses, contour, features), held by the task."""
        return self.task.goal

    @property
    def success_tolerance(self) -> float:
        """Success tolerance on ``||s - s_d||`` (the task's; settable, > 0)."""
        return self.task.tolerance

    @success_tolerance.setter
    def success_tolerance(self, value: float) -> None:
        self.task.tolerance = value

    @property
    def reward_type(self) -> str:
        """``"dense"`` or ``"sparse"`` (the task's)."""
        return self.task.reward_type

    @property
    def terminate_on_success(self) -> bool:
        """Whether success ends an episode (the task's; settable)."""
        return self.task.terminate_on_success

    @terminate_on_success.setter
    def terminate_on_success(self, value: bool) -> None:
        self.task.terminate_on_success = value

    @property
    def goal_config(self) -> GoalConfig:
        """How starts and goals are drawn (the task's)."""
        return self.task.config

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Fresh scene, randomised start and a reachable goal, all from ``self.np_random``."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"start_gripper_poses", "goal_gripper_poses"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; known: start_gripper_poses, goal_gripper_poses")
        rng = self.np_random
        self.observer.reset()
        self._failure = None
        self._velocity = np.zeros(ACTION_DIM)
        if self.perturbations is not None:
            self._draw_object(rng)  # before the start and the goal: both are sampled on the perturbed object
        self.scene = scene = self._draw_task(
            rng, self._poses_option(options, "start_gripper_poses"), self._poses_option(options, "goal_gripper_poses")
        )
        if self.perturbations is not None:
            self._draw_after_goal(rng, scene)
        self._goal_obs = self._clip_features(self.goal.features)
        self._frame = None
        self.observer.reset()  # goal sampling observed candidates: the first frame must not "repeat" one of them
        self._contour, self._features = self._observe(scene)
        if self.render_mode == "human":
            self.render()
        poses = scene.gripper_poses()
        obs = self._obs(poses)
        error, success, _, _ = self.task.outcome(obs["achieved_goal"], obs["desired_goal"], self._failure)
        info = self._info(poses, error, success)
        info["goal_features"] = self.goal.features.copy()  # constant per episode: in the reset info only
        info["goal_contour"] = self.goal.contour.copy()
        if self._pert_state is not None:
            info["perturbation"] = {**self._pert_info, **self._step_perturbation_info(1.0)}
        if self.pixel_renderer is not None:
            self._goal_frame = self._render_goal()
            info["goal_pixels"] = self._goal_frame.copy()
        return obs, info

    def step(self, action: Any):
        """Validate and scale the action; substeps; observe; reward; terminated; info."""
        scene = self._require_scene()
        velocity = validate_action(action) * self.velocity_limits
        if self._failure is None:
            if self._pert_state is not None:
                velocity = self._perturb_step(scene, velocity)
            scene.step(velocity)
            self._velocity = scene.applied_velocity  # a copy already
            if scene.failure is not None:
                self._failure = scene.failure
            else:
                observed = self._observe(scene)
                if observed is None:
                    self._failure = "out_of_view"
                else:
                    self._contour, self._features = observed
        else:
            self._velocity = np.zeros(ACTION_DIM)
        poses = scene.gripper_poses()
        obs = self._obs(poses)
        error, success, reward, terminated = self.task.outcome(obs["achieved_goal"], obs["desired_goal"], self._failure)
        info = self._info(poses, error, success)
        if self._pert_state is not None:
            info["perturbation"] = self._step_perturbation_info(scene.stiffness_scale)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    def render(self):
        """``rgb_array``: an (H, W, 3) uint8 frame (paper Fig. 10 style); ``human``: a pygame window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        from shapeservo_gym.vision.render import draw_frame

        scene = self._require_scene()
        frame = draw_frame(
            self.observer.camera,
            scene.outline(),
            scene.gripper_poses(),
            self._contour,
            self.goal.contour,
            marker_radius=self.gripper_config.marker_radius,
        )
        if self.render_mode == "rgb_array":
            return frame
        if self._renderer is None:
            from shapeservo_gym.envs.human_render import HumanRenderer

            self._renderer = HumanRenderer(self.camera_config.image_size, self.metadata["render_fps"])
        self._renderer.show(frame)
        return None

    def close(self) -> None:
        """Release the pygame window if any; safe to call twice."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ oracle and state
    def deformation_jacobian(
        self,
        delta: float = 0.5,
        steps: int = 1,
        source: str = "geometric",
        *,
        method: str = "dynamic",
        settle_steps: int | None = None,
    ) -> np.ndarray:
        r"""The true n x 6 deformation Jacobian ``ds/du`` (per m/s, per rad/s) by central differences.

        For each velocity axis j, two copies of the scene (:meth:`Scene.copy`) are driven ``steps``
        control periods at ``+delta * limit_j`` and ``-delta * limit_j`` on that axis (all other axes zero)
        and give features ``s+`` and ``s-``:

            ``J[:, j] = (s+ - s-) / (2 delta limit_j steps dt)``

        (``limit_j`` in m/s or rad/s, ``dt`` = :attr:`control_dt`): the feature change per gripper
        displacement ``2 delta limit_j steps dt`` (m or rad), divided back into a rate.

        * ``"dynamic"`` (default, as in v0): features read right after the probe, while the object still
          moves: the one-step response, lag and inertia included.
        * ``"quasi_static"``: both copies are then held still ``settle_steps`` control periods (default 90,
          3 s) before the features are read: ``J`` maps a small displacement to the change of the settled
          shape (a drift of the scene's own cancels in the difference). The defaults probe +-1 mm and
          +-0.0033 rad, a feature change of order 1e-3 against the geometric source's 1e-12 rounding.
          ``settle_steps=0`` reproduces ``"dynamic"``.

        How the defaults were chosen and where the oracle is unreliable (near-symmetric shapes, buckling,
        rigidly closed grasps): ``docs/design_notes.md`` and ``docs/jacobian_study.md``.

        Args:
            delta: probe speed as a fraction of the velocity limit, in (0, 1].
            steps: probe length in control periods, an int >= 1.
            source: ``"geometric"`` (default: the exact outline, no pixel noise) or ``"image"`` (the
                camera path without noise; its sub-pixel quantisation needs larger probes).
            method: ``"dynamic"`` or ``"quasi_static"``.
            settle_steps: ``"quasi_static"`` only, an int >= 0 (``None``: 90); must stay ``None`` for
                ``"dynamic"``.

        Returns:
            The (n, 6) Jacobian, float64, n the feature set's ``dim``. It costs 12 scene copies and
            ``12 (steps + settle_steps)`` control steps; the env (its scene, observation and random generators)
            is untouched.

        Raises:
            TypeError, ValueError: a bad argument (named in the message).
            RuntimeError: a probe left the view or failed.

        An oracle for judging estimators: the reference controllers never call it.

        Example:
            >>> import gymnasium as gym
            >>> import shapeservo_gym
            >>> env = gym.make("ShapeServo/ElasticCable-v1").unwrapped
            >>> _ = env.reset(seed=0)
            >>> J = env.deformation_jacobian(method="quasi_static")
            >>> J.shape, bool(np.isfinite(J).all())
            ((10, 6), True)
            >>> bool(np.array_equal(env.deformation_jacobian(method="quasi_static", settle_steps=0),
            ...                     env.deformation_jacobian(method="dynamic")))
            True

        """
        scene = self._require_scene()
        steps, settle = self._check_jacobian_args(delta, steps, source, method, settle_steps)
        # the env's feature set; one named otherwise by assigning ``features`` (with its default parameters)
        fs = self.feature_set if self.features == self.feature_set.name else make_feature_set(self.features)
        observer = ContourObserver(self.camera_config, source, self.observer.n_points, features=fs)
        jac = np.zeros((fs.dim, ACTION_DIM))
        for j in range(ACTION_DIM):
            speed = delta * self.velocity_limits[j]
            plus, minus = (self._probe(scene, observer, j, sign * speed, steps, settle) for sign in (1.0, -1.0))
            jac[:, j] = (plus - minus) / (2.0 * speed * steps * self.control_dt)
        return jac

    def _probe_copy(self, scene: Scene) -> Scene:
        """A copy of ``scene`` for one probe: restored into the last probe's copy when it was built for this
        very scene (:meth:`Scene.copy` with ``into``, the same bits without rebuilding the object).
        """
        twin = self._probe_twin
        if twin is not None and twin[0] is scene:
            return scene.copy(into=twin[1])
        copy = scene.copy()
        self._probe_twin = (scene, copy)
        return copy

    def _probe(
        self, scene: Scene, observer: ContourObserver, axis: int, speed: float, steps: int, settle: int
    ) -> np.ndarray:
        """Features of a copy of ``scene`` after ``steps`` periods at ``speed`` on ``axis``, then ``settle`` still."""
        copy, velocity, rest = self._probe_copy(scene), np.zeros(ACTION_DIM), np.zeros(ACTION_DIM)
        velocity[axis] = speed
        for _ in range(steps):
            copy.step(velocity)
        for _ in range(settle):
            copy.step(rest)
        observed = observer.observe(copy.outline())
        if observed is None or copy.failure is not None:
            raise RuntimeError(f"deformation_jacobian: probe on axis {axis} left the view or failed")
        return observed[1]

    @staticmethod
    def _check_jacobian_args(delta: Any, steps: Any, source: Any, method: Any, settle_steps: Any) -> tuple[int, int]:
        """Validate :meth:`deformation_jacobian`'s arguments; return ``(steps, settle_steps)`` resolved."""
        check_choice(method, "method", ("dynamic", "quasi_static"))
        check_choice(source, "source", ("geometric", "image"))
        check_real(delta, "delta", low=0.0, high=1.0, low_open=True)  # a fraction of the velocity limit
        steps = check_int(steps, "steps", low=1)
        if method == "dynamic":
            if settle_steps is not None:
                raise ValueError(
                    f"settle_steps applies to method='quasi_static' only, got {settle_steps!r} with 'dynamic'"
                )
            return steps, 0
        return steps, 90 if settle_steps is None else check_int(settle_steps, "settle_steps", low=0)

    def get_state(self) -> dict[str, Any]:
        """Everything needed to continue the episode exactly: scene state, goal and last observation."""
        scene = self._require_scene()
        goal = self.goal
        outline = () if goal.outline is None else (goal.outline.copy(),)
        return {
            "scene": scene.get_state(),
            "goal": (goal.gripper_poses.copy(), goal.contour.copy(), goal.features.copy(), *outline),
            "contour": self._contour.copy(),
            "features": self._features.copy(),
            "velocity": self._velocity.copy(),
            "failure": self._failure,
            **({} if self._frame is None else {"pixels": self._frame.copy()}),
            **({} if self._pert_state is None else {"perturbation": self._pert_state.get_state(self._step0)}),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state returned by :meth:`get_state`."""
        scene = self._require_scene()
        scene.set_state(state["scene"])
        self.task.goal = Goal(*(np.array(x) for x in state["goal"]))
        self._goal_obs = self._clip_features(self.goal.features)
        self._contour = np.array(state["contour"])
        self._features = np.array(state["features"])
        self._velocity = np.array(state["velocity"])
        self._failure = state["failure"]
        if self._pert_state is not None and "perturbation" in state:
            self._pert_state.set_state(state["perturbation"])
            self._step0 = int(state["perturbation"]["step0"])
        if self.pixel_renderer is not None:
            frame = state.get("pixels")
            shape = self.pixel_renderer.shape
            ok = frame is not None and np.shape(frame) == shape
            self._frame = np.array(frame, dtype=np.uint8) if ok else self.pixel_renderer.render(scene.outline())
            self._goal_frame = self._render_goal()

    # ------------------------------------------------------------------ internals
    def _require_scene(self) -> Scene:
        if self.scene is None:
            raise RuntimeError("call reset() before using the environment")
        return self.scene

    def _check_poses(self, poses: Any, name: str) -> np.ndarray:
        return real_array(poses, name, shape=(2, 3))  # [x, y, theta] per gripper

    def _draw_task(
        self, rng: np.random.Generator, start_poses: np.ndarray | None, goal_poses: np.ndarray | None
    ) -> Scene:
        """The start scene and the goal (``self.task.goal``), drawn from ``rng`` or restored from the task cache."""
        cache = self.task_cache
        inputs = (
            self._physics, self.camera_config, self.task.config,
            self.start_offset, self.start_rotation, self.start_deformation,
        )  # fmt: skip
        key = cache.key(rng, inputs, (start_poses, goal_poses))
        hit = cache.restore(key, rng)
        if hit is not None:
            scene, self.task.goal = hit
            return scene
        scene = self._start_scene(rng, start_poses)
        observed = self.task.observe(scene)
        if observed is None:
            raise RuntimeError("the start configuration is not in view; reduce start_offset")
        goal = self.task.reset_goal(scene, rng, observed[1], goal_poses)
        cache.store(key, rng, scene, goal)
        return scene

    def _start_scene(self, rng: np.random.Generator, start_poses: np.ndarray | None) -> Scene:
        """A fresh scene with the object near the view's centre, deformed by the task's start drive."""
        centre = np.array([self.camera_config.width_m, self.camera_config.height_m]) / 2.0
        offset = rng.uniform(-1.0, 1.0, size=2) * self.start_offset
        angle = float(rng.uniform(-1.0, 1.0) * self.start_rotation)
        pose = (float(centre[0] + offset[0]), float(centre[1] + offset[1]), angle)
        preset, scene_config, gripper_config = self._physics
        scene = Scene(preset, scene_config, gripper_config, self.camera_config, pose=pose)
        if start_poses is not None or self.start_deformation:
            scene = self.task.deform_start(scene, rng, start_poses)
        return scene

    def _draw_object(self, rng: np.random.Generator) -> None:
        """Reset, first part: the ``unknown_object`` factors (drawn only when that family is on)."""
        pert = self.perturbations
        self.observer.calibration = self.observer.occlusion = None  # the start and goal use the nominal camera
        self._pert_info = {}
        tv = pert.time_varying
        drift_peak = 1.0 + (tv.amplitude if tv is not None else 0.0)
        if pert.unknown_object is not None:
            preset, scene_config, gripper_config, draws = perturbed_object(
                self.object_name, self._object_overrides, pert.unknown_object, drift_peak,
                self.scene_config, self.gripper_config, rng,
            )  # fmt: skip
            self._physics = (preset, scene_config, gripper_config)
            self._pert_info["unknown_object"] = draws
        preset, scene_config = self._physics[0], self._physics[1]
        c = max((n for _, _, n in stability_numbers(preset, scene_config.substep_dt)), default=0.0)
        self._stiffness_cap = 0.98 / (c * c) if c > 0.0 else math.inf

    def _draw_after_goal(self, rng: np.random.Generator, scene: Scene) -> None:
        """Reset, second part: the time-varying, camera and actuation draws; the goal seen by the camera."""
        self._pert_state = state = PerturbationState(self.perturbations, rng, self.velocity_limits)
        self._pert_info.update(state.info)
        self._step0 = scene.steps
        observer = self.observer
        observer.calibration, observer.occlusion = state.calibration, state.occlusion
        observer.frame_dt = self.control_dt
        goal = self.goal
        if state.calibration is not None and goal.outline is not None:
            observed = observer.observe(goal.outline)  # the goal through the same miscalibrated camera
            if observed is None:
                raise RuntimeError("the goal is not in view of the miscalibrated camera; reduce the camera offset")
            self.task.goal = Goal(goal.gripper_poses, observed[0], observed[1], goal.outline)

    def _perturb_step(self, scene: Scene, velocity: np.ndarray) -> np.ndarray:
        """The time-varying stiffness of this step and the executed velocity (actuation family)."""
        state = self._pert_state
        if state.config.time_varying is not None:
            t = (scene.steps - self._step0) * self.control_dt
            scene.set_stiffness_scale(min(state.stiffness_scale(t), self._stiffness_cap))
        if state.config.actuation is not None:
            velocity = state.actuate(velocity, self.np_random)
        return velocity

    def _step_perturbation_info(self, stiffness_scale: float) -> dict[str, Any]:
        """The per-step ``info["perturbation"]``: what changes during an episode."""
        out: dict[str, Any] = {}
        if self.perturbations.time_varying is not None:
            out["stiffness_scale"] = stiffness_scale
        if self.observer.occlusion is not None:
            out["occlusion_box"] = self.observer.last_occlusion_box
        return out

    def _poses_option(self, options: dict[str, Any], name: str) -> np.ndarray | None:
        return self._check_poses(options[name], name) if name in options else None

    def _observe(self, scene: Scene) -> tuple[np.ndarray, np.ndarray] | None:
        if self.pixel_renderer is None:
            return self.observer.observe(scene.outline(), self.np_random)
        # pixel modes: the image of the same frame, with the same jitter; a dropped frame keeps the last image
        outline = scene.outline()
        observer = self.observer
        observed = observer.observe(outline, self.np_random)
        if observed is not None and (not observer.last_dropped or self._frame is None):
            self._frame = self.pixel_renderer.render(outline, observer.last_shift_px)
        return observed

    def _render_goal(self) -> np.ndarray:
        """The goal image (noise-free): from the goal's outline, else from its contour (px -> world)."""
        goal = self.goal
        outline = goal.outline if goal.outline is not None else self.observer.camera.pixel_to_world(goal.contour)
        return self.pixel_renderer.render(outline)

    def _clip_features(self, features: np.ndarray) -> np.ndarray:
        """Features clipped to the feature set's bounds, as float32 (the goal's observation)."""
        return np.clip(features, self.feature_set.low, self.feature_set.high).astype(np.float32)

    def _normalised_poses(self, poses: np.ndarray) -> np.ndarray:
        """``[2x/W - 1, 2y/H - 1, wrap(theta)/pi]`` per gripper, (6,)."""
        out = (poses * self._pose_scale + self._pose_offset).reshape(6)
        out[2::3] = (out[2::3] + 1.0) % 2.0 - 1.0
        return out

    def _obs(self, poses: np.ndarray) -> dict[str, np.ndarray]:
        """The Dict observation; ``poses`` are the current gripper poses (read once per step, not kept)."""
        fs = self.feature_set
        n = fs.dim
        obs = np.empty(n + ACTION_DIM, dtype=np.float32)
        # np.clip in float64, then cast (written as maximum/minimum: np.clip's dispatch costs ~5 us a call)
        np.minimum(np.maximum(self._features, fs.low), fs.high, out=obs[:n], casting="same_kind")
        np.minimum(np.maximum(self._normalised_poses(poses), -1.0), 1.0, out=obs[n:], casting="same_kind")
        out = {
            "observation": obs,
            "achieved_goal": obs[:n].copy(),
            "desired_goal": self._goal_obs.copy(),
        }
        if self.pixel_renderer is not None:
            if self._obs_mode == "pixels":
                del out["observation"]
            out["pixels"] = self._frame.copy()
        return out

    def _info(self, poses: np.ndarray, error: float, success: bool) -> dict[str, Any]:
        """SPEC section 6 info; ``error`` and ``success`` from :meth:`ShapeServoTask.outcome` (float32 obs)."""
        strain = self.scene.grasp_strain()
        return {
            "features": self._features.copy(),
            "shape_error": error,
            "contour": self._contour.copy(),
            "gripper_poses": poses,
            "velocity": self._velocity.copy(),
            "grasp_strain": strain,
            "grasp_slip": strain > self.gripper_config.slip_distance,
            "is_success": success,
            "failure": self._failure,
        }
