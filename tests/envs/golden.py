"""Golden rollouts: a SHA-256 of 100 seeded steps per env id (observations, rewards, contours, state).

Regenerate (only after a deliberate change of numerics, with a version bump of the env ids):
    python -m tests.envs.golden --write
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import shapeservo_gym

GOLDEN_PATH = Path(__file__).with_name("golden.json")


def rollout_digest(env_id: str, seed: int = 123, steps: int = 100) -> str:
    """Hash of everything an episode produces, bit for bit."""
    h = hashlib.sha256()
    env = gym.make(env_id)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        for key in sorted(obs):
            h.update(np.ascontiguousarray(obs[key]).tobytes())
        h.update(np.ascontiguousarray(info["contour"]).tobytes())
        h.update(np.float64(env.unwrapped.contour_distance()).tobytes())  # a per-step info key in v0
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        h.update(np.float64(reward).tobytes())
        if terminated or truncated:
            obs, info = env.reset(seed=seed + 1)
    for value in env.unwrapped.get_state()["scene"].values():
        h.update(np.ascontiguousarray(np.asarray(value)).tobytes())
    env.close()
    return h.hexdigest()


def main() -> None:
    digests = {env_id: rollout_digest(env_id) for env_id in shapeservo_gym.ENV_IDS}
    if "--write" in sys.argv:
        GOLDEN_PATH.write_text(json.dumps(digests, indent=2) + "\n")
        print(f"wrote {GOLDEN_PATH}")
    else:
        print(json.dumps(digests, indent=2))


if __name__ == "__main__":
    main()
