"""Train an RL baseline (PPO, SAC, TD3, SAC+HER) on one object; logic in baselines.rl.training.

    python scripts/train.py --algo sac_her --env ElasticCable --steps 200000 --seed 0
    python scripts/train.py --algo sac_her --env ElasticCable --steps 300000 --seed 0 --resume   # continue
    python scripts/train.py --algo ppo --env RigidBox --steps 2000 --eval-freq 1000 --eval-seeds 2 --out /tmp
    tensorboard --logdir runs                                                                    # watch

Everything goes to <out>/<algo>/<Object>/seed<k>/ (see baselines/rl/layout.py). Hyperparameters per algorithm
and object are in baselines/rl/hyperparams.py; --set key=value overrides one (value parsed as JSON).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import shapeservo_gym
from baselines.rl.hyperparams import ALGO_NAMES
from baselines.rl.training import TrainConfig, machine, train


def parse_set(items: list[str]) -> dict:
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", required=True, choices=ALGO_NAMES)
    parser.add_argument("--env", required=True, help=f"object name or id: {', '.join(shapeservo_gym.OBJECT_NAMES)}")
    parser.add_argument("--steps", type=int, default=200_000, help="total env steps (default 200000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=int, default=None, help="training envs (default: hyperparameters')")
    parser.add_argument("--vec-env", choices=("auto", "dummy", "subproc"), default="auto")
    parser.add_argument("--out", type=Path, default=Path("runs"), help="root of the run folders (default runs/)")
    parser.add_argument("--resume", action="store_true", help="continue the run from its newest checkpoint")
    parser.add_argument("--eval-freq", type=int, default=10_000, help="env steps between evaluations (0: none)")
    parser.add_argument("--eval-seeds", type=int, default=5, help="task seeds per evaluation (1000, 1001, ...)")
    parser.add_argument("--eval-max-steps", type=int, default=None, help="cap on evaluation episodes")
    parser.add_argument("--checkpoint-freq", type=int, default=25_000, help="env steps between checkpoints")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="hyperparameter overrides")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--torch-threads", type=int, default=1, help="0: torch's default")
    parser.add_argument("--verbose", type=int, default=0)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()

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
        raise SystemExit(130) from None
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


if __name__ == "__main__":
    main()
