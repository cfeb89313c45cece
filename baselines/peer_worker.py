"""Timing worker for a peer environment, run by the *peer's* Python (see :mod:`baselines.peer`).

Standalone on purpose: it imports only the standard library, NumPy, Gymnasium and the peer's package, so it
runs in the peer's own virtual environment (gym-pusht pins Pymunk 6, this suite needs Pymunk 7). Protocol:
one JSON object per line on stdin, one JSON reply per line on stdout. The suite times its own ids with the same
:func:`measure_rate` and :func:`measure_reset`, so both sides run identical timing code.

* ``{"cmd": "rate", "steps": n, "include_resets": bool, "seed": s}`` -> ``{"steps_per_s": x}``: ``n`` env
  steps with random actions (``action_space.sample()``, seeded); an episode that ends is reset, and that
  reset is timed only with ``include_resets``.
* ``{"cmd": "reset", "n": n, "seed": s}`` -> ``{"reset_ms": x}``: the mean time of ``n`` seeded resets.
* ``{"cmd": "info"}`` -> the package versions; ``{"cmd": "quit"}`` ends the worker.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import json
import sys
import time


def measure_rate(env, steps: int, include_resets: bool, seed: int) -> float:
    """Steps per second over ``steps`` seeded random actions (resets timed only if ``include_resets``)."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    elapsed = 0.0
    t0 = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            if include_resets:
                env.reset()
            else:
                elapsed += time.perf_counter() - t0
                env.reset()
                t0 = time.perf_counter()
    elapsed += time.perf_counter() - t0
    return steps / elapsed


def measure_reset(env, n: int, seed: int) -> float:
    """Mean milliseconds of ``n`` resets with seeds ``seed, seed + 1, ...``."""
    t0 = time.perf_counter()
    for i in range(n):
        env.reset(seed=seed + i)
    return (time.perf_counter() - t0) / n * 1e3


def main() -> None:
    """Serve timing requests for ``argv[1]`` (an env id) made with the JSON kwargs ``argv[2]``."""
    import gymnasium as gym

    package, env_id, kwargs = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    max_steps = int(sys.argv[4])
    importlib.import_module(package)
    env = gym.make(env_id, max_episode_steps=max_steps, **kwargs)
    env.reset(seed=0)
    for line in sys.stdin:
        request = json.loads(line)
        cmd = request["cmd"]
        if cmd == "quit":
            break
        if cmd == "rate":
            reply = {"steps_per_s": measure_rate(env, request["steps"], request["include_resets"], request["seed"])}
        elif cmd == "reset":
            reply = {"reset_ms": measure_reset(env, request["n"], request["seed"])}
        elif cmd == "info":
            dist = package.replace("_", "-")
            reply = {name: importlib.metadata.version(name) for name in (dist, "gymnasium", "pymunk", "numpy")}
            reply["python"] = sys.version.split()[0]
        else:
            reply = {"error": f"unknown command {cmd!r}"}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()
    env.close()


if __name__ == "__main__":
    main()
