"""The representation study: the reference controllers with each feature set on the same tasks.

    shapeservo representations                 # 4 controllers x 4 feature sets x 6 objects x 10 reporting seeds
    shapeservo representations --seeds 3 --objects RigidBox --controllers FTSMC --features moments fourier
    shapeservo representations --feature-params '{"fourier": {"harmonics": 4}}'

(``python scripts/representation_study.py`` takes the same options.) Each task (object, reporting seed 1000, 1001,
...) is drawn once by the evaluation's env (the paper's features) and replayed by every feature set through the
reset options ``start_gripper_poses`` / ``goal_gripper_poses``, so the start and goal shapes are the same for every
representation. Writes <out>/metrics.csv (one row per episode), <out>/tasks.csv (noise floors, seed-only draws),
<out>/run.json, <out>/held.png, <out>/final_contours.png and the report (default docs/representations.md).
Logic in baselines/representation_study.py.
"""

from __future__ import annotations

import argparse
import json

import shapeservo_gym
from baselines.cli import options
from baselines.controllers import CONTROLLERS
from baselines.representation_study import DEFAULT_FEATURE_SETS, DEFAULT_N_SEEDS, run_study
from shapeservo_gym.feature_sets import FEATURE_SETS, make_feature_set
from shapeservo_gym.tasks import GOAL_DIFFICULTIES


def feature_params(text: str) -> dict:
    """Argument type: a JSON object of feature set -> its parameters (a JSON object)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r} ({exc.msg})") from None
    if not isinstance(value, dict) or not all(isinstance(v, dict) for v in value.values()):
        raise argparse.ArgumentTypeError(
            f"expected a JSON object of feature set -> JSON object of parameters, got {text!r}"
        )
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo representations`` / ``scripts/representation_study.py``."""
    options.add_objects(parser, list(shapeservo_gym.OBJECT_NAMES), "objects (default: all six)")
    parser.add_argument("--controllers", nargs="+", choices=list(CONTROLLERS), default=list(CONTROLLERS),
                        metavar="NAME", help=f"reference controllers, of {', '.join(CONTROLLERS)}, with their "
                        "defaults (default: all)")
    parser.add_argument("--features", nargs="+", choices=list(FEATURE_SETS), default=list(DEFAULT_FEATURE_SETS),
                        metavar="NAME", help=f"feature sets, of {', '.join(FEATURE_SETS)} (default: "
                        f"{' '.join(DEFAULT_FEATURE_SETS)})")
    parser.add_argument("--feature-params", type=feature_params, default=None, metavar="JSON",
                        help='parameters of some feature sets, e.g. \'{"fourier": {"harmonics": 4}}\' (default: '
                        "each set's defaults)")
    options.add_seeds(parser, DEFAULT_N_SEEDS, "reporting task seeds per object (1000, 1001, ...)",
                      high=options.MAX_SEEDS)
    parser.add_argument("--difficulty", choices=list(GOAL_DIFFICULTIES), default="default",
                        help="goal difficulty the tasks are drawn with (default: default)")
    options.add_workers(parser, None)
    parser.add_argument("--max-steps", type=options.positive_int, default=None, metavar="N",
                        help="cut episodes short (smoke runs only; default: the full 15 s horizon)")
    options.add_out(parser, "docs/representations", "folder of metrics.csv, tasks.csv, run.json and the figures")
    options.add_report(parser, "docs/representations.md", "the Markdown report")
    options.add_no_progress(parser)


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> None:
    """Run the study of ``args`` and print where its outputs went."""
    options.check_no_repeats(
        parser, {"--objects": args.objects, "--controllers": args.controllers, "--features": args.features}
    )
    unknown = sorted(set(args.feature_params or {}) - set(args.features))
    if unknown:
        parser.error(f"argument --feature-params: {', '.join(unknown)} not among --features {' '.join(args.features)}")
    for name, params in (args.feature_params or {}).items():
        try:
            make_feature_set(name, params)
        except (TypeError, ValueError) as exc:
            parser.error(f"argument --feature-params: {name}: {exc}")
    result = run_study(
        args.out,
        objects=args.objects,
        controllers=args.controllers,
        feature_sets=args.features,
        n_seeds=args.seeds,
        feature_params=args.feature_params,
        workers=args.workers,
        max_steps=args.max_steps,
        difficulty=args.difficulty,
        report=args.report,
        progress=not args.no_progress,
        command=invocation.command(),
    )
    print(f"{len(result['rows'])} episodes in {result['wall_s']:.1f} s ({', '.join(result['labels'])})")
    print(f"wrote {args.out}/metrics.csv, {args.out}/tasks.csv, {args.out}/run.json and {args.out}/*.png")
    if args.report:
        print(f"wrote {args.report}")
