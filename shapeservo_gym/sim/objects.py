"""Builders that turn an object preset into Pymunk bodies and constraints, and the object's geometry.

Two structures (see :mod:`shapeservo_gym.presets`):

* **chain** (cable, folder, NH beam, wallet, box): rigid rectangular links, link ``j`` and ``j+1`` joined by a
  ``PivotJoint`` at their common end and a ``DampedRotarySpring``; the box is a one-link chain;
* **ladder** (sponge): rigid cross-sections ("rungs") joined by face and diagonal ``DampedSpring`` s and a
  ``SlideJoint`` (hard compression/tension stop) between neighbouring centres.

Every object with more than one body also gets a slack ``SlideJoint`` "rope" between its two grasp points
(see :func:`_tether`).

Bodies get their mass and moment directly and carry **no collision shapes**: the scene holds one object and
nothing else to collide with, and an object never collides with itself, so shapes would only cost
broad-phase time. Every body's centre of gravity is its origin, so positions round-trip exactly.

Geometry is computed from arrays (``positions`` (n, 2) m, ``angles`` (n,) rad, in body order), so the scene
can evaluate it from one batched read of the space:

* ``keypoints`` are the body origins in order along the length, (n, 2);
* ``outline`` is the exact top-view polygon, (M, 2) world metres, closed without repeating the first
  point, counter-clockwise, simple in the straight configuration. For a chain it is the strip of width
  ``w`` around the centre line (tip, joint points, tip): the right side (``-w/2``) forwards, the left
  side (``+w/2``) backwards, with mitred corners ``m = (n_j + n_{j+1}) / max(1 + n_j . n_{j+1}, 1/2) w/2``
  (``n`` the link normals), i.e. the intersection of the two links' side edges: the exact union of the
  rectangles on the inside of a bend, with the small wedge on the outside filled (bends beyond 120
  degrees are clipped). For the ladder it is the rungs' bottom face nodes forwards and their top face
  nodes backwards. Sharp folds (e.g. a wallet folded flat) can make the strip self-intersect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from shapeservo_gym.presets import ChainPreset, LinearSponge, ObjectPreset

Vec = tuple[float, float]


@dataclass(frozen=True)
class GraspEnd:
    """Where a gripper holds the object: a body, a local grasp point and two local anchors (m).

    The scene pins the gripper to ``point`` and locks its rotation; the two ``anchors`` (``grasp_span``
    apart around ``point``) are where the grasp strain is measured.
    """

    body_index: int  #: index of the held body in :attr:`ObjectHandle.bodies`
    point: Vec  #: grasp point in the body frame (m); the gripper sits here
    anchors: tuple[Vec, Vec]  #: the two strain anchors in the body frame (m)


@dataclass(frozen=True)
class GraspClosure:
    """The loop closure that rigid grasps of both end links of a chain of ``n <= 3`` links impose (pure geometry).

    Built from the object's geometry alone (:meth:`ObjectHandle.closure`), so a controller may hold it: it
    reads gripper poses ``[[x1, y1, th1], [x2, y2, th2]]`` (m, rad; the grippers at their end links' body
    angles), never the simulator. With ``J1`` the far joint of the first link and ``J2`` the near joint of
    the last, both fixed in their gripper's frame, :meth:`residual` is ``n = 1`` (box) the relative pose's
    error (3 residuals: ``d = p2 - (p1 + (x_last - x_first) u1)`` and ``wrap(th2 - th1) l_0 / 2``), ``n = 2``
    the joints' gap ``J1 - J2`` (2), ``n = 3`` the middle link's length, ``|J1 - J2| - l_1`` (1).
    """

    half_lengths: tuple[float, ...]  #: half the length of each link (m), first to last
    first_point: float  #: the first grasp point's x in its link's frame (m)
    last_point: float  #: the last grasp point's x in its link's frame (m)

    @property
    def size(self) -> int:
        """Number of residuals: 3, 2 or 1 for one, two or three links."""
        return 4 - len(self.half_lengths)

    def residual(self, gripper_poses: np.ndarray) -> np.ndarray:
        """The closure residual (m) of gripper poses ``(..., 2, 3)``: ``(..., size)``, zero when holdable."""
        poses = np.asarray(gripper_poses, dtype=np.float64)
        half = self.half_lengths
        p1, p2 = poses[..., 0, :2], poses[..., 1, :2]
        a1, a2 = poses[..., 0, 2], poses[..., 1, 2]
        u1 = np.stack([np.cos(a1), np.sin(a1)], axis=-1)
        if len(half) == 1:
            d = p2 - (p1 + (self.last_point - self.first_point) * u1)
            dtheta = (a2 - a1 + math.pi) % (2.0 * math.pi) - math.pi
            return np.concatenate([d, (dtheta * half[0])[..., None]], axis=-1)
        u2 = np.stack([np.cos(a2), np.sin(a2)], axis=-1)
        gap = (p1 + (half[0] - self.first_point) * u1) - (p2 + (-half[-1] - self.last_point) * u2)
        if len(half) == 2:
            return gap
        return (np.sqrt(np.einsum("...i,...i->...", gap, gap)) - 2.0 * half[1])[..., None]

    def jacobian(self, gripper_poses: np.ndarray, step: float = 1e-7) -> np.ndarray:
        """``d residual / d [x1, y1, th1, x2, y2, th2]`` at poses (2, 3): (size, 6), central differences."""
        x = np.asarray(gripper_poses, dtype=np.float64).reshape(6)
        probes = np.concatenate([np.eye(6), -np.eye(6)]) * step
        around = self.residual((x + probes).reshape(12, 2, 3))
        return (around[:6] - around[6:]).T / (2.0 * step)


def grasp_closure(preset: ObjectPreset) -> GraspClosure | None:
    """The :class:`GraspClosure` of an object built from ``preset``: a chain of at most three links (the box,
    the wallet), from the preset alone; None for any other object (it imposes no closure).
    """
    if not isinstance(preset, ChainPreset):
        return None
    half = 0.5 * np.asarray(preset.link_lengths(), dtype=np.float64)
    if half.shape[0] > 3:
        return None
    inset = preset.grasp_inset
    return GraspClosure(tuple(half.tolist()), float(-half[0] + inset), float(half[-1] - inset))


class ObjectHandle:
    """The bodies and constraints of one object in a space, and its geometry.

    Attributes: ``preset``; ``bodies`` (ordered along the length); ``constraints`` (all internal ones, in
    the order they were added to the space); ``ends`` (two :class:`GraspEnd`, first tip then second tip);
    ``rest_spacing`` (largest distance between neighbouring keypoints at rest, m).
    """

    def __init__(
        self,
        preset: ObjectPreset,
        bodies: list[pymunk.Body],
        constraints: list[pymunk.Constraint],
        ends: tuple[GraspEnd, GraspEnd],
    ) -> None:
        self.preset = preset
        self.bodies = bodies
        self.constraints = constraints
        self.ends = ends
        pos, _ = self.body_arrays()
        self.rest_spacing = float(np.max(np.linalg.norm(np.diff(pos, axis=0), axis=1))) if len(pos) > 1 else 0.0

    @property
    def body_count(self) -> int:
        """Number of bodies of the object."""
        return len(self.bodies)

    def body_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(positions (n, 2), angles (n,))`` read from the bodies (a Python loop; the scene batches it)."""
        pos = np.array([tuple(b.position) for b in self.bodies], dtype=np.float64)
        ang = np.array([b.angle for b in self.bodies], dtype=np.float64)
        return pos, ang

    def keypoints(self, positions: np.ndarray | None = None) -> np.ndarray:
        """Body origins in order along the length, (n, 2) m."""
        if positions is None:
            positions, _ = self.body_arrays()
        return np.array(positions, dtype=np.float64, copy=True)

    def outline(self, positions: np.ndarray | None = None, angles: np.ndarray | None = None) -> np.ndarray:
        """The object's top-view polygon, (M, 2) world m, counter-clockwise, first point not repeated."""
        if positions is None or angles is None:
            positions, angles = self.body_arrays()
        return self._outline(np.asarray(positions, dtype=np.float64), np.asarray(angles, dtype=np.float64))

    def centerline(self, positions: np.ndarray | None = None, angles: np.ndarray | None = None) -> np.ndarray:
        """The object's centre line (tip, joints, tip for a chain; rung centres for a ladder), (k, 2) m."""
        if positions is None or angles is None:
            positions, angles = self.body_arrays()
        return self._centerline(np.asarray(positions, dtype=np.float64), np.asarray(angles, dtype=np.float64))

    def joint_angles(self, angles: np.ndarray | None = None) -> np.ndarray:
        """Relative angle of each body to the previous one, ``angles[j+1] - angles[j]`` (rad), (n-1,)."""
        if angles is None:
            _, angles = self.body_arrays()
        return np.diff(np.asarray(angles, dtype=np.float64))

    def closure_residual(self, gripper_poses: np.ndarray) -> np.ndarray:
        """Loop-closure constraints that rigid grasps of both ends impose on the gripper poses (m).

        Zero when the poses ``[[x1, y1, th1], [x2, y2, th2]]`` can be held without straining the grasps.
        Objects with at least three internal degrees of freedom impose none (an empty array). Vectorised: poses
        ``(..., 2, 3)`` give residuals ``(..., r)`` (:meth:`GraspClosure.residual`).
        """
        closure = self.closure()
        if closure is None:
            return np.zeros(np.shape(gripper_poses)[:-2] + (0,))
        return closure.residual(gripper_poses)

    def closure(self) -> GraspClosure | None:
        """The object's :class:`GraspClosure` (pure geometry, picklable), or None if it imposes none."""
        return None

    def _outline(self, positions: np.ndarray, angles: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _centerline(self, positions: np.ndarray, angles: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class ChainHandle(ObjectHandle):
    """A chain of rigid links of lengths ``l_i`` and width ``w`` (cable, folder, NH beam, wallet, box)."""

    def __init__(
        self,
        preset: ChainPreset,
        bodies: list[pymunk.Body],
        constraints: list[pymunk.Constraint],
        ends: tuple[GraspEnd, GraspEnd],
    ) -> None:
        self._half = 0.5 * np.asarray(preset.link_lengths(), dtype=np.float64)[:, None]  # (n, 1)
        self._half_width = preset.width / 2.0
        self._chamfer = float(preset.chamfer)
        self._closure = grasp_closure(preset)
        super().__init__(preset, bodies, constraints, ends)

    def _centerline(self, positions: np.ndarray, angles: np.ndarray) -> np.ndarray:
        return self._geometry(positions, angles)[0]

    def closure(self) -> GraspClosure | None:
        """The grasp closure of a chain of at most three links (box, wallet), None for a longer chain."""
        return self._closure

    def _geometry(self, positions: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centre line (n+1, 2) and link axes (n, 2) of the chain."""
        n = angles.shape[0]
        axis = np.empty((n, 2))
        np.cos(angles, out=axis[:, 0])
        np.sin(angles, out=axis[:, 1])
        half = axis * self._half
        centre = np.empty((n + 1, 2))
        centre[0] = positions[0] - half[0]
        centre[-1] = positions[-1] + half[-1]
        centre[1:-1] = 0.5 * ((positions[:-1] + half[:-1]) + (positions[1:] - half[1:]))
        return centre, axis

    def _outline(self, positions: np.ndarray, angles: np.ndarray) -> np.ndarray:
        centre, axis = self._geometry(positions, angles)
        n = axis.shape[0]
        normal = np.empty((n, 2))
        normal[:, 0] = -axis[:, 1]
        normal[:, 1] = axis[:, 0]
        offset = np.empty((n + 1, 2))
        offset[0] = normal[0]
        offset[-1] = normal[-1]
        denom = np.maximum(1.0 + np.einsum("ij,ij->i", axis[:-1], axis[1:]), 0.5)
        offset[1:-1] = (normal[:-1] + normal[1:]) / denom[:, None]
        offset *= self._half_width
        c = self._chamfer
        out = np.empty((2 * n + 2 + (c > 0.0), 2))
        np.subtract(centre, offset, out=out[: n + 1])
        np.add(centre[::-1], offset[::-1], out=out[out.shape[0] - n - 1 :])
        if c > 0.0:  # clip the right-hand corner at the second tip: corner -> (corner - c axis, corner + c normal)
            corner = out[n].copy()
            out[n] = corner - c * axis[-1]
            out[n + 1] = corner + c * normal[-1]
        return out


class LadderHandle(ObjectHandle):
    """A ladder of rigid rungs of length ``w`` across the strip (sponge)."""

    def __init__(
        self,
        preset: LinearSponge,
        bodies: list[pymunk.Body],
        constraints: list[pymunk.Constraint],
        ends: tuple[GraspEnd, GraspEnd],
    ) -> None:
        self._half_width = preset.width / 2.0
        super().__init__(preset, bodies, constraints, ends)

    def _centerline(self, positions: np.ndarray, angles: np.ndarray) -> np.ndarray:
        return np.array(positions, dtype=np.float64, copy=True)

    def _outline(self, positions: np.ndarray, angles: np.ndarray) -> np.ndarray:
        across = np.stack([-np.sin(angles), np.cos(angles)], axis=1) * self._half_width
        return np.concatenate([positions - across, (positions + across)[::-1]], axis=0)


def _place(
    points: np.ndarray, angles: np.ndarray, chord: tuple[np.ndarray, np.ndarray], pose: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Move a shape built in a local frame so that its tip-to-tip chord is centred on ``pose``."""
    a, b = chord
    mid = 0.5 * (a + b)
    turn = pose[2] - math.atan2(b[1] - a[1], b[0] - a[0])
    c, s = math.cos(turn), math.sin(turn)
    rot = np.array([[c, -s], [s, c]])
    placed = (points - mid) @ rot.T + np.array(pose[:2], dtype=np.float64)
    return placed, angles + turn


def _tether(bodies: list[pymunk.Body], ends: tuple[GraspEnd, GraspEnd], reach: float) -> pymunk.SlideJoint:
    """A slack rope between the two grasp points that only acts at full extension ``reach`` (m).

    Pymunk's iterative solver passes tension along a chain of light links one link per iteration, so
    a grasp pulling the ends apart (up to ``2 grasp_max_force``) would stretch the chain or blow it up.
    The rope carries that tension in one step. It is slack (no force, no effect) whenever the object is
    not stretched straight, so it adds no stiffness; it only enforces the object's maximal length.
    """
    a, b = ends
    return pymunk.SlideJoint(bodies[a.body_index], bodies[b.body_index], a.point, b.point, 0.0, reach)


def build_chain(space: pymunk.Space, preset: ChainPreset, pose: tuple[float, float, float]) -> ChainHandle:
    """Add a chain preset (cable, folder, NH beam, wallet, box) to ``space``, chord centred on ``pose``."""
    half = 0.5 * np.asarray(preset.link_lengths(), dtype=np.float64)
    n = half.shape[0]
    rest = np.asarray(preset.rest_angles(), dtype=np.float64)
    local_angles = np.concatenate([[0.0], np.cumsum(rest)])
    axis = np.stack([np.cos(local_angles), np.sin(local_angles)], axis=1)
    tips = np.concatenate([[[0.0, 0.0]], np.cumsum(2.0 * half[:, None] * axis, axis=0)], axis=0)
    centres = tips[:-1] + half[:, None] * axis
    centres, angles = _place(centres, local_angles, (tips[0], tips[-1]), pose)

    bodies = []
    for (x, y), angle, mass, moment in zip(centres, angles, preset.link_masses(), preset.link_moments()):
        body = pymunk.Body(float(mass), float(moment))
        body.angle = float(angle)
        body.position = (float(x), float(y))
        bodies.append(body)
    space.add(*bodies)

    constraints: list[pymunk.Constraint] = []
    for j, (k, d) in enumerate(zip(preset.joint_stiffness(), preset.joint_damping())):
        a, b = bodies[j], bodies[j + 1]
        constraints.append(pymunk.PivotJoint(a, b, (half[j], 0.0), (-half[j + 1], 0.0)))
        # Pymunk's rotary spring acts on a.angle - b.angle; take the rest value from the built shape.
        constraints.append(pymunk.DampedRotarySpring(a, b, a.angle - b.angle, float(k), float(d)))
    inset, span = preset.grasp_inset, preset.grasp_span / 2.0
    p0, p1 = float(-half[0] + inset), float(half[-1] - inset)
    first = GraspEnd(0, (p0, 0.0), ((p0 - span, 0.0), (p0 + span, 0.0)))
    last = GraspEnd(n - 1, (p1, 0.0), ((p1 - span, 0.0), (p1 + span, 0.0)))
    if n > 1:
        constraints.append(_tether(bodies, (first, last), preset.length - 2.0 * inset))
    if constraints:
        space.add(*constraints)
    return ChainHandle(preset, bodies, constraints, (first, last))


def build_ladder(space: pymunk.Space, preset: LinearSponge, pose: tuple[float, float, float]) -> LadderHandle:
    """Add the sponge ladder to ``space``, its axis centred on ``pose``."""
    n, a, half_w = preset.n_rungs, preset.spacing, preset.width / 2.0
    local = np.stack([np.arange(n) * a, np.zeros(n)], axis=1)
    centres, angles = _place(local, np.zeros(n), (local[0], local[-1]), pose)

    bodies = []
    for (x, y), angle in zip(centres, angles):
        body = pymunk.Body(preset.rung_mass, preset.rung_moment)
        body.angle = float(angle)
        body.position = (float(x), float(y))
        bodies.append(body)
    space.add(*bodies)

    top, bottom = (0.0, half_w), (0.0, -half_w)
    constraints: list[pymunk.Constraint] = []
    for j in range(n - 1):
        p, q = bodies[j], bodies[j + 1]
        for anchor_p, anchor_q, k, d in (
            (top, top, preset.axial_stiffness, preset.axial_damping),
            (bottom, bottom, preset.axial_stiffness, preset.axial_damping),
            (top, bottom, preset.diagonal_stiffness, preset.diagonal_damping),
            (bottom, top, preset.diagonal_stiffness, preset.diagonal_damping),
        ):
            rest = (p.local_to_world(anchor_p) - q.local_to_world(anchor_q)).length
            constraints.append(pymunk.DampedSpring(p, q, anchor_p, anchor_q, rest, float(k), float(d)))
        constraints.append(
            pymunk.SlideJoint(p, q, (0.0, 0.0), (0.0, 0.0), preset.min_spacing * a, preset.max_spacing * a)
        )
    span = preset.grasp_span / 2.0
    anchors = ((0.0, -span), (0.0, span))
    ends = (GraspEnd(0, (0.0, 0.0), anchors), GraspEnd(n - 1, (0.0, 0.0), anchors))
    constraints.append(_tether(bodies, ends, preset.max_spacing * preset.length))
    space.add(*constraints)
    return LadderHandle(preset, bodies, constraints, ends)


def build_object(space: pymunk.Space, preset: ObjectPreset, pose: tuple[float, float, float]) -> ObjectHandle:
    """Add ``preset`` to ``space`` with its tip-to-tip chord centred at ``pose = (x, y, theta)`` (m, rad)."""
    if isinstance(preset, LinearSponge):
        return build_ladder(space, preset, pose)
    if isinstance(preset, ChainPreset):
        return build_chain(space, preset, pose)
    raise TypeError(f"no builder for preset type {type(preset).__name__}")
