"""The one boundary to Pymunk's private API: stepping, batched body I/O and the solver's warm-start caches.

:class:`~shapeservo_gym.sim.scene.Scene` talks to its ``pymunk.Space`` through a :class:`SpaceIO` made by
:func:`bind`; no other module of the package touches a private Pymunk name. There are two implementations
of the same interface:

**Fast path** (the default). ``step`` calls Chipmunk's ``cpSpaceStep`` directly through Pymunk's cffi
library (``pymunk.cp``) instead of ``Space.step`` (which only adds bookkeeping for add/remove during
callbacks, unused here, ~1 us a call); a space that still has bodies in ``Space._bodies_to_check`` gets one
``Space.step`` first, so Pymunk's mass checks still run once. Bodies are read and written in one call each
with ``pymunk.batch`` (experimental in Pymunk); its body iteration order is checked against the given
bodies by :func:`bind`. The hard constraints' warm-start impulses (``jAcc``: pivots 2 words, slide and gear
joints 1) are read and written in the constraint structs through ``pymunk.ffi`` at offsets that
:func:`solver_cache_layout` verifies against Pymunk's public getters on first use.

**Public fallback**. Only Pymunk's public API: ``Space.step(dt)`` once per substep, and per body the
``angle``, ``position``, ``velocity`` and ``angular_velocity`` properties. Stepping and body I/O are the
same Chipmunk calls on the same doubles, so a scene that is only stepped and read evolves **bit for bit**
as on the fast path (a whole env episode, including its goal, is bit-identical). The warm-start impulses
are not reachable: ``Constraint.impulse`` is a read-only magnitude (the length of a pivot's ``jAcc``
vector, the absolute value of a slide or gear joint's), which can neither be written back nor rebuild the
signed values, so the fallback stores none (``n_impulses == 0``, ``exact == False``). Consequences, all
of snapshots: ``Scene.get_state()["impulses"]`` is empty and ``Scene.exact_replay`` is False; a restored
snapshot keeps whatever caches the receiving scene has (zero in a fresh one, as in ``Scene.copy`` and
unpickling; the current ones when a scene is rewound in place), so a replay from it is approximate and
drifts from the original trajectory (by millimetres after ~3 s of random motion of a cable; centimetres
after a few seconds of bang-bang motion). The caches cannot be zeroed after a physics failure either: if
the failure left them non-finite, the first step after ``set_state`` fails again (the health check
catches it); restore such a snapshot into a fresh ``Scene`` instead. A fast-path snapshot has a non-empty
``impulses`` and is rejected by a fallback scene's ``set_state`` (shape mismatch), and vice versa.

**Choosing**. The path is chosen per space, once, when :func:`bind` is called, from a module-level switch:
the fallback is used when the environment variable ``SHAPESERVO_PYMUNK_FALLBACK`` is set to anything but
``""`` or ``"0"`` when this module is imported, when :func:`use_fallback` forced it, or when the private API
this module needs is missing or does not check out (:func:`private_api_problem` says why, probed once on
first use). A bound :class:`SpaceIO` keeps its path for its lifetime: flipping the switch only affects
spaces bound afterwards. Subprocesses (vector-env workers) inherit the environment variable, not a
:func:`use_fallback` call made in the parent.
"""

from __future__ import annotations

import functools
import math
import os
import threading
from collections.abc import Sequence
from typing import Any

import numpy as np
import pymunk

from shapeservo_gym.validation import check_bool

__all__ = [
    "ENV_VAR",
    "RECORD_FIELDS",
    "SpaceIO",
    "bind",
    "fast_path_enabled",
    "private_api_problem",
    "solver_cache_layout",
    "use_fallback",
]

#: The environment variable that selects the public fallback for the whole process (read at import).
ENV_VAR = "SHAPESERVO_PYMUNK_FALLBACK"

#: One record per body, as :meth:`SpaceIO.read_bodies` returns it: ``[angle, x, y, vx, vy, w]`` (SI).
RECORD_FIELDS = ("angle", "x", "y", "vx", "vy", "angular_velocity")
A, X, Y, VX, VY, W = range(6)

_forced_fallback: bool = os.environ.get(ENV_VAR, "") not in ("", "0")

