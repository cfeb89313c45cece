"""Render each object at its start and at its goal (the README's gallery).

    shapeservo render --out docs/images --seed 0

(``python scripts/render_objects.py`` takes the same options.) The goal frame is reached by driving the grippers
to the goal's recorded gripper poses (privileged information used only for this picture); green is the current
contour, red the target. Writes <out>/<Object>.png.

    shapeservo render --pixels --out docs/images --seed 0

writes instead one grid, <out>/pixels_objects.png: per object the pixel observation at the start
(``obs_mode="pixels"``, 96 x 96 RGB, the env's own array) beside the goal image (``info["goal_pixels"]``),
each enlarged 3 x without interpolation so that its pixels show.
"""

from __future__ import annotations

import argparse
import math

import cv2
import gymnasium as gym
import numpy as np

import shapeservo_gym
from baselines.cli import options

#: Enlargement of the pixel observations in the ``--pixels`` grid (nearest neighbour).
PIXEL_ZOOM = 3


def drive_to_goal_poses(env: gym.Env) -> dict:
    """Step the env with a constant velocity that brings the grippers to the goal's poses."""
    unwrapped = env.unwrapped
    info = {"gripper_poses": unwrapped.scene.gripper_poses()}
    delta = (unwrapped.goal.gripper_poses - info["gripper_poses"]).reshape(6)
    steps = max(
        1, math.ceil(np.max(np.abs(delta) / (0.8 * unwrapped.velocity_limits)) / unwrapped.control_dt)
    )
    action = unwrapped.velocity_to_action(delta / (steps * unwrapped.control_dt))
    for _ in range(steps):
        *_, info = env.step(action)
    for _ in range(unwrapped.goal_config.settle_steps):
        *_, info = env.step(np.zeros(6, dtype=np.float32))
    return info


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo render`` / ``scripts/render_objects.py``."""
    options.add_out(parser, "docs/images", "folder of the images")
    parser.add_argument("--seed", type=options.non_negative_int, default=0, help="task seed (default 0)")
    options.add_objects(parser, list(shapeservo_gym.OBJECT_NAMES), "objects to render (default: all six)")
    parser.add_argument(
        "--pixels",
        action="store_true",
        help="write instead one grid of the pixel observations (obs_mode='pixels', 96 x 96 RGB) at the start and "
        "of the goal images, <out>/pixels_objects.png",
    )


def pixel_grid(names: list[str], seed: int, columns: int = 2) -> np.ndarray:
    """An RGB grid: per object its start pixel observation and its goal image, enlarged, labelled."""
    cells = []
    for name in names:
        env = gym.make(shapeservo_gym.resolve_env_id(name), obs_mode="pixels")
        obs, info = env.reset(seed=seed)
        env.close()
        start, goal = (
            cv2.resize(im, None, fx=PIXEL_ZOOM, fy=PIXEL_ZOOM, interpolation=cv2.INTER_NEAREST)
            for im in (obs["pixels"], info["goal_pixels"])
        )
        h, w = start.shape[:2]
        cell = np.full((h + 34, 2 * w + 6, 3), 255, np.uint8)
        cell[34:, :w], cell[34:, w + 6 :] = start, goal
        cv2.putText(cell, f"{name}: start | goal", (4, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (20, 20, 20), 1, cv2.LINE_AA)
        cells.append(cell)
    cells += [np.full_like(cells[0], 255)] * (-len(cells) % columns)
    ch, cw = cells[0].shape[:2]
    gap = 16
    rows = -(-len(cells) // columns)
    grid = np.full((rows * ch + (rows - 1) * gap, columns * cw + (columns - 1) * gap, 3), 255, np.uint8)
    for k, cell in enumerate(cells):
        i, j = divmod(k, columns)
        grid[i * (ch + gap) : i * (ch + gap) + ch, j * (cw + gap) : j * (cw + gap) + cw] = cell
    return grid


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> None:
    """Write one image per object (``--pixels``: one grid of their pixel observations)."""
    args.out.mkdir(parents=True, exist_ok=True)
    if args.pixels:
        path = args.out / "pixels_objects.png"
        cv2.imwrite(str(path), cv2.cvtColor(pixel_grid(list(args.objects), args.seed), cv2.COLOR_RGB2BGR))
        print(f"wrote {path}")
        return
    for name in args.objects:
        env_id = shapeservo_gym.resolve_env_id(name)
        env = gym.make(env_id, render_mode="rgb_array", max_episode_steps=10_000)
        _, info = env.reset(seed=args.seed)
        start = env.render()
        e0 = info["shape_error"]
        info = drive_to_goal_poses(env)
        goal = env.render()
        env.close()
        for frame, text in (
            (start, f"{name}: start, ||e1|| = {e0:.3f}"),
            (goal, f"at goal poses, ||e1|| = {info['shape_error']:.3f}"),
        ):
            cv2.putText(frame, text, (12, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (20, 20, 20), 2, cv2.LINE_AA)
        both = np.concatenate([start, np.full((480, 8, 3), 255, np.uint8), goal], axis=1)
        path = args.out / f"{name}.png"
        cv2.imwrite(str(path), cv2.cvtColor(both, cv2.COLOR_RGB2BGR))
        print(f"wrote {path}")
