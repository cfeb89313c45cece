r"""Score trained RL agents beside the reference controllers; write tables, learning curves and docs/rl.md.

    shapeservo train --algo sac_her --env ElasticCable --steps 200000 --seed 0
    shapeservo report                          # runs/ -> docs/rl/ and docs/rl.md
    shapeservo report --objects ElasticCable --algos sac sac_her --seeds 3 --max-steps 100 \
        --out /tmp/rl --report /tmp/rl.md      # a quick look

(``python scripts/rl_report.py`` takes the same options.) Logic in baselines/rl/report.py. Agents and controllers
run through baselines.evaluation.run_episode on the same task seeds (1000, 1001, ...) of the default env. Needs the
``rl`` extra.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from baselines.cli import options
from baselines.rl.hyperparams import ALGO_NAMES
from baselines.rl.report import REFERENCE_CONTROLLERS, render_report, run_report


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo report`` / ``scripts/rl_report.py``."""
    parser.add_argument("--runs", type=Path, nargs="+", default=[Path("runs")], metavar="DIR",
                        help="roots of the training runs, e.g. a study and its longer runs (default runs)")
    options.add_out(parser, "docs/rl", "tables, CSV and figures")
    options.add_report(parser, "docs/rl.md", "the Markdown report")
    options.add_seeds(parser, 10, "task seeds per object (1000, 1001, ...)")
    parser.add_argument(
        "--controllers",
        nargs="*",
        default=list(REFERENCE_CONTROLLERS),
        metavar="NAME",
        help=f"reference controllers to score beside the agents (default: {' '.join(REFERENCE_CONTROLLERS)}; "
        "no names: none)",
    )
    options.add_objects(parser, None, "objects whose runs to score (default: all found)")
    parser.add_argument("--algos", nargs="+", choices=ALGO_NAMES, default=None,
                        help="algorithms whose runs to score (default: all found)")
    parser.add_argument("--max-steps", type=options.positive_int, default=None, metavar="N",
                        help="cap episodes (quick checks only)")
    parser.add_argument("--demos", type=Path, default=Path("docs/bc/summary.json"), metavar="FILE",
                        help="the summary.json of `shapeservo bc` to quote in a section on learning from "
                        "demonstrations, if it exists (default docs/bc/summary.json)")
    parser.add_argument("--render-only", action="store_true",
                        help="write the report again from <out>/run.json and <out>/table_*.md, scoring nothing "
                        "(the --demos summary, if it exists, replaces the one run.json quotes)")
    options.add_workers(parser, 1, "processes for the episodes")
    options.add_no_progress(parser)


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> None:
    """Score the runs of ``args`` and write the report."""
    if args.render_only:
        try:
            render_report(args.out, args.report, demos=args.demos)
        except FileNotFoundError as exc:
            raise SystemExit(f"error: {exc}") from None
        print(f"wrote {args.report} from {args.out}/run.json")
        return
    try:
        result = run_report(
            args.runs,
            args.out,
            args.report,
            n_seeds=args.seeds,
            controllers=args.controllers,
            objects=args.objects,
            algos=args.algos,
            max_steps=args.max_steps,
            workers=args.workers,
            progress=not args.no_progress,
            command=" ".join([*invocation.prefix, *invocation.argv]),
            demos=args.demos,
        )
    except (FileNotFoundError, TypeError, ValueError) as exc:
        raise SystemExit(f"error: {exc}") from None
    print(
        f"{len(result['rows'])} episodes of {len(result['runs'])} run(s) and the controllers in "
        f"{result['wall_s']:.1f} s"
    )
    print(
        f"wrote {args.out}/metrics.csv, {args.out}/table_*.md, {args.out}/learning_*.png, "
        f"{args.out}/errors_*.png, {args.out}/run.json"
    )
    print(f"wrote {args.report}")