# The private entry points, resolved at import; None where this Pymunk lacks them.
try:
    import pymunk.batch as _pbatch

    _cp_space_step: Any = pymunk.cp.cpSpaceStep
    _ffi: Any = pymunk.ffi
    _FIELDS: Any = (
        _pbatch.BodyFields.ANGLE
        | _pbatch.BodyFields.POSITION
        | _pbatch.BodyFields.VELOCITY
        | _pbatch.BodyFields.ANGULAR_VELOCITY
    )
    _import_problem: str | None = None
except (ImportError, AttributeError) as exc:  # pragma: no cover - depends on the installed Pymunk
    _pbatch = _cp_space_step = _ffi = _FIELDS = None
    _import_problem = f"{type(exc).__name__}: {exc}"


# ---------------------------------------------------------------------------------------------- the switch
def use_fallback(flag: bool | None = True) -> bool:
    """Select the path for spaces bound from now on; returns the previous setting (pass it back to restore).

    True forces the public fallback; False asks for the fast path (ignoring the environment variable; a
    missing or broken private API still gives the fallback); None re-reads the environment variable.

    Raises:
        TypeError: ``flag`` is neither a bool nor None.
    """
    global _forced_fallback
    forced = (os.environ.get(ENV_VAR, "") not in ("", "0")) if flag is None else check_bool(flag, "flag")
    previous, _forced_fallback = _forced_fallback, forced
    return previous


def fast_path_enabled() -> bool:
    """Whether :func:`bind` gives the fast path now (not forced off and the private API checks out)."""
    return not _forced_fallback and private_api_problem() is None


@functools.cache
def private_api_problem() -> str | None:
    """Why the fast path cannot be used with this Pymunk (a sentence), or None when it can. Probed once."""
    if _import_problem is not None:
        return f"private Pymunk API missing ({_import_problem})"
    try:
        space = pymunk.Space()
        body = pymunk.Body(1.0, 1.0)
        joint = pymunk.PivotJoint(body, space.static_body, (0.0, 0.0))
        space.add(body, joint)
        _ = space._space, space._bodies_to_check, joint._constraint
        layout = _pbatch.get_body_layout(_FIELDS)
        packing = [layout[f] for f in (_pbatch.BodyFields.ANGLE, _pbatch.BodyFields.POSITION)]
        packing += [layout[f] for f in (_pbatch.BodyFields.VELOCITY, _pbatch.BodyFields.ANGULAR_VELOCITY)]
        if layout.float_stride != 6 or packing != [(0, 1), (1, 2), (3, 2), (5, 1)]:
            return f"pymunk.batch packs bodies differently (stride {layout.float_stride}, {packing})"
    except (AttributeError, TypeError, KeyError) as exc:
        return f"private Pymunk API missing ({type(exc).__name__}: {exc})"
    if _verified_layout() is None:
        return "the constraint structs' impulse offsets do not check out"
    return None


# ---------------------------------------------------------------------------------------------- impulses
def solver_cache_layout() -> dict[type, tuple[int, int]] | None:
    """Where each hard constraint keeps its warm-start impulse: ``{type: (cpFloat index, size)}``.

    None when the fallback is forced or the offsets cannot be verified (see :func:`_verified_layout`).
    """
    return None if _forced_fallback else _verified_layout()


