"""Run the RL study of docs/rl.md: every (algorithm, object, seed) training run, a few at a time.

    shapeservo study                      # PPO, SAC, SAC+HER, TQC+HER x ElasticCable, RigidBox x 3 seeds, 200k steps
    shapeservo study --jobs 2 --steps 200000 --algos ppo sac sac_her --objects ElasticCable RigidBox  # docs/rl.md's
    shapeservo report --objects ElasticCable RigidBox   # then score them and write docs/rl.md
    shapeservo study --backend ray --jobs 8             # each run a Ray Tune trial (the `ray` extra)

(``python scripts/rl_study.py`` takes the same options.) Each run is one ``shapeservo train`` process with one
torch thread (PPO's four envs step in that process, so ``--jobs`` processes use ``--jobs`` cores). Finished runs
are skipped and interrupted ones resume from their newest checkpoint, so the study can be stopped and restarted.
Each run's console output goes to ``<run folder>/train.log``. Needs the ``rl`` extra.

``--backend ray`` runs each training run as a Ray Tune trial with one CPU (a local Ray with ``--jobs`` CPUs, or
the cluster at ``--address`` with at most ``--jobs`` trials at once); the same command again restores the Tune
experiment (``Tuner.restore``, in ``<out>/_ray_tune/``) and runs only what is not finished
(baselines/ray_study.py, docs/ray.md). Needs the ``ray`` extra too.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor

from baselines.cli import options
from baselines.rl.hyperparams import ALGO_NAMES, BUDGET
from baselines.rl.layout import RunLayout

#: The algorithms of the study: the on-policy baseline, SAC, and the two goal-conditioned learners.
STUDY_ALGOS = ("ppo", "sac", "sac_her", "tqc_her")


def finished_steps(layout: RunLayout) -> int:
    """Env steps of the run's final model (0 when it has none)."""
    if not (layout.final_model.exists() and layout.train_info.exists()):
        return 0
    segments = json.loads(layout.train_info.read_text()).get("segments", [])
    done = [s for s in segments if not s.get("interrupted")]
    return max((int(s["end_timestep"]) for s in done), default=0)


def command(algo: str, obj: str, seed: int, args: argparse.Namespace, resume: bool) -> list[str]:
    """The ``shapeservo train`` command line of one run (``python -m shapeservo_gym train ...``)."""
    cmd = [sys.executable, "-m", "shapeservo_gym", "train", "--algo", algo, "--env", obj, "--seed", str(seed)]
    cmd += ["--steps", str(args.steps), "--out", str(args.out), "--no-progress", "--torch-threads", "1"]
    cmd += ["--eval-freq", str(args.eval_freq), "--eval-seeds", str(args.eval_seeds)]
    cmd += ["--vec-env", "dummy"]
    return cmd + (["--resume"] if resume else [])


def run_one(job: tuple[str, str, int], args: argparse.Namespace) -> tuple[tuple[str, str, int], int, float]:
    """Train one run to ``args.steps`` (skip when done); return (job, exit code, wall seconds)."""
    algo, obj, seed = job
    layout = RunLayout.of(args.out, algo, obj, seed)
    if finished_steps(layout) >= args.steps:
        return job, 0, 0.0
    resume = layout.config.exists() and any(layout.checkpoint_dir.glob("model_*_steps.zip"))
    layout.root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with open(layout.root / "train.log", "a") as log:
        rc = subprocess.call(command(algo, obj, seed, args, resume), stdout=log, stderr=subprocess.STDOUT)
    return job, rc, time.perf_counter() - t0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo study`` / ``scripts/rl_study.py``."""
    parser.add_argument("--algos", nargs="+", choices=ALGO_NAMES, default=list(STUDY_ALGOS),
                        help=f"algorithms (default: {' '.join(STUDY_ALGOS)})")
    options.add_objects(parser, ["ElasticCable", "RigidBox"], "objects (default: ElasticCable RigidBox)")
    options.add_seeds(parser, 3, "training seeds 0, 1, ... per (algorithm, object)")
    parser.add_argument("--steps", type=options.positive_int, default=BUDGET, metavar="N",
                        help=f"env steps per run (default {BUDGET})")
    parser.add_argument("--jobs", type=options.positive_int, default=2, metavar="N",
                        help="runs in parallel, one core each (default 2)")
    options.add_out(parser, "runs", "root of the run folders")
    parser.add_argument("--eval-freq", type=options.non_negative_int, default=10_000, metavar="N",
                        help="env steps between evaluations of each run (0: none; default 10000)")
    options.add_seeds(parser, 5, "task seeds per evaluation", flag="--eval-seeds")
    options.add_backend(parser, "training runs", workers_flag="--jobs", ray_unit="one Ray Tune trial per run")


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> None:
    """Train every run of the study that is not finished; print one line per run."""
    options.check_backend(args, parser)
    # Off-policy runs first: they are the long ones, so the pool ends with the short PPO runs.
    order = sorted(args.algos, key=lambda a: a == "ppo")
    jobs = [(a, o, s) for s in range(args.seeds) for a in order for o in args.objects]
    t0 = time.perf_counter()
    failed, unfinished = [], []

    def report(outcomes: Iterable[tuple[tuple[str, str, int], int | None, float]]) -> None:
        for (algo, obj, seed), rc, wall in outcomes:
            status = "ok" if rc == 0 else "interrupted" if rc is None else f"FAILED (exit {rc})"
            print(f"{algo:8s} {obj:18s} seed {seed}: {status}, {wall / 60:.1f} min", flush=True)
            if rc is None:
                unfinished.append((algo, obj, seed))
            elif rc != 0:
                failed.append((algo, obj, seed))

    if args.backend == "ray":
        from baselines.ray_study import run_study

        outcomes, restored = run_study(jobs, args, args.address)
        if restored:
            print(f"restored the Ray Tune experiment under {args.out}/_ray_tune/: finished trials were not rerun")
        report(outcomes)
    else:
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            report(pool.map(lambda j: run_one(j, args), jobs))  # one line per run as it ends, in job order
    print(f"{len(jobs)} runs in {(time.perf_counter() - t0) / 60:.1f} min; outputs under {args.out}/")
    if failed:
        raise SystemExit(f"{len(failed)} run(s) failed; see their train.log")
    if unfinished:
        raise SystemExit(f"interrupted: {len(unfinished)} run(s) not finished; the same command resumes the study")
