"""The project's main job: objects x controllers x seeds, scored and written to a results folder.

``run_evaluation`` runs every (object, controller, seed) episode through
:func:`baselines.evaluation.run_episode` in a process pool, then writes ``metrics.csv``, one Markdown
table per object, the figures, and optionally a ``results.md`` report (as ``docs/results.md``).
"""

from __future__ import annotations

import json
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import shapeservo_gym
from baselines import reporting
from baselines.controllers import CONTROLLERS
from baselines.evaluation import EVAL_ENV_KWARGS, run_episode, task_seeds
from shapeservo_gym import object_name

PAPER_RANKING = ("FTSMC", "LSMC", "RLS", "LKF")


def _episode_job(job: tuple[str, str, int, int]) -> dict[str, Any]:
    env_id, name, seed, oracle_every = job
    env = gym.make(env_id, **EVAL_ENV_KWARGS)
    policy = CONTROLLERS[name].from_env(env)
    t0 = time.perf_counter()
    record = run_episode(env, policy, seed, policy_name=name, oracle_every=oracle_every)
    wall = time.perf_counter() - t0
    env.close()
    row = record.summary()
    row["wall_s"] = wall
    return {"row": row, "curves": record.curves()}


def feature_motion(env_id: str = "ShapeServo/ElasticCable-v0", n_shapes: int = 100, seed: int = 0) -> np.ndarray:
    """Features of ``n_shapes`` shapes along a slow continuous two-gripper motion (paper Sect. VI-A)."""
    env = gym.make(env_id, max_episode_steps=100_000)
    env.reset(seed=seed)
    feats = []
    for k in range(n_shapes * 3):
        phase = 2 * np.pi * k / (n_shapes * 3)
        action = np.array(
            [
                0.6 * np.cos(phase),
                0.4 * np.sin(phase),
                0.5 * np.sin(2 * phase),
                -0.6 * np.cos(phase),
                0.4 * np.cos(phase),
                -0.5 * np.sin(phase),
            ],
            dtype=np.float32,
        )
        _, _, terminated, _, info = env.step(action)
        if k % 3 == 0:
            feats.append(info["features"])
        if terminated and info["failure"] is not None:
            break
    env.close()
    return np.array(feats)


def embed(features: np.ndarray, seed: int = 0) -> tuple[np.ndarray, str]:
    """2-D t-SNE (scikit-learn) of the feature vectors, as in the paper's Fig. 44."""
    from sklearn.manifold import TSNE

    perplexity = min(30.0, max(5.0, (len(features) - 1) / 3))
    return TSNE(n_components=2, perplexity=perplexity, random_state=seed, init="pca").fit_transform(features), "t-SNE"


def ranking_text(stats: dict, objects: list[str], policies: list[str]) -> str:
    """Compare the measured ranking (by mean IAE, then success) with the paper's claim."""
    lines = [
        "| object | ranking by mean IAE (best first) | best success rate | paper's order holds |",
        "|---|---|---|---|",
    ]
    holds = 0
    for env_id in objects:
        present = [p for p in policies if (env_id, p) in stats]
        order = sorted(present, key=lambda p: stats[(env_id, p)]["IAE"][0])
        top = max(stats[(env_id, p)]["success"][0] for p in present)
        best = ", ".join(p for p in present if stats[(env_id, p)]["success"][0] == top)
        paper = [p for p in PAPER_RANKING if p in present]
        top_two = order[:2] == paper[:2]
        holds += top_two
        lines.append(
            f"| {object_name(env_id)} | {' < '.join(order)} | {best} "
            f"({top:.0%}) | {'yes' if top_two else 'no'} |"
        )
    lines.append("")
    lines.append(f"The paper's top two (FTSMC best, LSMC second, by IAE) hold on {holds} of {len(objects)} objects.")
    ranks = {p: [] for p in policies}
    for env_id in objects:
        present = [p for p in policies if (env_id, p) in stats]
        for r, p in enumerate(sorted(present, key=lambda p: stats[(env_id, p)]["IAE"][0]), start=1):
            ranks[p].append(r)
    mean_rank = {p: float(np.mean(r)) for p, r in ranks.items() if r}
    success = {p: float(np.mean([stats[(e, p)]["success"][0] for e in objects if (e, p) in stats])) for p in mean_rank}
    order = sorted(mean_rank, key=mean_rank.get)
    lines.append("")
    lines.append(
        "Mean IAE rank over the objects (1 = best) and mean success rate: "
        + ", ".join(f"{p} {mean_rank[p]:.2f} ({success[p]:.0%})" for p in order)
        + "."
    )
    if {"RLS", "LKF"} <= set(mean_rank):
        iae = {p: np.mean([stats[(e, p)]["IAE"][0] for e in objects if (e, p) in stats]) for p in ("RLS", "LKF")}
        gap = abs(iae["RLS"] - iae["LKF"]) / max(iae["RLS"], iae["LKF"])
        lines.append(f"RLS and LKF differ by {gap:.0%} in mean IAE over the objects.")
    verdict = "reproduces" if order[:2] == [p for p in PAPER_RANKING if p in mean_rank][:2] else "does not reproduce"
    lines.append(f"On mean rank the paper's ordering (FTSMC, then LSMC, then RLS and LKF alike) {verdict} here.")
    return "\n".join(lines)