@functools.cache
def _verified_layout() -> dict[type, tuple[int, int]] | None:
    """The impulse offsets, verified once against Pymunk's public getters; None if any check fails.

    Chipmunk's structs are opaque to cffi, so the offsets follow ``chipmunk_structs.h`` (a 13-word
    ``cpConstraint`` header; ``cpPivotJoint.jAcc`` at word 25, ``cpSlideJoint.jnAcc`` at word 26,
    ``cpGearJoint.jAcc`` at word 18). They are checked against ``max_force``, ``error_bias``,
    ``max_bias``, the anchors, the limits, the phase and ratio, ``impulse`` after a step, and a write read
    back through ``impulse``.
    """
    ffi = _ffi
    if ffi is None or ffi.sizeof("cpFloat") != 8 or ffi.sizeof("void *") != 8:
        return None
    try:
        space = pymunk.Space()
        a, b = pymunk.Body(1.0, 1.0), pymunk.Body(2.0, 3.0)
        a.position, b.position = (0.0, 0.0), (1.0, 0.25)
        a.velocity, b.velocity, b.angular_velocity = (1.0, -2.0), (-0.5, 1.5), 0.75
        pivot = pymunk.PivotJoint(a, b, (0.125, -0.25), (0.375, 0.5))
        pivot.max_force, pivot.error_bias, pivot.max_bias = 12.5, 0.0625, 3.25
        slide = pymunk.SlideJoint(a, b, (0.0, 0.0), (0.0, 0.0), 0.1, 0.2)
        gear = pymunk.GearJoint(a, b, 0.375, 1.5)
        space.add(a, b, pivot, slide, gear)
        p = ffi.cast("cpFloat *", pivot._constraint)
        s = ffi.cast("cpFloat *", slide._constraint)
        g = ffi.cast("cpFloat *", gear._constraint)
    except (AttributeError, TypeError):
        return None
    header_ok = (p[6], p[7], p[8]) == (12.5, 0.0625, 3.25)
    fields_ok = (p[13], p[14], p[15], p[16]) == (0.125, -0.25, 0.375, 0.5) and (s[17], s[18]) == (0.1, 0.2)
    fields_ok = fields_ok and (g[13], g[14]) == (0.375, 1.5)
    if not (header_ok and fields_ok):
        return None
    space.step(0.01)
    ok = pivot.impulse > 0 and slide.impulse > 0 and gear.impulse > 0
    ok = ok and math.hypot(p[25], p[26]) == pivot.impulse and abs(s[26]) == slide.impulse
    ok = ok and abs(g[18]) == gear.impulse
    p[25], p[26], s[26], g[18] = 3.0, 4.0, -0.5, -0.25
    ok = ok and pivot.impulse == 5.0 and slide.impulse == 0.5 and gear.impulse == 0.25
    return {pymunk.PivotJoint: (25, 2), pymunk.SlideJoint: (26, 1), pymunk.GearJoint: (18, 1)} if ok else None


# ---------------------------------------------------------------------------------------------- the interface
class SpaceIO:
    """Stepping, body records and warm-start impulses of one space (made by :func:`bind`).

    Attributes:
        space: the ``pymunk.Space``.
        bodies: the bodies whose records are read and written, in record order.
        fast: True on the fast path, False on the public fallback.
        exact: True when the warm-start impulses are read and written (bit-exact snapshots).
        n_impulses: length of :meth:`read_impulses` (0 on the fallback).

    """

    fast: bool = False
    exact: bool = False
    n_impulses: int = 0

    def __init__(self, space: pymunk.Space, bodies: Sequence[pymunk.Body]) -> None:
        self.space = space
        self.bodies = tuple(bodies)

    def step(self, dt: float, substeps: int) -> None:
        """``substeps`` Chipmunk steps of ``dt`` (s)."""
        raise NotImplementedError

    def read_bodies(self) -> np.ndarray:
        """A fresh (N, 6) float64 array of body records ``[angle, x, y, vx, vy, w]`` (:data:`RECORD_FIELDS`)."""
        raise NotImplementedError

    def write_bodies(self, records: np.ndarray) -> None:
        """Set every body's angle, position, velocity and angular velocity from (N, 6) records."""
        raise NotImplementedError

    def read_impulses(self) -> np.ndarray:
        """The hard constraints' warm-start impulses (N s), ``(n_impulses,)`` float64, in constraint order."""
        return np.empty(0)

    def write_impulses(self, values: np.ndarray | None) -> None:
        """Set the warm-start impulses (``(n_impulses,)``), or zero them with None. A no-op on the fallback."""


_buffers = threading.local()


def _thread_buffers() -> tuple[Any, dict[int, tuple[Any, np.ndarray]]]:
    """This thread's read ``pymunk.batch.Buffer`` and its write buffers by record count, made once.

    Pymunk 7.4 never frees a ``Buffer``'s C arrays (``pmFloatArrayNew`` / ``pmIntArrayNew`` with no
    destructor), so the buffers every scene used to make leaked about 2 kB each on every reset's scene
    copies. So the read buffer is shared by all the scenes of a thread (every read copies its data out at
    once), and a write goes through a fixed float64 array bound once to a buffer per record length (a write
    allocates nothing). Per thread because cffi releases the GIL inside the C calls.
    """
    state = getattr(_buffers, "state", None)
    if state is None:
        state = _buffers.state = (_pbatch.Buffer(), {})
    return state


