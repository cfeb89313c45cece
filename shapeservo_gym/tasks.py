"""Goal sampling, success and the vectorised reward (SPEC section 7).

A goal is reachable by construction: target gripper poses are drawn around the current configuration,
a *copy* of the scene is driven there along a straight line in pose space at a constant, feasible
velocity, left to settle, and the settled contour and its features become the goal. Candidates that
strain the grasp, hit the workspace clamp, fail physically, leave the view or lie too close to the
start are rejected and redrawn with a smaller displacement. So are goals that the camera cannot pin
down: a (nearly) mirror-symmetric shape makes the paper's log-Hu features of pixel noise (phi_3..phi_7
vanish), so a candidate whose feature noise floor under sub-pixel shifts exceeds ``max_noise_floor``
is rejected too. All randomness comes from the ``rng``
handed in (the env's ``self.np_random``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from shapeservo_gym.config import check_fields
from shapeservo_gym.sim import Scene
from shapeservo_gym.validation import check_choice, check_int, check_real

#: Reward variants accepted by :func:`compute_reward`.
REWARD_TYPES = ("dense", "sparse")


@dataclass(frozen=True)
class GoalConfig:
    """How goals (and randomised starts) are drawn.

    Per gripper, the displacement is uniform in ``[-max_translation, max_translation]`` (m) per axis and
    ``[-max_rotation, max_rotation]`` (rad); for a rigid object both grippers follow one common SE(2)
    motion of the object about its centre. ``speed_fraction`` of the velocity limits is used to drive a
    copy of the scene there, then it is left at rest (zero velocity) for at least ``settle_steps``
    control steps and until the object is at rest: every body slower than ``rest_speed`` for
    ``rest_steps`` consecutive steps, or ``max_settle_steps`` in all (:func:`settle`); v0's fixed 15
    steps left goals that crept on (``docs/design_notes.md``).

    The two feature-space thresholds are in the units of a feature set, so by default (None) they are the
    env's feature set's (:mod:`shapeservo_gym.feature_sets`): ``min_feature_distance`` is then
    ``min_distance_factor`` times the feature set's ``min_feature_distance``, ``max_noise_floor`` its
    ``max_noise_floor`` (for the paper's moments 0.08 and 0.01, as in v0 and v1). :meth:`for_feature_set`
    fills them in; the env does so for its own feature set (``env.goal_config`` shows the values used), and
    :func:`sample_goal`, called on its own, for the default one (``"moments"``). A number given is used as is.
    """

    max_translation: float = 0.06  #: per-axis gripper displacement bound (m)
    max_rotation: float = math.radians(20.0)  #: gripper rotation bound (rad)
    speed_fraction: float = 0.8  #: fraction of the velocity limits used while driving (-)
    settle_steps: int = 15  #: least control steps at rest after the drive
    rest_speed: float = 2e-4  #: the object is at rest once every body is slower than this (m/s) ...
    rest_steps: int = 10  #: ... for this many consecutive control steps
    max_settle_steps: int = 400  #: most control steps at rest after the drive (then taken as it is)
    #: a goal must be at least this far from the start in feature space (None: the feature set's, see above)
    min_feature_distance: float | None = None
    #: a goal's feature noise floor (sub-pixel shifts) must stay below this (None: the feature set's)
    max_noise_floor: float | None = None
    max_tries: int = 12  #: candidates before giving up (each retry shrinks the displacement by 0.85)
    #: multiplies the feature set's ``min_feature_distance`` when ``min_feature_distance`` is None (> 0)
    min_distance_factor: float = 1.0

    def __post_init__(self) -> None:
        positive = {"low": 0.0, "low_open": True}
        check_fields(self, check_real, "max_translation", "max_rotation", "rest_speed", **positive)
        check_fields(self, check_real, "min_distance_factor", **positive)
        if self.max_noise_floor is not None:
            check_fields(self, check_real, "max_noise_floor", **positive)
        check_fields(self, check_real, "speed_fraction", high=1.0, **positive)
        if self.min_feature_distance is not None:
            check_fields(self, check_real, "min_feature_distance", low=0.0)
        check_fields(self, check_int, "settle_steps", "rest_steps", "max_settle_steps", "max_tries", low=1)
        if self.max_settle_steps < self.settle_steps:
            raise ValueError(
                f"GoalConfig.max_settle_steps ({self.max_settle_steps}) must be >= settle_steps ({self.settle_steps})"
            )

    def for_feature_set(self, feature_set: Any = None) -> GoalConfig:
        """This config with the thresholds left None filled in from ``feature_set`` (None: the default set's).

        ``feature_set`` is a :class:`~shapeservo_gym.feature_sets.FeatureSet` (anything with
        ``min_feature_distance`` and ``max_noise_floor``). Returns ``self`` when nothing is left to fill in.
        """
        if self.min_feature_distance is not None and self.max_noise_floor is not None:
            return self
        if feature_set is None:
            from shapeservo_gym.feature_sets import DEFAULT_FEATURE_SET, make_feature_set

            feature_set = make_feature_set(DEFAULT_FEATURE_SET)
        distance = self.min_feature_distance
        if distance is None:
            distance = self.min_distance_factor * float(feature_set.min_feature_distance)
        floor = self.max_noise_floor if self.max_noise_floor is not None else float(feature_set.max_noise_floor)
        return replace(self, min_feature_distance=distance, max_noise_floor=floor)


#: Named task difficulties for ``ShapeServoEnv(goal_difficulty=...)``.
GOAL_DIFFICULTIES: dict[str, GoalConfig] = {
    "default": GoalConfig(),
    # min_distance_factor 1.875: 0.15 for the paper's moments (0.08 x 1.875, exactly), as in v0 and v1
    "hard": GoalConfig(max_translation=0.10, max_rotation=math.radians(35.0), min_distance_factor=1.875),
}


@dataclass(frozen=True)
class Goal:
    """A settled target: gripper poses (2, 3) SI, the contour (N, 2) px and its features (dim,).

    ``outline`` is the settled object's exact outline polygon (M, 2), world m (what the goal image of
    ``obs_mode="pixels"`` is rendered from), or None where it is not known.
    """

    gripper_poses: np.ndarray
    contour: np.ndarray
    features: np.ndarray
    outline: np.ndarray | None = None


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def sample_displacement(
    rng: np.random.Generator, poses: np.ndarray, config: GoalConfig, rigid: bool, scale: float = 1.0
) -> np.ndarray:
    """Draw target gripper poses (2, 3) around ``poses``.

    Deformable objects: independent per-gripper offsets. Rigid objects: one SE(2) motion of the segment
    between the grippers (rotation ``dtheta`` about its midpoint, then a translation), which is the only
    motion a rigid grasp of both ends allows.
    """
    t, r = config.max_translation * scale, config.max_rotation * scale
    if not rigid:
        offsets = rng.uniform(-1.0, 1.0, size=(2, 3)) * np.array([t, t, r])
        return poses + offsets
    dx, dy, dth = rng.uniform(-1.0, 1.0, size=3) * np.array([t, t, r])
    centre = poses[:, :2].mean(axis=0)
    c, s = math.cos(dth), math.sin(dth)
    rot = np.array([[c, -s], [s, c]])
    xy = (poses[:, :2] - centre) @ rot.T + centre + np.array([dx, dy])
    return np.column_stack([xy, poses[:, 2] + dth])


#: Weight of an angle against a distance when projecting poses onto the closure constraints (m/rad).
ANGLE_SCALE = 0.1


def project_to_closure(scene: Scene, poses: np.ndarray, iterations: int = 10) -> np.ndarray:
    """The gripper poses nearest to ``poses`` (2, 3) that satisfy the object's loop closure.

    Objects with few internal degrees of freedom (the box, the wallet) constrain the two grasps
    (:class:`~shapeservo_gym.sim.objects.GraspClosure`); Gauss-Newton steps of minimum weighted norm (angles weighted by
    :data:`ANGLE_SCALE` m/rad; central-difference Jacobian) bring the residual below 1e-12 m.
    Unconstrained objects are returned unchanged.
    """
    x = np.asarray(poses, dtype=np.float64).reshape(6).copy()
    closure = scene.object.closure()
    if closure is None:
        return x.reshape(2, 3)
    r = closure.residual(x.reshape(2, 3))
    w_inv = np.array([1.0, 1.0, ANGLE_SCALE**-2] * 2)
    for _ in range(iterations):
        if np.max(np.abs(r)) < 1e-12:
            break
        jac = closure.jacobian(x)  # (r, 6), central differences
        jw = jac * w_inv
        x -= jw.T @ np.linalg.solve(jw @ jac.T + 1e-12 * np.eye(r.size), r)
        r = closure.residual(x.reshape(2, 3))
    return x.reshape(2, 3)


def drive_to(scene: Scene, targets: np.ndarray, limits: np.ndarray, config: GoalConfig) -> bool:
    """Drive ``scene`` in place to gripper ``targets`` (2, 3) along a straight line in pose space, then settle.

    For objects with loop-closure constraints every waypoint (the target included) is projected onto
    them (:func:`project_to_closure`), so the grasps are not strained on the way. Returns False when the
    motion was cut by the workspace clamp, needed more than the velocity limits, made a grasp slip or
    failed physically.
    """
    start = scene.gripper_poses()
    delta = targets - start
    dt = scene.control_dt
    steps = max(1, math.ceil(float(np.max(np.abs(delta.reshape(6)) / (config.speed_fraction * limits))) / dt))
    waypoints = [project_to_closure(scene, start + delta * (k / steps)) for k in range(steps + 1)]
    velocities = np.diff(np.array(waypoints).reshape(steps + 1, 6), axis=0) / dt
    if np.any(np.abs(velocities) > limits):
        return False
    for velocity in velocities:
        scene.step(velocity)
        if scene.failure is not None or np.any(scene.grasp_slipping()):
            return False
        if not np.array_equal(scene.applied_velocity, velocity):  # the clamp zeroed a component
            return False
    settle(scene, config)
    return scene.failure is None and not np.any(scene.grasp_slipping())


def settle(scene: Scene, config: GoalConfig) -> int:
    """Hold the grippers still until the object is at rest; return the control steps taken.

    At least ``settle_steps``; then until every body has been slower than ``rest_speed`` (m/s) for
    ``rest_steps`` consecutive steps, at most ``max_settle_steps`` in all (or a physics failure).
    """
    zero = np.zeros(6)
    calm = 0
    for k in range(1, config.max_settle_steps + 1):
        scene.step(zero)
        if scene.failure is not None:
            return k
        calm = calm + 1 if scene.object_speed() < config.rest_speed else 0
        if k >= config.settle_steps and calm >= config.rest_steps:
            return k
    return config.max_settle_steps


def sample_goal(
    scene: Scene,
    rng: np.random.Generator,
    config: GoalConfig,
    limits: np.ndarray,
    observe: Callable[[Scene], tuple[np.ndarray, np.ndarray] | None],
    rigid: bool,
    start_features: np.ndarray | None = None,
    noise_floor: Callable[[Scene], float] | None = None,
) -> tuple[Goal, Scene]:
    """Draw a reachable goal from ``scene`` (which is left untouched).

    ``observe(scene)`` returns ``(contour, features)`` or None when the object is not fully in view;
    ``noise_floor(scene)``, if given, the feature noise floor of the settled candidate.
    Thresholds of ``config`` left None are those of the default feature set (:meth:`GoalConfig.for_feature_set`).
    Returns the goal and the settled scene copy that produced it. When no candidate out of
    ``config.max_tries`` passes every test, the physically valid candidate (in view, not clamped, not
    slipping) with the best margins is returned (the distance and noise tests are soft); only when no
    candidate is physically valid does it raise ``RuntimeError``.
    """
    config = config.for_feature_set()
    poses = scene.gripper_poses()
    scale = 1.0
    fallback: tuple[float, Goal, Scene] | None = None
    for _ in range(config.max_tries):
        used, scale = scale, scale * 0.85
        targets = sample_displacement(rng, poses, config, rigid, used)
        candidate = scene.copy()
        if not drive_to(candidate, targets, limits, config):
            continue
        observed = observe(candidate)
        if observed is None:
            continue
        contour, features = observed
        goal = Goal(
            gripper_poses=candidate.gripper_poses(), contour=contour, features=features, outline=candidate.outline()
        )
        distance = np.inf if start_features is None else float(np.linalg.norm(features - start_features))
        floor = 0.0 if noise_floor is None else noise_floor(candidate)
        too_close = config.min_feature_distance * used
        if distance >= too_close and floor <= config.max_noise_floor:
            return goal, candidate
        # margin: how far the worse of the two soft tests is from passing (1 = passes)
        margin = min(distance / max(too_close, 1e-12), config.max_noise_floor / max(floor, 1e-12))
        if fallback is None or margin > fallback[0]:
            fallback = (margin, goal, candidate)
    if fallback is None:
        raise RuntimeError(f"no physically valid goal after {config.max_tries} candidates")
    return fallback[1], fallback[2]


def shape_error(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """``||e1|| = ||s - s_d||`` along the last axis (vectorised, computed in float64)."""
    diff = np.asarray(achieved, dtype=np.float64) - np.asarray(desired, dtype=np.float64)
    return np.linalg.norm(diff, axis=-1)


def is_success(achieved: np.ndarray, desired: np.ndarray, tolerance: float) -> np.ndarray:
    """``||s - s_d|| <= tolerance`` along the last axis."""
    return shape_error(achieved, desired) <= tolerance


def compute_reward(achieved: np.ndarray, desired: np.ndarray, reward_type: str, tolerance: float) -> np.ndarray | float:
    """Dense: ``-||s - s_d||``; sparse: ``0`` on success else ``-1`` (HER convention). Vectorised.

    Batches give float32 arrays; a single pair gives a Python float of the same float32 value.

    Raises:
        TypeError: ``reward_type`` is not a str.
        ValueError: ``reward_type`` is not one of :data:`REWARD_TYPES`.
    """
    if check_choice(reward_type, "reward_type", REWARD_TYPES) == "dense":
        reward = -shape_error(achieved, desired)
    else:
        reward = -(~is_success(achieved, desired, tolerance)).astype(np.float64)
    return reward.astype(np.float32) if np.ndim(reward) else float(np.float32(reward))