def discussion(stats: dict, objects: list[str], policies: list[str]) -> str:
    """Reading of the ranking; every number in it comes from ``stats``."""
    success = {p: float(np.mean([stats[(e, p)]["success"][0] for e in objects if (e, p) in stats])) for p in policies}
    iae = {p: float(np.mean([stats[(e, p)]["IAE"][0] for e in objects if (e, p) in stats])) for p in policies}
    best_success = max(success, key=success.get)
    best_iae = min(iae, key=iae.get)
    return (
        "Reading the numbers. All four methods share the exploratory Jacobian initialisation (identical motions, "
        "counted in T_max, t_d and the IAE), the derivative filters and the damped pseudo-inverse, so the "
        "differences come from the laws and the estimators alone. The paper's claim concerns convergence speed; "
        "here the log-Hu features carry image noise (0.002-0.008, see the README) and the box and the wallet have "
        "grasp-constrained directions, so robustness to a poor Jacobian estimate decides as much as the rate. "
        f"The most robust method is {best_success} (mean success {success[best_success]:.0%} over the objects); "
        f"the lowest mean IAE is {best_iae}'s ({iae[best_iae]:.3f}). The IAE integrates the whole 15 s horizon, "
        "including the shared exploration and whatever chatter follows the first success, so it separates the "
        "methods less than the success rate and T_max do. The Jacobian errors against the oracle are large for "
        "every method: the oracle is a one-step central difference of a dynamic, damped object (a probe over "
        "several steps gives a different matrix) and the s1..s7 rows of the log-Hu features are steep and "
        "noisy, so that column is a coarse comparison between estimators rather than an absolute accuracy."
    )


def run_evaluation(
    out: Path,
    objects: list[str] | None = None,
    controllers: list[str] | None = None,
    n_seeds: int = 10,
    workers: int | None = None,
    oracle_every: int = 30,
    report: Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the suite and write ``out/``; return ``{"rows": ..., "stats": ..., "wall_s": ...}``."""
    objects = objects or list(shapeservo_gym.ENV_IDS)
    controllers = controllers or list(CONTROLLERS)
    unknown = sorted(set(controllers) - set(CONTROLLERS))
    if unknown:
        raise ValueError(f"unknown controller(s) {unknown}; known: {sorted(CONTROLLERS)}")
    for env_id in objects:
        gym.spec(env_id)
    seeds = task_seeds(n_seeds)
    jobs = [(env_id, name, seed, oracle_every) for env_id in objects for name in controllers for seed in seeds]
    workers = workers or os.cpu_count() or 1
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        iterator = pool.map(_episode_job, jobs, chunksize=1)
        for res in tqdm(iterator, total=len(jobs), desc="episodes", disable=not progress):
            results.append(res)
    wall = time.perf_counter() - t0
    rows = [r["row"] for r in results]
    reporting.write_csv(rows, out / "metrics.csv")
    stats = reporting.aggregate(rows)
    tables = {}
    for env_id in objects:
        name = object_name(env_id)
        tables[env_id] = reporting.markdown_table(env_id, stats, controllers)
        (out / f"table_{name}.md").write_text(f"### {env_id}\n\n{tables[env_id]}\n")
        episodes = {
            r["row"]["policy"]: r["curves"]
            for r in results
            if r["row"]["env_id"] == env_id and r["row"]["seed"] == seeds[0]
        }
        reporting.plot_error_curves(env_id, episodes, out / f"errors_{name}.png")
        reporting.plot_contour_trajectories(env_id, episodes, out / f"contours_{name}.png")
    feats = feature_motion()
    embedding, method = embed(feats)
    reporting.plot_feature_profiles(feats, embedding, method, out / "feature_profiles.png")
    meta = {"wall_s": wall, "workers": workers, "n_seeds": n_seeds, "seeds": seeds, "machine": machine()}
    (out / "run.json").write_text(json.dumps(meta, indent=2))
    if report is not None:
        write_report(report, out, objects, controllers, stats, tables, meta)
    return {"rows": rows, "stats": stats, "wall_s": wall}


def machine() -> str:
    """A one-line description of this machine."""
    impl = f"{platform.python_implementation()} {platform.python_version()}"
    return f"{platform.machine()}, {os.cpu_count()} cores, {impl}"


def write_report(path: Path, out: Path, objects, controllers, stats, tables, meta) -> None:
    """``results.md``: the six tables, the main figures and the ranking against the paper."""
    rel = os.path.relpath(out, path.parent)
    parts = [
        "# Results: reference controllers on the six objects",
        "",
        f"Generated by `python scripts/evaluate.py --seeds {meta['n_seeds']} --out {out} --report {path}` "
        f"on {meta['machine']}, {meta['n_seeds']} task seeds per object (seeds {meta['seeds'][0]}-"
        f"{meta['seeds'][-1]}), wall time {meta['wall_s']:.0f} s with {meta['workers']} workers. "
        "Do not edit by hand: rerun the command.",
        "",
        "Each cell is mean ± std over seeds; t_d and t_s are averaged over the episodes that reach them "
        "(count in brackets when not all). The Jacobian error is the median over the episode of "
        "||J_hat - J_true||_F / ||J_true||_F against the environment's finite-difference oracle.",
        "",
        "## Ranking against the paper",
        "",
        ranking_text(stats, objects, controllers),
        "",
        discussion(stats, objects, controllers),
        "",
    ]
    for env_id in objects:
        name = object_name(env_id)
        parts += [
            f"## {name}",
            "",
            tables[env_id],
            "",
            f"![errors]({rel}/errors_{name}.png)",
            "",
            f"![contours]({rel}/contours_{name}.png)",
            "",
        ]
    parts += ["## Feature profiles", "", f"![features]({rel}/feature_profiles.png)", ""]
    path.write_text("\n".join(parts))
