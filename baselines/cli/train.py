"""Train an RL baseline (PPO, SAC, TD3, SAC+HER, TQC+HER) on one object; logic in baselines.rl.training.

    shapeservo train --algo sac_her --env ElasticCable --steps 200000 --seed 0
    shapeservo train --algo sac_her --env ElasticCable --steps 300000 --seed 0 --resume   # continue
    shapeservo train --algo tqc_her --env RigidBox --set env_kwargs='{"terminate_on_success": true}'  # old episodes
    shapeservo train --algo ppo --env RigidBox --steps 2000 --eval-freq 1000 --eval-seeds 2 --out /tmp
    tensorboard --logdir runs                                                             # watch

(``python scripts/train.py`` takes the same options.) Everything goes to <out>/<algo>/<Object>/seed<k>/ (see
baselines/rl/layout.py). Hyperparameters per algorithm and object are in baselines/rl/hyperparams.py;
--set key=value overrides one (value parsed as JSON). The goal-conditioned algorithms (sac_her, tqc_her) train
on episodes that go on after the first success, so that they learn to hold the target (``env_kwargs`` there);
the others on the registered env's, which end at it. Needs the ``rl`` extra.
"""

from __future__ import annotations

import argparse
import json
import sys

import shapeservo_gym
from baselines.cli import options
from baselines.rl.hyperparams import ALGO_NAMES, BUDGET
from baselines.rl.training import TrainConfig, machine, train


def parse_set(items: list[str]) -> dict:
    """``["key=value", ...]`` -> ``{key: value}``, each value parsed as JSON where it is JSON, else kept a str.

    Raises:
        SystemExit: an item has no ``=``.
    """
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set expects key=value, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo train`` / ``scripts/train.py``."""
    nat, pos = options.non_negative_int, options.positive_int
    parser.add_argument("--algo", required=True, choices=ALGO_NAMES, help="the algorithm")
    parser.add_argument("--env", required=True, type=options.object_name, metavar="OBJECT",
                        help=f"object name or env id: {', '.join(shapeservo_gym.OBJECT_NAMES)}")
    parser.add_argument("--steps", type=pos, default=BUDGET, metavar="N", help=f"total env steps (default {BUDGET})")
    parser.add_argument("--seed", type=nat, default=0, help="training seed (default 0)")
    parser.add_argument("--n-envs", type=pos, default=None, metavar="N",
                        help="training envs (default: the hyperparameters')")
    parser.add_argument("--vec-env", choices=("auto", "dummy", "subproc"), default="auto",
                        help="SB3 vector env of the training envs (default auto)")
    options.add_out(parser, "runs", "root of the run folders")
    parser.add_argument("--resume", action="store_true", help="continue the run from its newest checkpoint")
    parser.add_argument("--eval-freq", type=nat, default=10_000, metavar="N",
                        help="env steps between evaluations (0: none; default 10000)")
    options.add_seeds(parser, 5, "task seeds per evaluation (1000, 1001, ...)", flag="--eval-seeds")
    parser.add_argument("--eval-max-steps", type=pos, default=None, metavar="N",
                        help="cap on evaluation episodes (default: none)")
    parser.add_argument("--checkpoint-freq", type=nat, default=25_000, metavar="N",
                        help="env steps between checkpoints (0: only at the end; default 25000)")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                        help="hyperparameter overrides, each value parsed as JSON")
    parser.add_argument("--demos", nargs="+", default=None, metavar="DATASET_ID",
                        help="Minari datasets whose transitions pre-fill the replay buffer before learning "
                        "(off-policy algorithms; fresh runs; root: MINARI_DATASETS_PATH; default: none)")
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    parser.add_argument("--torch-threads", type=nat, default=1, metavar="N", help="0: torch's default (default 1)")
    parser.add_argument("--verbose", type=nat, default=0, help="SB3 verbosity (default 0)")
    options.add_no_progress(parser)


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> int:
    """Train the run of ``args``; print where its outputs went."""
    try:
        config = TrainConfig(
            algo=args.algo,
            env_id=args.env,
            steps=args.steps,
            seed=args.seed,
            out=args.out,
            n_envs=args.n_envs,
            resume=args.resume,
            eval_freq=args.eval_freq,
            n_eval_seeds=args.eval_seeds,
            eval_max_steps=args.eval_max_steps,
            checkpoint_freq=args.checkpoint_freq,
            vec_env=args.vec_env,
            hyperparams=parse_set(args.set) or None,
            progress=not args.no_progress,
            verbose=args.verbose,
            device=args.device,
            torch_threads=args.torch_threads or None,
            demos=tuple(args.demos or ()),
        )
    except (TypeError, ValueError) as exc:
        raise SystemExit(f"error: {exc}") from None
    layout = config.layout
    print(f"{config.algo} on {config.env_id}, seed {config.seed}, {config.steps} steps -> {layout.root}")
    print(f"machine: {machine()}")
    try:
        result = train(config)
    except (FileExistsError, FileNotFoundError, TypeError, ValueError) as exc:
        raise SystemExit(f"error: {exc}") from None
    except KeyboardInterrupt as exc:
        print(f"\n{exc}", file=sys.stderr)
        return 130
    print(
        f"trained {result.timesteps - result.start_timestep} steps (now {result.timesteps}) in "
        f"{result.wall_s:.1f} s ({result.eval_wall_s:.1f} s evaluating); "
        f"{result.steps_per_s:.1f} env steps/s excluding evaluation"
    )
    print(f"final model:   {layout.final_model}")
    print(f"checkpoints:   {layout.checkpoint_dir}/")
    print(f"evaluations:   {layout.eval_csv}")
    print(f"monitor logs:  {layout.monitor_dir}/")
    print(f"tensorboard:   tensorboard --logdir {layout.tb_dir}")
    print(f"run info:      {layout.config}, {layout.train_info}")
    return 0
