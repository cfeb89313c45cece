"""Score controller settings on the *tuning* tasks (seeds 2000+), never the reporting ones (1000+).

The measurements quoted in the controllers' docstrings (hold band, FTSMC's phi1) come from this command:

    shapeservo tune --controllers FTSMC --seeds 12                  # the defaults
    shapeservo tune --controllers FTSMC --seeds 12 --kwargs '{"phi1": 0.1}'
    shapeservo tune --seeds 12 --kwargs '{"hold_band": 0, "release_band": 0}'  # all four
    shapeservo tune --controllers FTSMC RLS --seeds 12 --oracle-j0   # J(0) from the oracle
    shapeservo tune --controllers FTSMC --seeds 24 --oracle-refresh 30   # the law on the oracle J: the estimator's gap
    shapeservo tune --seeds 48 --contour-source geometric   # noise-free features on the same tasks
    shapeservo tune --seeds 96 --generic --kwargs '{"exploration_pause": 6}'   # without the per-object options
    shapeservo tune --seeds 96 --first-seed 96     # 96 other tuning tasks: check a choice made on the first 96
    shapeservo tune --seeds 96 --kwargs '{"hold_lead": 0}'   # without the hold's lead

(``python scripts/tune_controllers.py`` takes the same options.) Per object and controller: reached and held
rates, the median share of saturated steps after the first reach, the median and 90th percentile of the final
contour distance (px), and the seeds not held; prints a Markdown table. ``--csv FILE`` also writes every
episode's metrics, so that two settings compare task by task: ``python -m baselines.held_changes A.csv B.csv``.
One job per tuning task (object, seed): the task is drawn once and every policy runs on it (the env's task
cache restores it for each, bit for bit).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import shapeservo_gym
from baselines.cli import options
from baselines.controllers import CONTROLLERS
from baselines.controllers.oracles import ORACLES, law_on_oracle_jacobian
from baselines.evaluation import EVAL_ENV_KWARGS, run_episode, tuning_seeds
from baselines.jobs import map_jobs
from baselines.markdown import md_table
from baselines.reporting import write_csv

POLICIES = {**CONTROLLERS, **ORACLES}


def _job(job: tuple[str, tuple[str, ...], int, dict, dict, bool, int, bool]) -> list[dict[str, Any]]:
    """One tuning task: every policy's episode on one env (the task drawn once, then restored by its cache)."""
    env_id, names, seed, options_, env_kwargs, oracle_j0, oracle_refresh, generic = job
    env = gym.make(env_id, **EVAL_ENV_KWARGS, **env_kwargs)
    rows = []
    try:
        for name in names:
            # --generic: the controllers without their per-object exploration options (the oracles have none)
            kwargs = {**options_, "object_defaults": False} if generic and name in CONTROLLERS else options_
            if oracle_refresh:  # a diagnosis, not a controller: the law on the simulator's J, no estimator
                policy = law_on_oracle_jacobian(POLICIES[name]).from_env(env, refresh=oracle_refresh, **kwargs)
            elif oracle_j0:  # a diagnosis: J(0) from the simulator, no exploration, then the estimator
                env.reset(seed=seed)
                j0 = env.unwrapped.deformation_jacobian(method="quasi_static")
                policy = POLICIES[name].from_env(env, **{**kwargs, "initial_jacobian": j0})
            else:
                policy = POLICIES[name].from_env(env, **kwargs)
            rows.append(run_episode(env, policy, seed, policy_name=name).summary())
    finally:
        env.close()
    return rows


