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

An entry holds the start scene's snapshot (:meth:`~shapeservo_gym.sim.Scene.get_state`, which replays bit
for bit), its construction pose, the goal, and the generator's state after the draw. A hit rebuilds the scene
from the same preset, restores the snapshot and the generator, so the episode that follows, and every later
draw from the generator, are the same bit for bit as without the cache (tested against an env with
``task_cache=0``). The feature set and contour source are fixed per env and so are not part of the key; the
draw observes noise-free (no camera noise, calibration or occlusion is applied during a draw).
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


def _goal_arrays(goal: Goal) -> tuple[np.ndarray, ...]:
    parts = (goal.gripper_poses, goal.contour, goal.features)
    return tuple(np.array(x, copy=True) for x in (*parts, *(() if goal.outline is None else (goal.outline,))))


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

    def clear(self) -> None:
        """Forget every task (the counters are kept)."""
        self._entries.clear()

    def key(self, rng: np.random.Generator, inputs: tuple[Any, ...], options: tuple[Any, ...]) -> tuple | None:
        """The key of a draw from ``rng`` now: its state, ``repr(inputs)`` (configs) and the pose options."""
        if self.size <= 0:
            return None
        poses = tuple(None if p is None else np.asarray(p, dtype=np.float64).tobytes() for p in options)
        return (repr(rng.bit_generator.state), repr(inputs), poses)

    def restore(
        self, key: tuple | None, rng: np.random.Generator, scene_args: tuple[Any, ...]
    ) -> tuple[Scene, Goal] | None:
        """The cached ``(start scene, goal)`` of ``key`` with ``rng`` moved past the draw, or None (a miss).

        ``scene_args`` are :class:`~shapeservo_gym.sim.Scene`'s ``(preset, scene_config, gripper_config,
        camera_config)``; the scene is rebuilt from them at the cached pose and its snapshot restored.
        """
        if key is None:
            return None
        entry = self._entries.get(key)
        if entry is None:
            self.misses += 1
            return None
        self._entries.move_to_end(key)
        self.hits += 1
        pose, state, goal, rng_state = entry
        scene = Scene(*scene_args, pose=pose)
        scene.set_state(state)
        rng.bit_generator.state = rng_state
        return scene, Goal(*(np.array(x, copy=True) for x in goal))

    def store(self, key: tuple | None, rng: np.random.Generator, scene: Scene, goal: Goal) -> None:
        """Keep the draw of ``key``: the start ``scene`` (snapshot), ``goal`` and ``rng``'s state after it."""
        if key is None:
            return
        self._entries[key] = (scene.pose, scene.get_state(), _goal_arrays(goal), rng.bit_generator.state)
        self._entries.move_to_end(key)
        while len(self._entries) > self.size:
            self._entries.popitem(last=False)
