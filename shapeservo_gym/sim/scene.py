"""The physics scene: one object, two kinematic grippers, fixed substeps, health check and snapshots.

A :class:`Scene` owns a fresh ``pymunk.Space`` (top view: no gravity; table friction is viscous damping,
``space.damping = velocity_retention``, the fraction of velocity a body keeps per second). The object is
built from its preset (:mod:`shapeservo_gym.sim.objects`); each of the two **kinematic** grippers sits on a
grasp point and holds the object through a ``PivotJoint`` there (force capped at ``grasp_max_force``, N) and
a ``GearJoint`` (torque capped at ``grasp_max_force * grasp_span``, N m), so an impossible motion (pulling an
inextensible object apart, twisting the box) makes the grasp strain instead of exploding. The object's own
joints are uncapped, hence stronger than the grasp (why not two force-capped pivots: ``docs/design_notes.md``).
Strain is reported as the larger error of two virtual anchors ``grasp_span`` apart (m); the grasp counts as
slipping above ``slip_distance``. A saturated grasp keeps its error while the motion stays impossible and
pulls the object back (with at most ``grasp_max_force``) once it is possible again, so strain returns to
zero when the grippers return; nothing is ever re-anchored. Within the limits the grasp is rigid.

Stepping. ``step(v)`` with ``v = [vx1, vy1, w1, vx2, vy2, w2]`` (m/s, rad/s) runs ``substeps`` Pymunk steps
of ``substep_dt``. The grippers move only by velocity (never by assigning a position); a velocity component
that would take a gripper out of the workspace ``[m, W - m] x [m, H - m]`` during the control period
(predicted ``x + v dt_control``) is zeroed for that period. A kinematic body's velocity is never changed by
the solver, so it is set once per control period (the same as setting it before every substep).

Health check. After each control step all bodies are read in one batched call; a non-finite value, a speed
above ``max_speed`` or an angular speed above ``max_angular_speed`` sets ``failure = "physics"``, restores
the last good bodies (and zeroes the solver caches) so every accessor stays finite, and turns later
``step`` calls into no-ops.

Snapshots. Pymunk keeps hidden solver state between steps: the accumulated impulse ``jAcc`` of each hard
constraint (pivots, slide joints), used to warm-start the next step. A copy that lacks it diverges (by
centimetres after a few seconds of bang-bang motion). :meth:`Scene.get_state` therefore stores, next to
every body's position, angle, velocity and angular velocity, these impulses, read from the constraint
structs at offsets that are verified against Pymunk's public getters on first use (:func:`solver_cache_layout`).
With them, ``set_state`` / ``copy`` replay a rollout **bit for bit**. Every space is stepped once while
empty, so the previous-step length used by warm starting is always ``substep_dt``. There are no contacts
(no shapes), hence no contact caches.

Pymunk's private API (the direct Chipmunk step, batched body I/O, the impulses) is used only through
:mod:`shapeservo_gym.sim.pymunk_fast`; with its public fallback (``SHAPESERVO_PYMUNK_FALLBACK=1``, or a
Pymunk without those internals) stepping is unchanged bit for bit but the impulses cannot be snapshotted:
:attr:`Scene.exact_replay` is then False and ``set_state`` / ``copy`` replay only approximately.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pymunk

from shapeservo_gym.config import CameraConfig, GripperConfig, SceneConfig
from shapeservo_gym.presets import ObjectPreset, check_stability
from shapeservo_gym.sim import pymunk_fast
from shapeservo_gym.sim.objects import ObjectHandle, build_object
from shapeservo_gym.sim.pymunk_fast import solver_cache_layout
from shapeservo_gym.validation import check_real, real_array

__all__ = ["STATE_KEYS", "Scene", "solver_cache_layout"]

# One record per body (pymunk_fast.RECORD_FIELDS): [angle, x, y, vx, vy, w].
_A, _X, _Y, _VX, _VY, _W = pymunk_fast.A, pymunk_fast.X, pymunk_fast.Y, pymunk_fast.VX, pymunk_fast.VY, pymunk_fast.W

#: Keys of :meth:`Scene.get_state`.
STATE_KEYS = (
    "positions",
    "angles",
    "velocities",
    "angular_velocities",
    "impulses",
    "steps",
    "time",
    "failure",
    "applied_velocity",
)


def _clamped(v: float, x: float, low: float, high: float, dt: float) -> float:
    """``v``, or 0 when moving at ``v`` for ``dt`` from ``x`` would leave ``[low, high]`` (the workspace clamp)."""
    return 0.0 if (v < 0.0 and x + v * dt < low) or (v > 0.0 and x + v * dt > high) else v


def _as_pose(pose: Any, camera: CameraConfig) -> tuple[float, float, float]:
    if pose is None:
        return (camera.width_m / 2.0, camera.height_m / 2.0, 0.0)
    x, y, theta = real_array(pose, "pose", shape=(3,)).tolist()
    return (x, y, theta)


class Scene:
    """One object held by two kinematic grippers in a fresh Pymunk space (SI units).

    Args:
        preset: the object (:mod:`shapeservo_gym.presets`); rejected by
            :func:`~shapeservo_gym.presets.check_stability` when its springs are too stiff for the substep.
        scene_config, gripper_config, camera_config: see :mod:`shapeservo_gym.config`.
        pose: ``(x, y, theta)`` (m, m, rad) of the object's tip-to-tip chord midpoint and direction;
            default the centre of the camera view, horizontal.

    Bodies are ordered: the object's bodies along its length, then gripper 1, gripper 2. Gripper ``i``
    starts on grasp point ``i`` with the angle of the body it holds.

    """

    def __init__(
        self,
        preset: ObjectPreset,
        scene_config: SceneConfig | None = None,
        gripper_config: GripperConfig | None = None,
        camera_config: CameraConfig | None = None,
        pose: Any = None,
    ) -> None:
        self.preset = preset
        self.scene_config = scene_config if scene_config is not None else SceneConfig()
        self.gripper_config = gripper_config if gripper_config is not None else GripperConfig()
        self.camera_config = camera_config if camera_config is not None else CameraConfig()
        for name, value, kind in (
            ("preset", self.preset, ObjectPreset),
            ("scene_config", self.scene_config, SceneConfig),
            ("gripper_config", self.gripper_config, GripperConfig),
            ("camera_config", self.camera_config, CameraConfig),
        ):
            if not isinstance(value, kind):
                raise TypeError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
        self.pose = _as_pose(pose, self.camera_config)
        check_stability(preset, self.scene_config.substep_dt)

        cfg = self.scene_config
        self._dt = float(cfg.substep_dt)
        self._substeps = int(cfg.substeps)
        self.space = space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = float(cfg.velocity_retention)
        space.iterations = int(cfg.iterations)
        space.step(self._dt)  # empty: makes the warm-start step ratio dt/prev_dt equal 1 from the start

        self.object: ObjectHandle = build_object(space, preset, self.pose)
        self.grippers = self._add_grippers()
        self._bodies = [*self.object.bodies, *self.grippers]
        self._n_object = self.object.body_count

        # Stepping, body records and the solver caches to snapshot (every hard constraint, in space order).
        self._io = pymunk_fast.bind(space, self._bodies, space.constraints)
        self._n_impulses = self._io.n_impulses

        margin = cfg.workspace_margin
        self._low_xy = (float(margin), float(margin))
        self._high_xy = (float(self.camera_config.width_m - margin), float(self.camera_config.height_m - margin))
        self._control_dt = float(cfg.control_dt)
        self._max_speed_sq = float(cfg.max_speed) ** 2
        self._max_w = float(cfg.max_angular_speed)

        self._records = self._io.read_bodies()

        self.failure: str | None = None
        self._steps = 0
        self._applied = np.zeros(6)
        self._stiffness_scale = 1.0
        self._springs: list[tuple[Any, float]] | None = None  # (spring, nominal stiffness), found on first use

    # ------------------------------------------------------------------ construction
    def _add_grippers(self) -> tuple[pymunk.Body, pymunk.Body]:
        n_obj = self.object.body_count
        force = float(self.gripper_config.grasp_max_force)
        grippers = []
        grasps: list[pymunk.Constraint] = []
        self._grasp_geometry: list[tuple[int, int, tuple[float, float], tuple[float, float]]] = []
        for i, end in enumerate(self.object.ends):
            body = self.object.bodies[end.body_index]
            gripper = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            gripper.angle = body.angle
            gripper.position = body.local_to_world(end.point)
            grippers.append(gripper)
            pivot = pymunk.PivotJoint(gripper, body, (0.0, 0.0), end.point)
            pivot.max_force = force
            # GearJoint keeps b.angle * ratio - a.angle == phase; the gripper starts at the body's angle.
            gear = pymunk.GearJoint(gripper, body, body.angle - gripper.angle, 1.0)
            gear.max_force = force * self.object.preset.grasp_span  # a torque (N m)
            grasps += [pivot, gear]
            a0, a1 = end.anchors
            half_span = (0.5 * (a1[0] - a0[0]), 0.5 * (a1[1] - a0[1]))
            self._grasp_geometry.append((n_obj + i, end.body_index, end.point, half_span))
        self.space.add(*grippers)
        self.space.add(*grasps)
        return grippers[0], grippers[1]

    # ------------------------------------------------------------------ stepping
    @property
    def control_dt(self) -> float:
        """Control period ``substep_dt * substeps`` (s)."""
        return self.scene_config.control_dt

    @property
    def time(self) -> float:
        """Simulated time since construction, ``steps * control_dt`` (s)."""
        return self._steps * self.control_dt

    @property
    def steps(self) -> int:
        """Number of control steps taken (no-op steps after a failure excluded)."""
        return self._steps

    @property
    def applied_velocity(self) -> np.ndarray:
        """The velocity (6,) actually applied in the last step, after the workspace clamp (SI)."""
        return self._applied.copy()

    @property
    def exact_replay(self) -> bool:
        """True when snapshots include the solver's warm-start impulses (bit-exact replay).

        False on :mod:`~shapeservo_gym.sim.pymunk_fast`'s public fallback: ``impulses`` is then empty and a
        restored snapshot replays only approximately.
        """
        return self._io.exact

    def step(self, velocity: Any) -> None:
        """Advance one control period with gripper velocities ``[vx1, vy1, w1, vx2, vy2, w2]`` (m/s, rad/s).

        A no-op (``applied_velocity`` zero) once :attr:`failure` is set.

        Raises:
            TypeError: ``velocity`` does not hold real numbers (before anything is applied).
            ValueError: ``velocity`` is not a finite (6,) array (before anything is applied).
        """
        v = real_array(velocity, "velocity", shape=(6,))
        if self.failure is not None:
            self._applied = np.zeros(6)
            return
        # Plain floats from here: a control period's bookkeeping on six numbers costs more in NumPy calls than
        # in arithmetic (the same IEEE operations, so the same bits as the array form).
        vx1, vy1, w1, vx2, vy2, w2 = v.tolist()
        records = self._records
        n, dt = self._n_object, self._control_dt
        (x1, y1), (x2, y2) = records[n:, _X : _Y + 1].tolist()
        (lx, ly), (hx, hy) = self._low_xy, self._high_xy
        # workspace clamp: zero a component that would leave [low, high] during this control period
        vx1, vx2 = _clamped(vx1, x1, lx, hx, dt), _clamped(vx2, x2, lx, hx, dt)
        vy1, vy2 = _clamped(vy1, y1, ly, hy, dt), _clamped(vy2, y2, ly, hy, dt)
        applied = np.array([vx1, vy1, w1, vx2, vy2, w2])
        self._applied = applied

        # A kinematic gripper keeps its velocity (the solver never changes it), and the records hold it: set
        # it only when it changes, compared bit for bit (Pymunk's setter only assigns it).
        if applied[0:3].tobytes() != records[n, _VX : _W + 1].tobytes():
            g1 = self.grippers[0]
            g1.velocity = (vx1, vy1)
            g1.angular_velocity = w1
        if applied[3:6].tobytes() != records[n + 1, _VX : _W + 1].tobytes():
            g2 = self.grippers[1]
            g2.velocity = (vx2, vy2)
            g2.angular_velocity = w2
        io = self._io
        io.step(self._dt, self._substeps)

        new = io.read_bodies()
        if self._healthy(new):
            self._records = new
            self._steps += 1
        else:
            self.failure = "physics"
            self._applied = np.zeros(6)
            io.write_bodies(self._records)
            io.write_impulses(None)

    def _healthy(self, records: np.ndarray) -> bool:
        """All finite, every speed ``sqrt(vx^2 + vy^2) <= max_speed`` and every ``|w| <= max_angular_speed``.

        One reduction for the common case: the column maxima of ``|records|`` (NaN and inf propagate) bound
        every body's speed by ``sqrt(max|vx|^2 + max|vy|^2)``; only when that bound exceeds the limit are the
        bodies' speeds computed one by one (rounding is monotone, so the bound never admits a faster body).
        """
        peaks = np.abs(records).max(axis=0).tolist()
        if not all(map(math.isfinite, peaks)) or peaks[_W] > self._max_w:
            return False
        if peaks[_VX] * peaks[_VX] + peaks[_VY] * peaks[_VY] <= self._max_speed_sq:
            return True
        return bool((records[:, _VX] ** 2 + records[:, _VY] ** 2).max() <= self._max_speed_sq)

    @property
    def stiffness_scale(self) -> float:
        """The factor on every spring's stiffness (1 as built; :meth:`set_stiffness_scale`)."""
        return self._stiffness_scale

    def set_stiffness_scale(self, scale: float) -> None:
        """Scale every spring of the object (``DampedSpring``, ``DampedRotarySpring``) to ``scale`` x its built
        stiffness (the time-varying perturbation; takes effect from the next step). No stability check: keep
        ``scale`` within what :func:`~shapeservo_gym.presets.check_stability` allows.

        Raises:
            TypeError, ValueError: ``scale`` is not a finite real > 0.
        """
        scale = check_real(scale, "scale", low=0.0, low_open=True)
        if self._springs is None:
            kinds = (pymunk.DampedSpring, pymunk.DampedRotarySpring)
            self._springs = [(c, float(c.stiffness)) for c in self.space.constraints if isinstance(c, kinds)]
        for spring, k in self._springs:
            spring.stiffness = k * scale
        self._stiffness_scale = scale

    # ------------------------------------------------------------------ observation
    def gripper_poses(self) -> np.ndarray:
        """``[[x1, y1, theta1], [x2, y2, theta2]]`` (m, rad), (2, 3)."""
        return self._records[self._n_object :][:, [_X, _Y, _A]].copy()

    def object_speed(self) -> float:
        """The largest linear speed of the object's bodies after the last step (m/s)."""
        rec = self._records[: self._n_object]
        return float(np.sqrt((rec[:, _VX] ** 2 + rec[:, _VY] ** 2).max()))

    def keypoints(self) -> np.ndarray:
        """Ordered world positions of the object's bodies along its length, (n, 2) m."""
        return self._records[: self._n_object, _X : _Y + 1].copy()

    def body_angles(self) -> np.ndarray:
        """Angles of the object's bodies along its length, (n,) rad."""
        return self._records[: self._n_object, _A].copy()

    def outline(self) -> np.ndarray:
        """The object's exact top-view polygon, (M, 2) world m, counter-clockwise, not closed."""
        rec = self._records[: self._n_object]
        return self.object.outline(rec[:, _X : _Y + 1], rec[:, _A])

    def grasp_strain(self) -> np.ndarray:
        """Per grasp, the larger distance between a gripper anchor and its object anchor (m), (2,).

        The anchors are the two points ``grasp_span`` apart around the grasp point; with the position
        error ``e0 = g - (b + R_b p)`` and the rotation error ``e1 = (R_g - R_b) d`` (``d`` half the span)
        the anchor errors are ``e0 +- e1``, so the strain is ``sqrt(|e0|^2 + |e1|^2 + 2 |e0 . e1|)``.
        """
        rec = self._records
        out = np.empty(2)
        for k, (ig, ib, (px, py), (dx, dy)) in enumerate(self._grasp_geometry):
            ag, xg, yg = rec[ig, _A], rec[ig, _X], rec[ig, _Y]
            ab, xb, yb = rec[ib, _A], rec[ib, _X], rec[ib, _Y]
            cg, sg, cb, sb = math.cos(ag), math.sin(ag), math.cos(ab), math.sin(ab)
            e0x = xg - (xb + cb * px - sb * py)
            e0y = yg - (yb + sb * px + cb * py)
            e1x = (cg - cb) * dx - (sg - sb) * dy
            e1y = (sg - sb) * dx + (cg - cb) * dy
            out[k] = math.sqrt(e0x * e0x + e0y * e0y + e1x * e1x + e1y * e1y + 2.0 * abs(e0x * e1x + e0y * e1y))
        return out

    def closure_residual(self, gripper_poses: np.ndarray | None = None) -> np.ndarray:
        """Loop-closure residual (m) of gripper poses (default: the current ones); see ``ObjectHandle``."""
        return self.object.closure_residual(self.gripper_poses() if gripper_poses is None else gripper_poses)

    def grasp_slipping(self) -> np.ndarray:
        """Per grasp, True when its strain exceeds ``gripper_config.slip_distance``, (2,) bool."""
        return self.grasp_strain() > self.gripper_config.slip_distance

    # ------------------------------------------------------------------ snapshots
    def get_state(self) -> dict[str, np.ndarray]:
        """Everything needed to continue bit for bit, as NumPy arrays (see the module docstring).

        ``positions`` (N, 2) m, ``angles`` (N,) rad, ``velocities`` (N, 2) m/s, ``angular_velocities``
        (N,) rad/s for all N bodies (object bodies, then the two grippers); ``impulses`` (K,) the hard
        constraints' warm-start impulses (N s); ``steps``, ``time`` (s), ``failure`` ("" or "physics"),
        ``applied_velocity`` (6,).
        """
        rec = self._records
        return {
            "positions": rec[:, _X : _Y + 1].copy(),
            "angles": rec[:, _A].copy(),
            "velocities": rec[:, _VX : _VY + 1].copy(),
            "angular_velocities": rec[:, _W].copy(),
            "impulses": self._io.read_impulses(),
            "steps": np.array(self._steps, dtype=np.int64),
            "time": np.array(self.time, dtype=np.float64),
            "failure": np.array(self.failure or "", dtype=str),
            "applied_velocity": self._applied.copy(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`get_state` snapshot of a scene built from the same preset and configs.

        Raises:
            TypeError: an array of ``state`` does not hold real numbers.
            ValueError: ``state`` misses a key, or has an array of the wrong shape or a non-finite value.
        """
        missing = sorted(set(STATE_KEYS) - set(state))
        if missing:
            raise ValueError(f"state is missing key(s) {missing}")
        n = len(self._bodies)
        arrays = {key: np.asarray(state[key]) for key in STATE_KEYS}
        expected = {
            "positions": (n, 2),
            "angles": (n,),
            "velocities": (n, 2),
            "angular_velocities": (n,),
            "impulses": (self._n_impulses,),
            "applied_velocity": (6,),
        }
        for key, shape in expected.items():
            arrays[key] = real_array(arrays[key], f"state[{key!r}]", shape=shape, finite=False)
        failure = str(arrays["failure"])
        if failure not in ("", "physics"):
            raise ValueError(f"state['failure'] must be '' or 'physics', got {failure!r}")
        records = np.empty((n, 6))
        records[:, _A] = arrays["angles"]
        records[:, _X : _Y + 1] = arrays["positions"]
        records[:, _VX : _VY + 1] = arrays["velocities"]
        records[:, _W] = arrays["angular_velocities"]
        if not np.isfinite(records).all() or not np.isfinite(arrays["impulses"]).all():
            raise ValueError("state must be finite")
        self._io.write_bodies(records)
        self._io.write_impulses(arrays["impulses"])
        self._records = self._io.read_bodies()
        self._steps = int(arrays["steps"])
        self.failure = failure or None
        self._applied = arrays["applied_velocity"].copy()

    def copy(self, into: Scene | None = None) -> Scene:
        """An independent scene in the same state (rebuilt from the preset, then :meth:`set_state`).

        ``into``: a scene built from the same preset, configs and pose (the same objects, e.g. an earlier
        copy of this scene) to restore into instead of building a new one: it is returned, in this scene's
        state and stiffness scale, and steps on bit for bit as a new copy would (every body, the solver's
        warm-start impulses, the step count, the failure flag and the applied velocity are overwritten; a
        space without contacts keeps no other state between steps). A probe loop's way to skip rebuilding
        the object.

        Raises:
            ValueError: ``into`` was not built from this scene's preset, configs and pose.
        """
        if into is None:
            into = Scene(*self._build_args)
        elif into.pose != self.pose or any(a is not b for a, b in zip(self._build_args[:4], into._build_args[:4])):
            raise ValueError("copy(into=...): that scene was built from another preset, config or pose")
        if into._stiffness_scale != self._stiffness_scale:
            into.set_stiffness_scale(self._stiffness_scale)
        into.set_state(self.get_state())
        return into

    @property
    def _build_args(self) -> tuple[Any, ...]:
        """The constructor's arguments: ``(preset, scene_config, gripper_config, camera_config, pose)``."""
        return (self.preset, self.scene_config, self.gripper_config, self.camera_config, self.pose)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        """Pickle (and ``copy.deepcopy``) as the constructor's arguments plus :meth:`get_state`.

        The live Pymunk space and its cffi handles do not pickle; the scene is rebuilt from its preset and the
        snapshot restored, which, like :meth:`copy`, continues bit for bit.
        """
        args = self._build_args
        if self._stiffness_scale != 1.0:
            return _restore_scene, (args, self.get_state(), self._stiffness_scale)
        return _restore_scene, (args, self.get_state())


def _restore_scene(args: tuple[Any, ...], state: dict[str, Any], stiffness_scale: float = 1.0) -> Scene:
    scene = Scene(*args)
    if stiffness_scale != 1.0:
        scene.set_stiffness_scale(stiffness_scale)
    scene.set_state(state)
    return scene
