"""Score trained RL agents beside the reference controllers; write tables, learning curves and docs/rl.md.

    python scripts/train.py --algo sac_her --env ElasticCable --steps 200000 --seed 0
    python scripts/rl_report.py                          # runs/ -> docs/rl/ and docs/rl.md
    python scripts/rl_report.py --objects ElasticCable --algos sac sac_her --seeds 3 --max-steps 100 \
        --out /tmp/rl --report /tmp/rl.md                # a quick look

Logic in baselines/rl/report.py. Agents and controllers run through baselines.evaluation.run_episode on the
same task seeds (1000, 1001, ...) of the default env.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import shapeservo_gym
from baselines.rl.hyperparams import ALGO_NAMES
from baselines.rl.report import REFERENCE_CONTROLLERS, run_report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=Path, default=Path("runs"), help="root of the training runs (default runs/)")
    parser.add_argument("--out", type=Path, default=Path("docs/rl"), help="tables, CSV and figures")
    parser.add_argument("--report", type=Path, default=Path("docs/rl.md"), help="the Markdown report")
    parser.add_argument("--seeds", type=int, default=10, help="task seeds per object (1000, 1001, ...)")
    parser.add_argument(
        "--controllers",
        nargs="*",
        default=list(REFERENCE_CONTROLLERS),
        help="reference controllers to score beside the agents (none: leave empty)",
    )
    parser.add_argument("--objects", nargs="+", choices=shapeservo_gym.OBJECT_NAMES, default=None)
    parser.add_argument("--algos", nargs="+", choices=ALGO_NAMES, default=None)
    parser.add_argument("--max-steps", type=int, default=None, help="cap episodes (quick checks only)")
    parser.add_argument("--workers", type=int, default=1, help="processes for the episodes")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()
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
            command="python scripts/rl_report.py " + " ".join(sys.argv[1:]),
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


if __name__ == "__main__":
    main()
