"""The RL study on Ray Tune: each (algorithm, object, seed) training run is one Tune trial, one CPU each.

:func:`run_study` is what ``shapeservo study --backend ray`` runs. A trial is the function trainable
:func:`train_trial`: it runs the same ``shapeservo train`` process as the local backend
(:func:`baselines.cli.study.run_one`: finished runs are skipped, interrupted ones resume from their newest
checkpoint), so both backends write the same run folders, and the same seeds give the same models.

The Tune experiment lives in ``<out>/_ray_tune/study-<grid digest>/``: a study called again with the same grid and
budgets restores it (``Tuner.restore``): trials that finished are not run again, unfinished and failed ones run
(and their training resumes from its checkpoints). A changed grid or budget is a new experiment; its runs that
are already trained are still skipped by :func:`~baselines.cli.study.run_one`.

``address=None`` starts a local Ray with ``jobs`` CPUs; an address connects to that cluster, where at most ``jobs``
trials run at once. On a cluster, ``out`` must be a folder that every node sees at the same path (a shared file
system), and every node needs the project installed (the ``ray`` and ``rl`` extras). Needs the ``ray`` extra.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path
from typing import Any

from baselines.jobs import ray_session

#: The folder under ``--out`` that holds the Tune experiments (not a run folder: ``find_runs`` skips it).
TUNE_DIR = "_ray_tune"
#: The study's options that a trial needs (see :func:`baselines.cli.study.command`).
TRIAL_ARGS = ("out", "steps", "eval_freq", "eval_seeds")

Job = tuple[str, str, int]


def experiment_name(jobs: list[Job], trial_args: dict[str, Any]) -> str:
    """``study-<digest>``: one name per grid and budget, so that the same study restores its experiment."""
    text = json.dumps({"jobs": [list(j) for j in jobs], "args": trial_args}, sort_keys=True)
    return "study-" + hashlib.sha256(text.encode()).hexdigest()[:12]


def train_trial(config: dict[str, Any]) -> None:
    """The Tune trainable: train the run ``config["job"]`` with the study options ``config["args"]``.

    Reports ``{"exit_code", "wall_s", "algo", "object", "seed"}``; a failed run raises after reporting (the trial
    is then ERRORED and a restored study runs it again).

    Raises:
        RuntimeError: ``shapeservo train`` exited non-zero (see the run's ``train.log``).
    """
    from ray import tune

    from baselines.cli.study import run_one

    algo, obj, seed = config["job"]
    args = argparse.Namespace(**{**config["args"], "out": Path(config["args"]["out"])})
    _, rc, wall = run_one((algo, obj, int(seed)), args)
    tune.report({"exit_code": rc, "wall_s": wall, "algo": algo, "object": obj, "seed": int(seed)})
    if rc != 0:
        raise RuntimeError(f"shapeservo train exited {rc} for {algo} {obj} seed {seed}; see its train.log")


def _trial_name(trial: Any) -> str:
    algo, obj, seed = trial.config["job"]
    return f"{algo}-{obj}-seed{seed}"


def run_study(
    jobs: list[Job], args: argparse.Namespace, address: str | None = None
) -> tuple[list[tuple[Job, int | None, float]], bool]:
    """Run the study's ``jobs`` as Tune trials; return ``([(job, exit code, wall s), ...] in job order, restored)``.

    ``args``: the study's options (``out``, ``steps``, ``eval_freq``, ``eval_seeds``, ``jobs``). The exit code is
    None for a trial that did not end (the study was interrupted: Tune saved the experiment, and Ray stopped the
    trial's training process, which resumes from its newest checkpoint next time), -1 for one that failed without
    reporting.
    """
    ray, started = ray_session(args.jobs, address)
    try:
        from ray import tune

        trial_args = {name: getattr(args, name) for name in TRIAL_ARGS}
        trial_args["out"] = str(Path(args.out).resolve())
        storage = Path(trial_args["out"]) / TUNE_DIR
        name = experiment_name(jobs, trial_args)
        trainable = tune.with_resources(train_trial, {"cpu": 1})
        restored = tune.Tuner.can_restore(storage / name)
        if restored:
            tuner = tune.Tuner.restore(str(storage / name), trainable, restart_errored=True)
        else:
            tuner = tune.Tuner(
                trainable,
                param_space={"job": tune.grid_search([list(j) for j in jobs]), "args": trial_args},
                tune_config=tune.TuneConfig(
                    max_concurrent_trials=args.jobs, trial_name_creator=_trial_name,
                    trial_dirname_creator=_trial_name,
                ),
                run_config=tune.RunConfig(
                    name=name, storage_path=str(storage), failure_config=tune.FailureConfig(max_failures=0),
                    verbose=1,
                ),
            )
        grid = tuner.fit()
        done: dict[Job, tuple[int | None, float]] = {}
        for result in grid:
            algo, obj, seed = result.config["job"]
            metrics = result.metrics or {}
            if "exit_code" in metrics:
                code: int | None = int(metrics["exit_code"])
            else:
                code = -1 if result.error is not None else None
            done[(algo, obj, int(seed))] = (code, float(metrics.get("wall_s", 0.0)))
        return [(job, *done.get(job, (None, 0.0))) for job in jobs], restored
    finally:
        if started:
            ray.shutdown()


__all__ = ["TRIAL_ARGS", "TUNE_DIR", "experiment_name", "run_study", "train_trial"]
