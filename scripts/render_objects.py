"""Render each object at its start and at its goal (the README's gallery).

    python scripts/render_objects.py --out docs/images --seed 0

The goal frame is reached by driving the grippers to the goal's recorded gripper poses (privileged
information used only for this picture); green is the current contour, red the target.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import cv2
import gymnasium as gym
import numpy as np

import shapeservo_gym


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


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("docs/images"))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for name, env_id in zip(shapeservo_gym.OBJECT_NAMES, shapeservo_gym.ENV_IDS):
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


if __name__ == "__main__":
    main()
