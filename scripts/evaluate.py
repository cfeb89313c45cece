"""Score the reference controllers on the suite and write the tables and figures (the main job).

python scripts/evaluate.py                       # 6 objects x 4 controllers x 10 seeds -> results/
python scripts/evaluate.py --objects ElasticCable RigidBox --controllers FTSMC --seeds 3
python scripts/evaluate.py --out docs/results --report docs/results.md   # regenerates docs/results.md
"""

from __future__ import annotations

import argparse
from pathlib import Path

import shapeservo_gym
from baselines.controllers import CONTROLLERS
from baselines.suite import run_evaluation


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--objects", nargs="+", choices=shapeservo_gym.OBJECT_NAMES, default=list(shapeservo_gym.OBJECT_NAMES)
    )
    parser.add_argument("--controllers", nargs="+", choices=sorted(CONTROLLERS), default=list(CONTROLLERS))
    parser.add_argument("--seeds", type=int, default=10, help="task seeds per object (1000, 1001, ...)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    parser.add_argument(
        "--oracle-every",
        type=int,
        default=30,
        help="compare the Jacobian estimate with the oracle every N steps (0: never)",
    )
    parser.add_argument("--out", type=Path, default=Path("results"))
    parser.add_argument("--report", type=Path, default=None, help="also write a Markdown report here")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()
    result = run_evaluation(
        args.out,
        objects=[f"ShapeServo/{name}-v0" for name in args.objects],
        controllers=args.controllers,
        n_seeds=args.seeds,
        workers=args.workers,
        oracle_every=args.oracle_every,
        report=args.report,
        progress=not args.no_progress,
    )
    print(f"{len(result['rows'])} episodes in {result['wall_s']:.1f} s")
    print(f"wrote {args.out}/metrics.csv, {args.out}/table_*.md and {args.out}/*.png")
    if args.report:
        print(f"wrote {args.report}")


if __name__ == "__main__":
    main()
