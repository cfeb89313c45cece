"""Run the RL study of docs/rl.md: every (algorithm, object, seed) run of scripts/train.py, a few at a time.

    python scripts/rl_study.py                      # PPO, SAC, SAC+HER x ElasticCable, RigidBox x 3 seeds, 200k
    python scripts/rl_study.py --jobs 2 --steps 200000 --algos ppo sac sac_her --objects ElasticCable RigidBox
    python scripts/rl_report.py --objects ElasticCable RigidBox   # then score them and write docs/rl.md

Each run is one ``scripts/train.py`` process with one torch thread (PPO's four envs step in that process, so
``--jobs`` processes use ``--jobs`` cores). Finished runs are skipped and interrupted ones resume from their
newest checkpoint, so the study can be stopped and restarted. Each run's console output goes to
``<run folder>/train.log``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import shapeservo_gym
from baselines.rl.hyperparams import ALGO_NAMES
from baselines.rl.layout import RunLayout
from shapeservo_gym.validation import check_int

SCRIPT = Path(__file__).resolve().with_name("train.py")


def finished_steps(layout: RunLayout) -> int:
    """Env steps of the run's final model (0 when it has none)."""
    if not (layout.final_model.exists() and layout.train_info.exists()):
        return 0
    segments = json.loads(layout.train_info.read_text()).get("segments", [])
    done = [s for s in segments if not s.get("interrupted")]
    return max((int(s["end_timestep"]) for s in done), default=0)


def command(algo: str, obj: str, seed: int, args: argparse.Namespace, resume: bool) -> list[str]:
    """The ``scripts/train.py`` command line of one run."""
    cmd = [sys.executable, str(SCRIPT), "--algo", algo, "--env", obj, "--seed", str(seed)]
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", choices=ALGO_NAMES, default=["ppo", "sac", "sac_her"])
    parser.add_argument(
        "--objects", nargs="+", choices=shapeservo_gym.OBJECT_NAMES, default=["ElasticCable", "RigidBox"]
    )
    parser.add_argument("--seeds", type=int, default=3, help="training seeds 0, 1, ... per (algorithm, object)")
    parser.add_argument("--steps", type=int, default=200_000, help="env steps per run (default 200000)")
    parser.add_argument("--jobs", type=int, default=2, help="runs in parallel (one core each)")
    parser.add_argument("--out", type=Path, default=Path("runs"))
    parser.add_argument("--eval-freq", type=int, default=10_000)
    parser.add_argument("--eval-seeds", type=int, default=5)
    args = parser.parse_args()
    try:
        for name in ("seeds", "steps", "jobs"):
            check_int(getattr(args, name), f"--{name}", low=1)
    except ValueError as exc:
        raise SystemExit(f"error: {exc}") from None

    # Off-policy runs first: they are the long ones, so the pool ends with the short PPO runs.
    order = sorted(args.algos, key=lambda a: a == "ppo")
    jobs = [(a, o, s) for s in range(args.seeds) for a in order for o in args.objects]
    t0 = time.perf_counter()
    failed = []
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        for (algo, obj, seed), rc, wall in pool.map(lambda j: run_one(j, args), jobs):
            status = "ok" if rc == 0 else f"FAILED (exit {rc})"
            print(f"{algo:8s} {obj:18s} seed {seed}: {status}, {wall / 60:.1f} min", flush=True)
            if rc != 0:
                failed.append((algo, obj, seed))
    print(f"{len(jobs)} runs in {(time.perf_counter() - t0) / 60:.1f} min; outputs under {args.out}/")
    if failed:
        raise SystemExit(f"{len(failed)} run(s) failed; see their train.log")


if __name__ == "__main__":
    main()
