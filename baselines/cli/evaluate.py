"""Score the reference controllers and the oracles on the suite and write the tables and figures (the main job).

    shapeservo evaluate                        # 3 conditions x 6 objects x 30 reporting seeds -> results/
    shapeservo evaluate --objects ElasticCable RigidBox --controllers FTSMC --oracles --seeds 3
    shapeservo evaluate --difficulties default --features moments   # the default condition only
    shapeservo evaluate --out docs/results --report docs/results.md   # regenerates docs/results.md
    shapeservo evaluate --first-seed 30 --out replication --report replication.md   # 30 other reporting tasks
    shapeservo evaluate --backend ray --workers 8              # one Ray task per task (the `ray` extra)

(``python scripts/evaluate.py`` takes the same options.) Conditions (baselines.suite.CONDITIONS): default goals
with the paper's features (the controllers, Oracle-J, Oracle-pose, Oracle-FTSMC), hard goals with the paper's
features (the controllers, Oracle-pose, Oracle-FTSMC), default goals with the reflection-aware features (the
controllers, Oracle-J, Oracle-pose). Seeds are the reporting seeds 1000,
1001, ... (the oracles on the same ones, ``--oracle-seeds``); defaults are tuned on the tuning seeds 2000+ only. Writes
<out>/metrics.csv, <out>/table_*.md and <out>/*.png (and the report with --report).
"""

from __future__ import annotations

import argparse

import shapeservo_gym
from baselines.cli import options
from baselines.controllers import CONTROLLERS
from baselines.controllers.oracles import ORACLES
from baselines.suite import (
    DEFAULT_JACOBIAN_SEEDS,
    DEFAULT_N_SEEDS,
    DEFAULT_ORACLE_EVERY,
    DEFAULT_ORACLE_SEEDS,
    DIFFICULTIES,
    FEATURE_SETS,
    run_evaluation,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo evaluate`` / ``scripts/evaluate.py``."""
    options.add_objects(parser, list(shapeservo_gym.OBJECT_NAMES), "objects to score (default: all six)")
    parser.add_argument("--controllers", nargs="*", choices=list(CONTROLLERS), default=list(CONTROLLERS),
                        metavar="NAME", help=f"reference controllers, of {', '.join(CONTROLLERS)} (default: all; "
                        "no names: none)")
    parser.add_argument(
        "--oracles", nargs="*", choices=list(ORACLES), default=list(ORACLES), metavar="NAME",
        help=f"privileged policies, of {', '.join(ORACLES)}, on the conditions that have them (default: all; no "
        "names: none)",
    )
    parser.add_argument("--difficulties", nargs="+", choices=list(DIFFICULTIES), default=None,
                        help="goal difficulties of the conditions to run (default: all)")
    parser.add_argument("--features", nargs="+", choices=list(FEATURE_SETS), default=None,
                        help="feature sets of the conditions to run (default: all)")
    options.add_seeds(parser, DEFAULT_N_SEEDS, "reporting task seeds per object (1000, 1001, ...)",
                      high=options.MAX_SEEDS)
    parser.add_argument("--first-seed", type=options.non_negative_int, default=0, metavar="K",
                        help="start at the reporting seed 1000 + K (default 0); --first-seed 30 replicates the main "
                        "job on 30 reporting tasks per object it has not used")
    parser.add_argument("--oracle-seeds", type=options.positive_int, default=DEFAULT_ORACLE_SEEDS, metavar="N",
                        help="the oracles run on the first N of those seeds, the time budget "
                        f"(default {DEFAULT_ORACLE_SEEDS})")
    parser.add_argument("--jacobian-seeds", type=options.positive_int, default=DEFAULT_JACOBIAN_SEEDS, metavar="N",
                        help="the controllers' Jacobian error is measured on the first N of those seeds "
                        f"(default {DEFAULT_JACOBIAN_SEEDS})")
    options.add_workers(parser, None)
    parser.add_argument(
        "--oracle-every",
        type=options.non_negative_int,
        default=DEFAULT_ORACLE_EVERY,
        metavar="N",
        help="compare the Jacobian estimates with the quasi-static oracle every N steps, on the default "
        f"condition and the oracles' seeds (0: never; default {DEFAULT_ORACLE_EVERY})",
    )
    parser.add_argument("--max-steps", type=options.positive_int, default=None, metavar="N",
                        help="cut episodes short (smoke runs only; default: the full 15 s horizon)")
    options.add_out(parser, "results", "folder of metrics.csv, the tables and the figures")
    options.add_report(parser, None, "also write a Markdown report here")
    options.add_no_progress(parser)
    options.add_backend(parser, "tasks", ray_unit="one Ray task per task (condition, object, seed)")


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> None:
    """Run the evaluation of ``args`` and print where its outputs went."""
    if not args.controllers and not args.oracles:
        parser.error("nothing to run: give --controllers or --oracles names")
    options.check_backend(args, parser)
    if args.first_seed + args.seeds > options.MAX_SEEDS:
        parser.error(
            f"--first-seed {args.first_seed} with --seeds {args.seeds} runs past the reporting seeds "
            f"(1000-{1000 + options.MAX_SEEDS - 1}): at most {options.MAX_SEEDS} in all"
        )
    result = run_evaluation(
        args.out,
        objects=[shapeservo_gym.resolve_env_id(name) for name in args.objects],
        controllers=args.controllers,
        n_seeds=args.seeds,
        workers=args.workers,
        oracle_every=args.oracle_every,
        report=args.report,
        progress=not args.no_progress,
        oracles=args.oracles,
        difficulties=args.difficulties,
        features=args.features,
        max_steps=args.max_steps,
        oracle_seeds=args.oracle_seeds,
        jacobian_seeds=args.jacobian_seeds,
        command=invocation.command(),
        backend=args.backend,
        address=args.address,
        first_seed=args.first_seed,
    )
    print(f"{len(result['rows'])} episodes in {result['wall_s']:.1f} s ({', '.join(result['conditions'])})")
    print(f"wrote {args.out}/metrics.csv, {args.out}/table_*.md and {args.out}/*.png")
    if args.report:
        print(f"wrote {args.report}")
