"""The robustness study: the reference controllers under each perturbation family and level, on the same tasks.

For every object, reporting seed (1000 and up) and controller, one episode at the nominal level 0
(``perturbations=None``) and one at each level of each family (unknown_object, time_varying, camera, actuation;
``PerturbationConfig.level``), full horizon. Writes per-episode metrics, the table per (object, controller,
family, level), the held-rate and contour-distance figures against level and the verdicts on the paper's
model-free and sliding-mode-robustness claims (paired bootstrap CIs over the tasks); logic in
baselines/robustness_study.py.
"""

from __future__ import annotations

import argparse

import shapeservo_gym
from baselines.cli import options
from baselines.controllers import CONTROLLERS
from baselines.robustness_study import DEFAULT_LEVELS, DEFAULT_N_SEEDS, run_study
from shapeservo_gym.perturbations import FAMILIES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo robustness`` / ``scripts/robustness.py``."""
    options.add_objects(parser, list(shapeservo_gym.OBJECT_NAMES), "objects (default: all six)")
    parser.add_argument("--controllers", nargs="+", choices=list(CONTROLLERS), default=list(CONTROLLERS),
                        metavar="NAME", help=f"reference controllers, of {', '.join(CONTROLLERS)}, with their "
                        "defaults (default: all)")
    parser.add_argument("--families", nargs="+", choices=list(FAMILIES), default=list(FAMILIES), metavar="FAMILY",
                        help=f"perturbation families, of {', '.join(FAMILIES)} (default: all)")
    parser.add_argument("--levels", nargs="+", type=options.int_in(0, 3), default=list(DEFAULT_LEVELS),
                        metavar="LEVEL", help="levels in 0..3, 0 (nominal, no perturbation) included; the verdicts "
                        f"need level 2 (default: {' '.join(map(str, DEFAULT_LEVELS))})")
    options.add_seeds(parser, DEFAULT_N_SEEDS, "reporting task seeds per object (1000, 1001, ...)",
                      high=options.MAX_SEEDS)
    options.add_workers(parser, None)
    parser.add_argument("--max-steps", type=options.positive_int, default=None, metavar="N",
                        help="cut episodes short (smoke runs only; default: the full 15 s horizon)")
    options.add_out(parser, "results/robustness",
                    "folder of metrics.csv, cells.csv, verdicts.json, run.json and the figures")
    options.add_report(parser, None, "the Markdown report (the project's page: docs/robustness.md)")
    options.add_no_progress(parser)


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> None:
    """Run the study of ``args`` and print where its outputs went."""
    options.check_no_repeats(parser, {"--objects": args.objects, "--controllers": args.controllers,
                                      "--families": args.families, "--levels": args.levels})  # fmt: skip
    if 0 not in args.levels:
        parser.error(f"argument --levels: must include 0 (the nominal baseline every drop is measured from), got "
                     f"{' '.join(map(str, args.levels))}")
    result = run_study(
        args.out,
        objects=args.objects,
        controllers=args.controllers,
        families=args.families,
        levels=args.levels,
        n_seeds=args.seeds,
        workers=args.workers,
        max_steps=args.max_steps,
        report=args.report,
        progress=not args.no_progress,
        command=invocation.command(),
    )
    print(f"{len(result['rows'])} episodes in {result['wall_s']:.1f} s")
    for v in result["verdicts"]:
        print(f"{v.claim} [{v.scope}]: {v.verdict}")
    print(f"wrote {args.out}/metrics.csv, cells.csv, verdicts.json, run.json and *.png")
    if args.report:
        print(f"wrote {args.report}")
