"""Perturbation families: validated, seeded robustness options of :class:`~shapeservo_gym.envs.ShapeServoEnv`.

``ShapeServoEnv(perturbations=PerturbationConfig(...))`` switches on any of four families (each a frozen
dataclass, None = off; ``perturbations=None``, the default, is the unperturbed env, bit for bit):

* :class:`UnknownObject` -- per episode, the object's spring stiffness (bending, stretch, joint springs), its
  mass, its spring damping, the table friction and the grasp's force limit are scaled by factors drawn
  log-uniformly in ``[1 / r, r]`` around the preset (``r`` the field, 1 = not drawn from a range, factor 1).
  Table friction is the viscous rate ``-ln(velocity_retention)``: a factor ``f`` makes the retention
  ``velocity_retention ** f``. The stiffness factor is capped where the springs would be too stiff for the
  substep (``presets.check_stability``, with the time-varying drift's peak included); the drawn factors are
  reported after the cap. The RigidBox has no springs (its stiffness and damping factors change nothing).
* :class:`TimeVaryingObject` -- within an episode, every spring stiffness drifts as
  ``k(t) = k_0 (1 + amplitude * sign * g(t))``: ``"ramp"``, ``g = min(t / ramp_time, 1)``; ``"sine"``,
  ``g = sin(2 pi t / period)`` with the period drawn uniformly in ``[period / 2, 3 period / 2]``; the sign is
  drawn (+-1). ``t`` is the episode time of the control step about to be taken (0 at the first step), so the
  reset-time start and goal see ``k_0``.
* :class:`CameraPerturbation` -- per-frame pixel jitter and dropped frames (as
  :class:`~shapeservo_gym.config.CameraNoiseConfig`; not together with the env's own ``camera_noise``), a
  static calibration error (the image is shifted by ``offset`` px and rotated by ``rotation`` rad about the
  image centre, each drawn uniformly in ``[-max, max]``) and a moving square occluding patch of side
  ``occlusion_size`` px painted over the object's mask before ``findContours`` (its centre sweeps the object's
  bounding box along a Lissajous path of drawn frequencies and phases). The goal is observed through the same
  miscalibrated camera (a real goal image is taken with the same camera) but without jitter, drops or
  occlusion; the gripper poses in the observation stay true (world) values. The calibration error and the
  occlusion need ``obs_mode="features"`` and the occlusion ``contour_source="image"``.
* :class:`ActuationPerturbation` -- the grippers execute the command of ``delay`` control periods ago (zero
  for the first ``delay`` steps), times a per-axis gain drawn uniformly in ``[1 - scale_error, 1 +
  scale_error]`` per episode, plus Gaussian velocity noise of std ``velocity_noise`` x the axis' limit each
  step; the result is clipped to the velocity limits (and then to the workspace). ``info["velocity"]`` is the
  velocity applied.

Seeding and draw order. Everything is drawn from the env's ``np_random``, so ``reset(seed=...)`` fixes it. The
object factors are drawn first at reset (the start and the goal are sampled on the perturbed object: a robot
does not know the object it is handed); the time-varying, camera and actuation parameters are drawn after the
goal, so with only those families on, starts and goals (their gripper poses and shapes) are those of the
unperturbed env for the same seed. A family that is off draws nothing.

Levels. :meth:`PerturbationConfig.level` gives one family at level 1 (mild) .. 3 (strong), and
:meth:`PerturbationConfig.from_levels` several (:data:`LEVELS` holds them):

================  ============================================================================================
family            levels 1 / 2 / 3
================  ============================================================================================
unknown_object    every range ``r`` = 1.25 / 1.5 / 2 (factors x0.8-x1.25 / x0.67-x1.5 / x0.5-x2)
time_varying      ``"ramp"`` over 10 s, amplitude 0.2 / 0.4 / 0.6
camera            jitter 0.3 / 0.5 / 1 px, drops 0.05 / 0.1 / 0.2, offset 2 / 4 / 8 px, rotation 0.005 / 0.01
                  / 0.02 rad, occlusion 0 / 30 / 60 px
actuation         delay 1 / 2 / 3 periods, noise 0.02 / 0.05 / 0.1 of the limit, gain error 0.05 / 0.1 / 0.2
================  ============================================================================================

``info["perturbation"]`` (reset info) holds the drawn values per family on; the step info holds only what
changes: ``stiffness_scale`` (time-varying) and ``occlusion_box`` (the patch, ``[u0, v0, u1, v1]`` px, or
None where it did not fall on the frame).

Example:
    >>> from shapeservo_gym.perturbations import PerturbationConfig
    >>> cfg = PerturbationConfig.from_levels(unknown_object=2, actuation=1)
    >>> cfg.actuation.delay, cfg.unknown_object.stiffness
    (1, 1.5)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from shapeservo_gym.config import CameraNoiseConfig, GripperConfig, SceneConfig, check_fields
from shapeservo_gym.presets import ObjectPreset, check_stability, make_preset, stability_numbers
from shapeservo_gym.validation import check_choice, check_int, check_real

__all__ = [
    "FAMILIES",
    "LEVELS",
    "ActuationPerturbation",
    "CameraPerturbation",
    "PerturbationConfig",
    "PerturbationState",
    "TimeVaryingObject",
    "UnknownObject",
    "perturbed_object",
]

#: Preset fields scaled by the stiffness and the damping factors, per object.
STIFFNESS_FIELDS: dict[str, tuple[str, ...]] = {
    "ElasticCable": ("bend_stiffness",),
    "PlasticFolder": ("bend_stiffness",),
    "NHBeam": ("stiff_stiffness", "soft_stiffness"),
    "ArticulatedWallet": ("hinge_stiffness",),
    "RigidBox": (),
    "LinearSponge": ("axial_stiffness", "diagonal_stiffness"),
}
DAMPING_FIELDS: dict[str, tuple[str, ...]] = {
    "ElasticCable": ("bend_damping",),
    "PlasticFolder": ("bend_damping",),
    "NHBeam": ("stiff_damping", "soft_damping"),
    "ArticulatedWallet": ("hinge_damping",),
    "RigidBox": (),
    "LinearSponge": ("axial_damping", "diagonal_damping"),
}


@dataclass(frozen=True)
class UnknownObject:
    """Per-episode object randomisation: each field a range ``r >= 1``, the factor log-uniform in ``[1/r, r]``."""

    stiffness: float = 1.0  #: every spring stiffness (bending, stretch, joint springs)
    mass: float = 1.0  #: the object's total mass
    damping: float = 1.0  #: every spring damping
    friction: float = 1.0  #: the table's viscous friction rate
    grasp_force: float = 1.0  #: the grasp's force (and torque) limit

    def __post_init__(self) -> None:
        check_fields(self, check_real, *(f.name for f in fields(self)), low=1.0)


@dataclass(frozen=True)
class TimeVaryingObject:
    """Spring stiffness drifting within an episode (a ramp or a slow sine) by ``amplitude`` (a fraction)."""

    amplitude: float = 0.2  #: peak relative change of the stiffness, in [0, 1)
    mode: str = "ramp"  #: ``"ramp"`` or ``"sine"``
    ramp_time: float = 10.0  #: duration of the ramp (s), then held
    period: float = 10.0  #: nominal sine period (s); drawn in [period/2, 3 period/2]

    def __post_init__(self) -> None:
        check_fields(self, check_real, "amplitude", low=0.0, high=1.0, high_open=True)
        object.__setattr__(self, "mode", check_choice(self.mode, "TimeVaryingObject.mode", ("ramp", "sine")))
        check_fields(self, check_real, "ramp_time", "period", low=0.0, low_open=True)


@dataclass(frozen=True)
class CameraPerturbation:
    """Camera imperfections: jitter, drops, a static calibration error and a moving occluding patch."""

    pixel_jitter: float = 0.0  #: std of image-plane jitter (px), as ``CameraNoiseConfig``
    drop_probability: float = 0.0  #: probability of a dropped frame, in [0, 1)
    offset: float = 0.0  #: max calibration offset per image axis (px)
    rotation: float = 0.0  #: max calibration rotation about the image centre (rad), <= pi/4
    occlusion_size: float = 0.0  #: side of the occluding square (px), 0 for none
    occlusion_speed: float = 1.0  #: nominal angular frequency of the patch's sweep (rad/s), drawn in [1/2, 3/2] x

    def __post_init__(self) -> None:
        check_fields(self, check_real, "pixel_jitter", "offset", "occlusion_size", low=0.0)
        check_fields(self, check_real, "drop_probability", low=0.0, high=1.0, high_open=True)
        check_fields(self, check_real, "rotation", low=0.0, high=math.pi / 4.0)
        check_fields(self, check_real, "occlusion_speed", low=0.0, low_open=True)

    @property
    def noise(self) -> CameraNoiseConfig:
        """The per-frame part, as a :class:`CameraNoiseConfig`."""
        return CameraNoiseConfig(pixel_jitter=self.pixel_jitter, drop_probability=self.drop_probability)

    @property
    def needs_features_mode(self) -> bool:
        """True when the calibration error or the occlusion is on (not rendered into the pixel observation)."""
        return self.offset > 0.0 or self.rotation > 0.0 or self.occlusion_size > 0.0


@dataclass(frozen=True)
class ActuationPerturbation:
    """Gripper actuation: a command delay, a per-episode gain error and per-step velocity noise."""

    delay: int = 0  #: control periods between a command and its execution, 0..10
    velocity_noise: float = 0.0  #: std of the added velocity noise, a fraction of each axis' limit
    scale_error: float = 0.0  #: max per-axis gain error, in [0, 1)

    def __post_init__(self) -> None:
        check_fields(self, check_int, "delay", low=0, high=10)
        check_fields(self, check_real, "velocity_noise", low=0.0)
        check_fields(self, check_real, "scale_error", low=0.0, high=1.0, high_open=True)


_FAMILY_TYPES: dict[str, type] = {
    "unknown_object": UnknownObject,
    "time_varying": TimeVaryingObject,
    "camera": CameraPerturbation,
    "actuation": ActuationPerturbation,
}
#: The family names, the fields of :class:`PerturbationConfig`.
FAMILIES: tuple[str, ...] = tuple(_FAMILY_TYPES)


def _object_level(r: float) -> UnknownObject:
    return UnknownObject(stiffness=r, mass=r, damping=r, friction=r, grasp_force=r)


#: The named levels 1..3 of each family (see the module docstring).
LEVELS: dict[str, tuple[Any, ...]] = {
    "unknown_object": (_object_level(1.25), _object_level(1.5), _object_level(2.0)),
    "time_varying": tuple(TimeVaryingObject(amplitude=a) for a in (0.2, 0.4, 0.6)),
    "camera": (
        CameraPerturbation(pixel_jitter=0.3, drop_probability=0.05, offset=2.0, rotation=0.005),
        CameraPerturbation(pixel_jitter=0.5, drop_probability=0.1, offset=4.0, rotation=0.01, occlusion_size=30.0),
        CameraPerturbation(pixel_jitter=1.0, drop_probability=0.2, offset=8.0, rotation=0.02, occlusion_size=60.0),
    ),
    "actuation": (
        ActuationPerturbation(delay=1, velocity_noise=0.02, scale_error=0.05),
        ActuationPerturbation(delay=2, velocity_noise=0.05, scale_error=0.1),
        ActuationPerturbation(delay=3, velocity_noise=0.1, scale_error=0.2),
    ),
}


@dataclass(frozen=True)
class PerturbationConfig:
    """Which perturbation families are on (None = off) and how strong; see the module docstring."""

    unknown_object: UnknownObject | None = None
    time_varying: TimeVaryingObject | None = None
    camera: CameraPerturbation | None = None
    actuation: ActuationPerturbation | None = None

    def __post_init__(self) -> None:
        for name, kind in _FAMILY_TYPES.items():
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise TypeError(
                    f"PerturbationConfig.{name} must be a {kind.__name__} or None, got {type(value).__name__}"
                )

    @classmethod
    def level(cls, family: str, level: int) -> PerturbationConfig:
        """The config with one ``family`` (a name in :data:`FAMILIES`) at ``level`` 1..3, the others off."""
        return cls.from_levels(**{check_choice(family, "family", FAMILIES): level})

    @classmethod
    def from_levels(cls, **levels: int) -> PerturbationConfig:
        """The config with each named family at its level 1..3 (0 or None: off), e.g. ``from_levels(camera=2)``."""
        unknown = sorted(set(levels) - set(FAMILIES))
        if unknown:
            raise TypeError(f"unknown perturbation family(ies) {unknown}; known: {list(FAMILIES)}")
        out = {}
        for name, value in levels.items():
            if value is not None and check_int(value, f"level of {name}", low=0, high=3) > 0:
                out[name] = LEVELS[name][value - 1]
        return cls(**out)

    @property
    def enabled(self) -> bool:
        """True when any family is on."""
        return any(getattr(self, name) is not None for name in FAMILIES)


def _log_uniform(rng: np.random.Generator, r: float) -> float:
    return float(math.exp(math.log(r) * rng.uniform(-1.0, 1.0)))


def perturbed_object(
    name: str,
    overrides: dict[str, Any],
    family: UnknownObject,
    drift_peak: float,
    scene_config: SceneConfig,
    gripper_config: GripperConfig,
    rng: np.random.Generator,
) -> tuple[ObjectPreset, SceneConfig, GripperConfig, dict[str, float]]:
    """Draw the object factors; return the perturbed preset and configs and the drawn factors.

    The preset is ``make_preset(name, **overrides)`` with its stiffness, damping and mass fields scaled (the
    stiffness capped for stability with the peak drift ``drift_peak`` >= 1 included).
    """
    draws = {f.name: _log_uniform(rng, getattr(family, f.name)) for f in fields(family)}
    nominal = make_preset(name, **overrides)
    scaled = dict(overrides)
    for key in DAMPING_FIELDS[name]:
        scaled[key] = getattr(nominal, key) * draws["damping"]
    scaled["mass"] = nominal.mass * draws["mass"]
    # the stability number of every spring scales as sqrt(k / m): cap the stiffness factor where it exceeds 1
    trial = make_preset(name, **scaled)
    numbers = stability_numbers(trial, scene_config.substep_dt) if STIFFNESS_FIELDS[name] else []
    c = max((n for _, _, n in numbers), default=0.0)
    if c > 0.0:
        draws["stiffness"] = min(draws["stiffness"], 0.98 / (c * c * drift_peak))
    for key in STIFFNESS_FIELDS[name]:
        scaled[key] = getattr(nominal, key) * draws["stiffness"]
    preset = make_preset(name, **scaled)
    check_stability(preset, scene_config.substep_dt)
    retention = scene_config.velocity_retention ** draws["friction"]
    scene = replace(scene_config, velocity_retention=retention)
    gripper = replace(gripper_config, grasp_max_force=gripper_config.grasp_max_force * draws["grasp_force"])
    return preset, scene, gripper, draws


class PerturbationState:
    """The drawn per-episode parameters of the families after the goal, and their per-step runtime state."""

    def __init__(self, config: PerturbationConfig, rng: np.random.Generator, limits: np.ndarray) -> None:
        self.config = config
        self.info: dict[str, Any] = {}
        self.drift_sign = 1.0
        self.drift_period = 0.0
        tv = config.time_varying
        if tv is not None:
            self.drift_sign = 1.0 if rng.random() < 0.5 else -1.0
            if tv.mode == "sine":
                self.drift_period = float(tv.period * rng.uniform(0.5, 1.5))
            self.info["time_varying"] = {"sign": self.drift_sign, "mode": tv.mode, "period": self.drift_period}
        cam = config.camera
        self.calibration: np.ndarray | None = None
        self.occlusion: tuple[float, np.ndarray, np.ndarray] | None = None
        if cam is not None:
            offset = rng.uniform(-1.0, 1.0, size=2) * cam.offset
            angle = float(rng.uniform(-1.0, 1.0) * cam.rotation)
            omega = cam.occlusion_speed * rng.uniform(0.5, 1.5, size=2)
            phase = rng.uniform(0.0, 2.0 * math.pi, size=2)
            if cam.offset > 0.0 or cam.rotation > 0.0:
                self.calibration = np.array([offset[0], offset[1], angle])
            if cam.occlusion_size > 0.0:
                self.occlusion = (cam.occlusion_size, omega, phase)
            self.info["camera"] = {"offset_px": offset, "rotation": angle, "occlusion_omega": omega,
                                   "occlusion_phase": phase}  # fmt: skip
        act = config.actuation
        self.limits = limits
        self.gain: np.ndarray | None = None
        self.queue: list[np.ndarray] = []
        if act is not None:
            self.gain = 1.0 + rng.uniform(-1.0, 1.0, size=6) * act.scale_error
            self.queue = [np.zeros(6) for _ in range(act.delay)]
            self.info["actuation"] = {"delay": act.delay, "gain": self.gain.copy()}

    def stiffness_scale(self, t: float) -> float:
        """The time-varying stiffness factor at episode time ``t`` (s)."""
        tv = self.config.time_varying
        g = min(t / tv.ramp_time, 1.0) if tv.mode == "ramp" else math.sin(2.0 * math.pi * t / self.drift_period)
        return 1.0 + tv.amplitude * self.drift_sign * g

    def actuate(self, velocity: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The velocity the grippers execute for the command ``velocity`` (delay, gain, noise, clipped)."""
        act = self.config.actuation
        if act.delay:
            self.queue.append(velocity)
            velocity = self.queue.pop(0)
        out = velocity * self.gain
        if act.velocity_noise > 0.0:
            out = out + rng.normal(0.0, act.velocity_noise, size=6) * self.limits
        return np.clip(out, -self.limits, self.limits)

    def get_state(self, step0: int) -> dict[str, Any]:
        """The runtime state: the delay queue and ``step0``, the scene's step count at the episode's start."""
        return {"queue": [v.copy() for v in self.queue], "step0": step0}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state`."""
        self.queue = [np.array(v) for v in state["queue"]]