def _write_buffer(length: int) -> tuple[Any, np.ndarray]:
    """This thread's write ``Buffer`` over a fixed array of ``length`` floats (see :func:`_thread_buffers`)."""
    writers = _thread_buffers()[1]
    entry = writers.get(length)
    if entry is None:
        array = np.zeros(length)
        buf = _pbatch.Buffer()
        buf.set_float_buf(array)
        entry = writers[length] = (buf, array)
    return entry


class _FastSpaceIO(SpaceIO):
    fast = True

    def __init__(self, space: pymunk.Space, bodies: Sequence[pymunk.Body], constraints: Sequence[Any]) -> None:
        super().__init__(space, bodies)
        self._handle = space._space
        ids = _thread_buffers()[0]
        ids.clear()
        _pbatch.get_space_bodies(space, _pbatch.BodyFields.BODY_ID, ids)
        if list(memoryview(ids.int_buf()).cast("P")) != [b.id for b in self.bodies]:
            raise RuntimeError("Pymunk's body iteration order differs from the given bodies' order")
        layout = _verified_layout() or {}
        self._slots: list[tuple[Any, int, int]] = []
        for c in constraints:
            slot = layout.get(type(c))
            if slot is not None:
                self._slots.append((_ffi.cast("cpFloat *", c._constraint), *slot))
        self.n_impulses = sum(size for _, _, size in self._slots)
        self.exact = bool(layout)

    def step(self, dt: float, substeps: int) -> None:
        space = self.space
        if space._bodies_to_check:  # Pymunk's checks of bodies added since the last step, once
            space.step(dt)
            substeps -= 1
        handle, cp_step = self._handle, _cp_space_step
        for _ in range(substeps):
            cp_step(handle, dt)

    def read_bodies(self) -> np.ndarray:
        buf = _thread_buffers()[0]
        buf.clear()
        _pbatch.get_space_bodies(self.space, _FIELDS, buf)
        return np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 6).copy()

    def write_bodies(self, records: np.ndarray) -> None:
        data = np.asarray(records, dtype=np.float64).ravel()
        buf, array = _write_buffer(data.size)
        array[:] = data
        _pbatch.set_space_bodies(self.space, _FIELDS, buf)

    def read_impulses(self) -> np.ndarray:
        out = np.empty(self.n_impulses)
        k = 0
        for ptr, index, size in self._slots:
            for j in range(size):
                out[k] = ptr[index + j]
                k += 1
        return out

    def write_impulses(self, values: np.ndarray | None) -> None:
        k = 0
        for ptr, index, size in self._slots:
            for j in range(size):
                ptr[index + j] = 0.0 if values is None else float(values[k])
                k += 1


class _PublicSpaceIO(SpaceIO):
    def step(self, dt: float, substeps: int) -> None:
        space = self.space
        for _ in range(substeps):
            space.step(dt)

    def read_bodies(self) -> np.ndarray:
        out = np.empty((len(self.bodies), 6))
        for row, body in zip(out, self.bodies):
            p, v = body.position, body.velocity
            row[:] = (body.angle, p.x, p.y, v.x, v.y, body.angular_velocity)
        return out

    def write_bodies(self, records: np.ndarray) -> None:
        records = np.asarray(records, dtype=np.float64)
        for (a, x, y, vx, vy, w), body in zip(records.tolist(), self.bodies):
            body.angle = a
            body.position = (x, y)
            body.velocity = (vx, vy)
            body.angular_velocity = w


def bind(space: pymunk.Space, bodies: Sequence[pymunk.Body], constraints: Sequence[Any] | None = None) -> SpaceIO:
    """The :class:`SpaceIO` of ``space`` on the path the switch selects now (see the module docstring).

    ``bodies`` must be all the space's bodies in insertion order (the fast path checks it); ``constraints``
    (default ``space.constraints``) are the ones whose warm-start impulses are snapshotted, in that order.
    """
    if not fast_path_enabled():
        return _PublicSpaceIO(space, bodies)
    return _FastSpaceIO(space, bodies, space.constraints if constraints is None else constraints)
