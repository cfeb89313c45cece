"""Measure the feature noise floor at rest, image path, per object (README table).

    shapeservo noise-floor --seeds 5

(``python scripts/noise_floor.py`` takes the same options.) For each object and seed, the env is reset and its
resting outline is shifted by 32 uniform sub-pixel offsets; the noise floor is the norm of the per-component
standard deviation of the 10-D features (:func:`shapeservo_gym.envs.observation.feature_noise_floor`). Also
reported: the distance between the image-path and geometric-path features of the same resting shape. Medians over
seeds 0, 1, ...; prints a Markdown table.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import shapeservo_gym
from baselines.cli import options
from shapeservo_gym.envs.observation import ContourObserver, feature_noise_floor


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo noise-floor`` / ``scripts/noise_floor.py``."""
    options.add_seeds(parser, 5, "resting starts per object (seeds 0, 1, ...)")
    options.add_objects(parser, list(shapeservo_gym.OBJECT_NAMES), "objects to measure (default: all six)")


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> None:
    """Print the noise-floor table."""
    print("| object | noise floor at rest, image path (median) | image vs geometric (median) |")
    print("|---|---|---|")
    for name in args.objects:
        env_id = shapeservo_gym.resolve_env_id(name)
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
