"""Measure what each feature set's thresholds rest on (docs/feature_sets.md has the output and the rule).

    python scripts/calibrate_feature_sets.py              # noise floors, goal distances, thresholds
    python scripts/calibrate_feature_sets.py --stability  # also: frame-to-frame jumps along pose-servo paths

Noise floor: for each object and seed (0-9 by default), the default env (the paper's features: the same starts
for every feature set) is reset and its resting outline shifted by 32 uniform sub-pixel offsets; the floor is the
norm of the per-component standard deviation of the features on the image path
(:func:`shapeservo_gym.envs.observation.feature_noise_floor`, as ``scripts/noise_floor.py`` for the README).
Also: the image path against the exact outline (norm of the difference), and the distance between each
episode's start and goal contours in the set's features. The rule that gave the paper's set its thresholds
(success tolerance 0.03, about four times the largest per-object median floor; goal noise floor 1/3 and goal
distance 8/3 of the tolerance) is applied to every set: ``rule tol`` is 4 times the largest median floor,
rounded up to a multiple of 0.005.

``--stability``: the pose servo (an oracle) drives each of 12 tuning tasks per object (seeds 2000-2011) from start
to goal; per feature set, the largest per-step feature change ``||s_k - s_{k-1}||`` and, for ``fourier``, the
number of frames where the 180 degree choice (``c2 >= 0``) flipped (even harmonics closer to minus the previous
ones) and, for ``points``, where the start point moved more than 10 px in one step; and the same for two rules
that were rejected: ``a2 >= 0`` for the Fourier choice, the rightmost crossing of the horizontal line through the
centroid for the points' start.
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import shapeservo_gym
from shapeservo_gym.envs.observation import ContourObserver, feature_noise_floor
from shapeservo_gym.feature_sets import canonical_contour, make_feature_set

#: (name, params) measured; the first of each name is its default.
CONFIGS: list[tuple[str, dict]] = [
    ("moments", {}),
    ("moments_reflection", {}),
    ("fourier", {}),
    ("fourier", {"harmonics": 4}),
    ("fourier", {"harmonics": 16}),
    ("fourier", {"harmonics": 32}),
    ("points", {}),
    ("points", {"n_points": 16}),
    ("points", {"n_points": 64}),
]


def _label(name: str, params: dict) -> str:
    return name + ("" if not params else "(" + ", ".join(f"{k}={v}" for k, v in params.items()) + ")")


def measure(seeds: int) -> dict[str, dict[str, dict[str, list[float]]]]:
    """``out[label][object] = {"floor": [...], "gap": [...], "distance": [...]}`` over the seeds."""
    sets = {_label(n, p): make_feature_set(n, p) for n, p in CONFIGS}
    out: dict = {label: {} for label in sets}
    for name, env_id in zip(shapeservo_gym.OBJECT_NAMES, shapeservo_gym.ENV_IDS):
        env = gym.make(env_id).unwrapped
        image = {k: ContourObserver(env.camera_config, "image", features=fs) for k, fs in sets.items()}
        exact = {k: ContourObserver(env.camera_config, "geometric", features=fs) for k, fs in sets.items()}
        rows = {k: {"floor": [], "gap": [], "distance": []} for k in sets}
        for seed in range(seeds):
            _, info = env.reset(seed=seed)
            outline = env.scene.outline()
            shifts = np.random.default_rng(seed).uniform(0.0, 1.0, (32, 2))
            for k, fs in sets.items():
                rows[k]["floor"].append(feature_noise_floor(image[k], outline, shifts))
                gap = image[k].observe(outline)[1] - exact[k].observe(outline)[1]
                rows[k]["gap"].append(float(np.linalg.norm(gap)))
                start, goal = fs(info["contour"], env.observer.image_size), fs(info["goal_contour"], (640, 480))
                rows[k]["distance"].append(float(np.linalg.norm(start - goal)))
        for k in sets:
            out[k][name] = rows[k]
        env.close()
    return out


def report(out: dict) -> None:
    objects = shapeservo_gym.OBJECT_NAMES
    print("### Noise floor at rest, image path (median over seeds; max in brackets)\n")
    print("| feature set | dim | " + " | ".join(objects) + " | 4 x max median | rule tol |")
    print("|---|---|" + "---|" * len(objects) + "---|---|")
    for label, per in out.items():
        fs = make_feature_set(*next((n, p) for n, p in CONFIGS if _label(n, p) == label))
        med = [float(np.median(per[o]["floor"])) for o in objects]
        cells = [f"{m:.4f} ({max(per[o]['floor']):.4f})" for m, o in zip(med, objects)]
        rule = math.ceil(4 * max(med) / 0.005 - 1e-9) * 0.005
        print(f"| {label} | {fs.dim} | " + " | ".join(cells) + f" | {4 * max(med):.4f} | {rule:.3f} |")
    print("\n### Image path against the exact outline, ||s_image - s_exact|| (median over seeds)\n")
    print("| feature set | " + " | ".join(objects) + " |")
    print("|---|" + "---|" * len(objects))
    for label, per in out.items():
        print(f"| {label} | " + " | ".join(f"{np.median(per[o]['gap']):.4f}" for o in objects) + " |")
    print("\n### Thresholds shipped, and the default tasks' start-to-goal distances in each set\n")
    print(
        "| feature set | success_tolerance | max_noise_floor | min_feature_distance | "
        "start-goal distance, median (min) | starts with floor > max_noise_floor |"
    )
    print("|---|---|---|---|---|---|")
    for label, per in out.items():
        fs = make_feature_set(*next((n, p) for n, p in CONFIGS if _label(n, p) == label))
        dist = np.concatenate([per[o]["distance"] for o in objects])
        floors = np.concatenate([per[o]["floor"] for o in objects])
        above = int(np.sum(floors > fs.max_noise_floor))
        print(
            f"| {label} | {fs.success_tolerance:.4g} | {fs.max_noise_floor:.4g} | {fs.min_feature_distance:.4g} | "
            f"{np.median(dist):.3f} ({dist.min():.3f}) | {above} / {floors.size} |"
        )


def _rightmost_crossing(contour: np.ndarray) -> np.ndarray:
    """A rejected start rule for "points": the rightmost crossing of the horizontal line through the centroid."""
    c = canonical_contour(contour)
    nxt = np.roll(c, -1, axis=0)
    seg = np.hypot(*(nxt - c).T)
    vb = float(seg @ (0.5 * (c[:, 1] + nxt[:, 1])) / seg.sum())
    above = c[:, 1] >= vb
    k = np.flatnonzero(above != np.roll(above, -1))
    f = (vb - c[k, 1]) / (nxt[k, 1] - c[k, 1])
    u = c[k, 0] + f * (nxt[k, 0] - c[k, 0])
    return np.array([u.max(), vb])


def stability(tasks: int = 12) -> None:
    from baselines.controllers.oracles import PoseServo

    sets = {_label(n, p): make_feature_set(n, p) for n, p in CONFIGS if not p}
    print("\n### Along pose-servo paths (12 tuning tasks per object): largest step ||s_k - s_{k-1}||, jumps\n")
    print(
        "| object | frames | " + " | ".join(sets) + " | fourier c2 flips (largest) | points start jumps > 10 px | "
        "rejected: a2 >= 0 flips (largest) | rejected: rightmost-crossing start jumps (largest, px) |"
    )
    print("|---|---|" + "---|" * len(sets) + "---|---|---|---|")
    for name, env_id in zip(shapeservo_gym.OBJECT_NAMES, shapeservo_gym.ENV_IDS):
        env = gym.make(env_id)
        frames, steps = 0, {k: 0.0 for k in sets}
        flips, flip_size, jumps = 0, 0.0, 0
        alt_flips, alt_size, alt_jumps, alt_jump = 0, 0.0, 0, 0.0
        harmonics = sets["fourier"].harmonics
        even_slices = [slice(1 + 4 * j, 5 + 4 * j) for j in range(0, harmonics - 1, 2)]  # n = 2, 4, ...
        for seed in range(2000, 2000 + tasks):
            obs, info = env.reset(seed=seed)
            policy = PoseServo(env)
            prev: dict = {}
            for _ in range(120):
                contour = info["contour"]
                feats = {k: fs(contour, (640, 480)) for k, fs in sets.items()}
                even = np.concatenate([feats["fourier"][sl] for sl in even_slices])
                alt_even = even if feats["fourier"][1] >= 0.0 else -even  # the a2 >= 0 choice instead
                crossing = _rightmost_crossing(contour)
                if prev:
                    for k in sets:
                        steps[k] = max(steps[k], float(np.linalg.norm(feats[k] - prev[k])))
                    if np.linalg.norm(even + prev["even"]) < np.linalg.norm(even - prev["even"]):
                        flips += 1
                        flip_size = max(flip_size, float(np.linalg.norm(feats["fourier"] - prev["fourier"])))
                    moved = np.hypot(*((feats["points"][:2] - prev["points"][:2]) * np.array([320.0, 240.0])))
                    jumps += int(moved > 10.0)
                    if np.linalg.norm(alt_even + prev["alt_even"]) < np.linalg.norm(alt_even - prev["alt_even"]):
                        alt_flips += 1
                        alt_size = max(alt_size, float(np.linalg.norm(alt_even - prev["alt_even"])))
                    step = float(np.hypot(*(crossing - prev["crossing"])))
                    alt_jumps += int(step > 10.0)
                    alt_jump = max(alt_jump, step)
                prev = {**feats, "even": even, "alt_even": alt_even, "crossing": crossing}
                frames += 1
                action, _ = policy.predict(obs)
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
        env.close()
        cells = " | ".join(f"{steps[k]:.3f}" for k in sets)
        print(
            f"| {name} | {frames} | {cells} | {flips} ({flip_size:.3f}) | {jumps} | {alt_flips} ({alt_size:.3f}) | "
            f"{alt_jumps} ({alt_jump:.0f}) |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--stability", action="store_true")
    args = parser.parse_args()
    report(measure(args.seeds))
    if args.stability:
        stability()


if __name__ == "__main__":
    main()
