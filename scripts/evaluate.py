"""Score the reference controllers and the oracles on the suite and write the tables and figures (the main job).

python scripts/evaluate.py                       # 3 conditions x 6 objects x 30 reporting seeds -> results/
python scripts/evaluate.py --objects ElasticCable RigidBox --controllers FTSMC --oracles --seeds 3
python scripts/evaluate.py --difficulties default --features moments   # the default condition only
python scripts/evaluate.py --out docs/results --report docs/results.md   # regenerates docs/results.md

Conditions (baselines.suite.CONDITIONS): default goals with the paper's features (controllers and oracles),
hard goals with the paper's features (controllers and oracles), default goals with the reflection-aware
features (controllers). Seeds are the reporting seeds 1000, 1001, ... (the oracles on the first 10 of them);
defaults are tuned on the tuning seeds 2000+ only.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import shapeservo_gym
from baselines.controllers import CONTROLLERS
from baselines.controllers.oracles import ORACLES
from baselines.suite import (
    DEFAULT_N_SEEDS,
    DEFAULT_ORACLE_EVERY,
    DEFAULT_ORACLE_SEEDS,
    DIFFICULTIES,
    FEATURE_SETS,
    run_evaluation,
)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--objects", nargs="+", choices=shapeservo_gym.OBJECT_NAMES, default=list(shapeservo_gym.OBJECT_NAMES)
    )
    parser.add_argument("--controllers", nargs="*", choices=list(CONTROLLERS), default=list(CONTROLLERS))
    parser.add_argument(
        "--oracles", nargs="*", choices=list(ORACLES), default=list(ORACLES),
        help="privileged policies on the conditions that have them (no names: none)",
    )
    parser.add_argument("--difficulties", nargs="+", choices=list(DIFFICULTIES), default=None,
                        help="goal difficulties of the conditions to run (default: all)")
    parser.add_argument("--features", nargs="+", choices=list(FEATURE_SETS), default=None,
                        help="feature sets of the conditions to run (default: all)")
    parser.add_argument("--seeds", type=int, default=DEFAULT_N_SEEDS,
                        help="reporting task seeds per object (1000, 1001, ...)")
    parser.add_argument("--oracle-seeds", type=int, default=DEFAULT_ORACLE_SEEDS,
                        help="the oracles run on the first N of those seeds (the time budget)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    parser.add_argument(
        "--oracle-every",
        type=int,
        default=DEFAULT_ORACLE_EVERY,
        help="compare the Jacobian estimates with the quasi-static oracle every N steps, on the default "
        "condition and the oracles' seeds (0: never)",
    )
    parser.add_argument("--max-steps", type=int, default=None, help="cut episodes short (smoke runs only)")
    parser.add_argument("--out", type=Path, default=Path("results"))
    parser.add_argument("--report", type=Path, default=None, help="also write a Markdown report here")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()
    if not args.controllers and not args.oracles:
        parser.error("nothing to run: give --controllers or --oracles names")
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
        command=shlex.join(["python", "scripts/evaluate.py", *sys.argv[1:]]),
    )
    print(f"{len(result['rows'])} episodes in {result['wall_s']:.1f} s ({', '.join(result['conditions'])})")
    print(f"wrote {args.out}/metrics.csv, {args.out}/table_*.md and {args.out}/*.png")
    if args.report:
        print(f"wrote {args.report}")


if __name__ == "__main__":
    main()
