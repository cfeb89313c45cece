"""The env's task cache: a repeated ``reset`` of the same task restores it instead of drawing it again.

Drawing a task (the start deformation and the goal, :mod:`shapeservo_gym.tasks`) drives copies of the scene and
lets each settle to rest: hundreds of control periods of physics, most of a reset's cost. It is a deterministic
function of the env's random generator at that point and of the env's configuration, so an evaluation that runs
several policies on the same seeds draws the same task again and again. :class:`TaskCache` keeps the last
``size`` draws, keyed by everything the draw reads:

- the state of the generator when the draw starts (``bit_generator.state``; ``reset(seed=s)`` always gives
  the same one, and so does an unseeded reset after the same history);
- the physics it runs on (object preset, scene and gripper configs: with the ``unknown_object``
  perturbation they change per episode), the camera, the goal sampler's configuration and the env's
  ``start_offset``, ``start_rotation``, ``start_deformation``;
- the ``start_gripper_poses`` / ``goal_gripper_poses`` reset options.

An entry holds the start scene as it pickles (:meth:`~shapeservo_gym.sim.Scene.__reduce__`: its constructor's
arguments and :meth:`~shapeservo_gym.sim.Scene.get_state`, which replays bit for bit), the goal, and the
generator's state after the draw. A hit rebuilds the scene from that and restores the generator, so the episode
that follows, and every later draw from the generator, are the same bit for bit as without the cache (tested
against an env with ``task_cache=0``). The feature set and contour source are fixed per env and so are not part
of the key; the draw observes noise-free (no camera noise, calibration or occlusion is applied during a draw).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import numpy as np

from shapeservo_gym.sim import Scene
from shapeservo_gym.tasks import Goal

__all__ = ["DEFAULT_TASK_CACHE", "TaskCache"]

#: Default number of tasks an env keeps (``ShapeServoEnv(task_cache=...)``); a few kB each.
DEFAULT_TASK_CACHE = 64


def _copy_goal(goal: Goal) -> Goal:
    """A goal whose arrays are copies (the cache's entries never alias an episode's)."""
    parts = (goal.gripper_poses, goal.contour, goal.features, goal.outline)
    return Goal(*(None if x is None else np.array(x, copy=True) for x in parts))


class TaskCache:
    """A least-recently-used map from a draw's inputs to its result (see the module docstring).

    ``size`` 0 turns it off (:meth:`key` then returns None). ``hits`` and ``misses`` count lookups.
    """

    def __init__(self, size: int) -> None:
        self.size = int(size)
        self._entries: OrderedDict[tuple, tuple] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._entries)

    def key(self, rng: np.random.Generator, inputs: tuple[Any, ...], options: tuple[Any, ...]) -> tuple | None:
        """The key of a draw from ``rng`` now: its state, ``repr(inputs)`` (configs) and the pose options."""
        if self.size <= 0:
            return None
        poses = tuple(None if p is None else np.asarray(p, dtype=np.float64).tobytes() for p in options)
        return (repr(rng.bit_generator.state), repr(inputs), poses)

    def restore(self, key: tuple | None, rng: np.random.Generator) -> tuple[Scene, Goal] | None:
        """The cached ``(start scene, goal)`` of ``key`` with ``rng`` moved past the draw, or None (a miss)."""
        if key is None:
            return None
        entry = self._entries.get(key)
        if entry is None:
            self.misses += 1
            return None
        self._entries.move_to_end(key)
        self.hits += 1
        (rebuild, args), goal, rng_state = entry
        rng.bit_generator.state = rng_state
        return rebuild(*args), _copy_goal(goal)

    def store(self, key: tuple | None, rng: np.random.Generator, scene: Scene, goal: Goal) -> None:
        """Keep the draw of ``key``: the start ``scene`` (snapshot), ``goal`` and ``rng``'s state after it."""
        if key is None:
            return
        self._entries[key] = (scene.__reduce__(), _copy_goal(goal), rng.bit_generator.state)
        self._entries.move_to_end(key)
        while len(self._entries) > self.size:
            self._entries.popitem(last=False)
