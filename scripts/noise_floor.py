"""Measure the feature noise floor at rest, image path, per object (README table).

    python scripts/noise_floor.py --seeds 5

For each object and seed, the env is reset and its resting outline is shifted by 32 uniform sub-pixel
offsets; the noise floor is the norm of the per-component standard deviation of the 10-D features
(:func:`shapeservo_gym.envs.observation.feature_noise_floor`). Also reported: the distance between the
image-path and geometric-path features of the same resting shape. Medians over seeds.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import shapeservo_gym
from shapeservo_gym.envs.observation import ContourObserver, feature_noise_floor


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    print("| object | noise floor at rest, image path (median) | image vs geometric (median) |")
    print("|---|---|---|")
    for name, env_id in zip(shapeservo_gym.OBJECT_NAMES, shapeservo_gym.ENV_IDS):
        env = gym.make(env_id).unwrapped
        floors, gaps = [], []
        for seed in range(args.seeds):
            env.reset(seed=seed)
            outline = env.scene.outline()
            shifts = np.random.default_rng(seed).uniform(0.0, 1.0, (32, 2))
            floors.append(feature_noise_floor(env.observer, outline, shifts))
            geometric = ContourObserver(env.camera_config, "geometric").observe(outline)[1]
            gaps.append(np.linalg.norm(env.observer.observe(outline)[1] - geometric))
        print(f"| {name} | {np.median(floors):.4f} | {np.median(gaps):.4f} |")
        env.close()


if __name__ == "__main__":
    main()
