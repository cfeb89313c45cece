"""Record the reference controllers' episodes as Minari datasets, one per object and controller.

    shapeservo datasets                                   # 6 objects x 4 controllers, 100 episodes each
    shapeservo datasets --objects RigidBox --controllers FTSMC --episodes 10 --root /tmp/minari
    python -c "import minari; print(minari.load_dataset('shapeservo/rigidbox/ftsmc-v6'))"

(``python scripts/make_datasets.py`` takes the same options.) The datasets are
``shapeservo/<object>/<controller>-v6`` (lower case) under Minari's root: ``--root``, else MINARI_DATASETS_PATH,
else ~/.minari/datasets. Episodes run from reset(seed=3000, 3001, ...) on the evaluation protocol's env
(terminate_on_success=False), failures included and marked (infos["failure"] != 0). ref_min_score is the uniform
random policy's mean return on the same seeds, ref_max_score the best controller's. Keys, shapes, the failure
codes and the episode metadata: baselines/datasets.py. Needs the ``data`` extra.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from baselines.cli import options
from baselines.controllers import CONTROLLERS
from baselines.datasets import MAX_EPISODES, make_datasets


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shapeservo datasets`` / ``scripts/make_datasets.py``."""
    options.add_objects(parser, None, "objects (default: all six)")
    parser.add_argument("--controllers", nargs="+", choices=list(CONTROLLERS), default=list(CONTROLLERS),
                        help=f"reference controllers (default: all, {' '.join(CONTROLLERS)})")
    parser.add_argument("--episodes", type=options.int_in(1, MAX_EPISODES), default=100, metavar="N",
                        help="episodes per dataset, on seeds 3000, 3001, ... (default 100)")
    parser.add_argument("--root", type=Path, default=None, metavar="DIR",
                        help="Minari's datasets folder (default: MINARI_DATASETS_PATH, else ~/.minari/datasets)")
    parser.add_argument("--contours", action="store_true",
                        help="also store each step's contour (300 x 2 px, float32; 2.4 kB a step)")
    parser.add_argument("--max-steps", type=options.positive_int, default=None, metavar="N",
                        help="cut every episode after N steps (quick checks only; default: the 450-step horizon)")
    parser.add_argument("--overwrite", action="store_true", help="replace datasets that already exist")
    options.add_workers(parser, 1, "processes recording the episodes")


def run(args: argparse.Namespace, invocation: options.Invocation, parser: argparse.ArgumentParser) -> int:
    """Record and write the datasets; print one line per dataset."""
    try:
        rows = make_datasets(
            args.objects, args.controllers, args.episodes, root=args.root, contours=args.contours,
            max_steps=args.max_steps, overwrite=args.overwrite, workers=args.workers, progress=print,
            command=invocation.command(),
        )
    except ValueError as exc:
        raise SystemExit(f"error: {exc}") from None
    print(f"{len(rows)} dataset(s) written")
    return 0