def _json_object(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not JSON ({exc}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object such as '{{\"phi1\": 0.1}}', got {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo tune`` / ``scripts/tune_controllers.py``."""
    parser.add_argument("--controllers", nargs="+", choices=sorted(POLICIES), default=list(CONTROLLERS),
                        metavar="NAME", help=f"policies, of {', '.join(sorted(POLICIES))} (default: the four "
                        "controllers)")
    options.add_objects(parser, list(shapeservo_gym.OBJECT_NAMES), "objects (default: all six)")
    options.add_seeds(parser, 12, "tuning tasks per object (2000, 2001, ...)", high=options.MAX_SEEDS)
    parser.add_argument("--first-seed", type=options.non_negative_int, default=0, metavar="K",
                        help="start at the tuning seed 2000 + K (default 0): check a choice made on the first K "
                        "tuning tasks on others")
    parser.add_argument("--generic", action="store_true",
                        help="build the controllers without their per-object exploration options "
                        "(`from_env(env, object_defaults=False)`, baselines.controllers.object_defaults)")
    parser.add_argument("--kwargs", type=_json_object, default={}, metavar="JSON",
                        help="controller options, as a JSON object (default {})")
    parser.add_argument("--difficulty", choices=("default", "hard"), default="default",
                        help="goal difficulty (default default)")
    parser.add_argument("--features", default="moments", help="env feature set (default moments)")
    parser.add_argument("--contour-source", choices=("image", "geometric"), default="image",
                        help="diagnosis: the env's contour source; geometric reads the exact outline, without the "
                        "image pipeline and its pixel noise, on the same tasks (default image)")
    options.add_workers(parser, None)
    parser.add_argument("--oracle-j0", action="store_true",
                        help="diagnosis: start the controllers from the quasi-static oracle Jacobian, no exploration")
    parser.add_argument("--oracle-refresh", type=options.non_negative_int, default=0, metavar="N",
                        help="diagnosis: run each controller's law on the quasi-static oracle Jacobian, refreshed "
                        "every N steps, instead of its estimate (0: off; default 0)")
    parser.add_argument("--csv", type=Path, default=None, metavar="FILE",
                        help="also write every episode's metrics (one row per object, policy and seed, with "
                        "condition, difficulty and features columns), which `python -m baselines.held_changes "
                        "BEFORE.csv AFTER.csv` compares task by task")


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> None:
    """Run the tuning episodes of ``args`` and print the table."""
    if (args.oracle_j0 or args.oracle_refresh) and set(args.controllers) & set(ORACLES):
        parser.error("--oracle-j0 and --oracle-refresh change the controllers' Jacobian; the oracles "
                     f"{sorted(set(args.controllers) & set(ORACLES))} have none: leave them out")
    env_kwargs = {"goal_difficulty": args.difficulty, "features": args.features}
    if args.contour_source != "image":  # the default image path stays out of the env options (and the csv)
        env_kwargs["contour_source"] = args.contour_source
    if args.first_seed + args.seeds > options.MAX_SEEDS:
        parser.error(f"--first-seed {args.first_seed} with --seeds {args.seeds} runs past the tuning seeds "
                     f"({options.MAX_SEEDS} in all)")
    names = tuple(args.controllers)
    seeds = tuning_seeds(args.seeds, args.first_seed)
    jobs = [
        (shapeservo_gym.resolve_env_id(obj), names, seed, args.kwargs, env_kwargs, args.oracle_j0, args.oracle_refresh,
         args.generic)
        for obj in args.objects
        for seed in seeds
    ]
    t0 = time.perf_counter()
    results = [row for rows in map_jobs(_job, jobs, workers=args.workers, progress=False) for row in rows]
    print(f"{len(results)} episodes on the tuning seeds {seeds[0]}-{seeds[-1]}, options {args.kwargs}"
          f"{' (generic: no per-object exploration options)' if args.generic else ''}, {env_kwargs}, "
          f"{time.perf_counter() - t0:.0f} s")
    if args.csv is not None:
        condition = f"{args.difficulty}/{args.features}"
        for row in results:
            row.update(condition=condition, difficulty=args.difficulty, features=args.features,
                       object=shapeservo_gym.object_name(row["env_id"]))  # fmt: skip
        write_csv(results, args.csv)
        print(f"wrote {args.csv}")
    table = []
    for obj in args.objects:
        for name in args.controllers:
            env_id = shapeservo_gym.resolve_env_id(obj)
            rows = [r for r in results if r["env_id"] == env_id and r["policy"] == name]
            shares = [r["saturation_share"] for r in rows if r.get("saturation_share") is not None]
            cd = np.array([r["final_contour_distance"] for r in rows])
            table.append([
                obj, name, f"{np.mean([r['reached'] for r in rows]):.0%}",
                f"{np.mean([r['held'] for r in rows]):.0%}",
                f"{np.median(shares) if shares else float('nan'):.0%}",
                f"{np.median(cd):.1f}, {np.percentile(cd, 90):.1f}", f"{[r['seed'] for r in rows if not r['held']]}",
            ])  # fmt: skip
    header = ["object", "policy", "reached", "held", "saturated after reach (median)", "contour px (median, p90)",
              "not held"]  # fmt: skip
    print(md_table(header, table))
