"""Measure the prior Jacobians J(0) on the tuning tasks and write baselines/controllers/jacobian_priors.json.

    python scripts/make_jacobian_priors.py                       # six objects x two feature sets, seeds 2000-2047
    python scripts/make_jacobian_priors.py --objects RigidBox --features moments --out /tmp/priors.json

Each entry is the mean of ``deformation_jacobian(method="quasi_static")`` right after ``reset(seed)`` over the
tuning seeds ``baselines.controllers.jacobian_priors.PRIOR_SEEDS``, with its block covariance (the spread of a
feature row over those tasks, averaged over the rows: LKF's ``P(0)``; ``baselines.controllers.jacobian_priors``).
One process per (object, feature set) pair, ``--workers`` at once. The default feature sets are those the priors
were chosen and checked on (``PRIOR_FEATURE_SETS``: the paper's moments and the reflection-aware ones); with another
set an object's ``jacobian_prior`` entry falls back to the exploration.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from baselines.controllers.jacobian_priors import (
    PRIOR_FEATURE_SETS,
    PRIOR_SEEDS,
    PRIORS_FILE,
    measure_prior_stats,
    write_priors,
)
from shapeservo_gym import OBJECT_NAMES, resolve_env_id
from shapeservo_gym.feature_sets import FEATURE_SETS


def _one(job: tuple[str, str]):
    obj, features = job
    return obj, features, measure_prior_stats(resolve_env_id(obj), PRIOR_SEEDS, features=features)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", nargs="+", default=list(OBJECT_NAMES), choices=list(OBJECT_NAMES))
    parser.add_argument("--features", nargs="+", default=list(PRIOR_FEATURE_SETS), choices=list(FEATURE_SETS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=PRIORS_FILE)
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    jobs = [(o, f) for o in args.objects for f in args.features]
    table: dict[str, dict] = {}
    with ProcessPoolExecutor(args.workers) as pool:
        for obj, features, stats in pool.map(_one, jobs):
            table.setdefault(obj, {})[features] = stats
    write_priors(table, PRIOR_SEEDS, args.out)
    print(f"wrote {args.out}: {len(jobs)} priors on the tuning seeds {PRIOR_SEEDS.start}-{PRIOR_SEEDS.stop - 1}")


if __name__ == "__main__":
    main()
